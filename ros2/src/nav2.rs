//! Nav2's `nav2_msgs/action/FollowPath` (the controller server's action, which Nav2's behaviour
//! tree calls with the planner's path) in the layouts of the two ROS 2 distributions TurtleBot3
//! supports, and the error codes the node ends a goal with.
//!
//! Humble and Jazzy differ (`nav2_msgs/action/FollowPath.action` on the `humble` and `jazzy`
//! branches of ros-navigation/navigation2): Jazzy's goal adds `progress_checker_id`, and its result
//! adds `error_code` and `error_msg` to Humble's bare `std_msgs/Empty`. CDR carries no field
//! names, so a peer of the other layout cannot decode a goal: the node is told which one to speak
//! (`--nav2-distro`). The feedback is the same in both.

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use crate::msgs::Path;

/// Nav2's `FollowPath` error codes (Jazzy's result constants), which the node ends goals with.
/// Humble's result has no field for them: there the code is on the status topic only.
pub mod error_code {
    /// Succeeded, cancelled, or preempted by a new goal.
    pub const NONE: u16 = 0;
    /// The path's frame cannot be carried into the odometry frame (unknown or stale).
    pub const TF_ERROR: u16 = 102;
    /// An empty path, or a pose that is not finite.
    pub const INVALID_PATH: u16 = 103;
    /// The remaining path did not shrink by the required progress within the patience time.
    pub const FAILED_TO_MAKE_PROGRESS: u16 = 105;
    /// No command could be computed for longer than the failure tolerance (stale or bad scan,
    /// stale or missing odometry).
    pub const NO_VALID_CONTROL: u16 = 106;
}

/// The action's type, `nav2_msgs/action/FollowPath`.
pub fn action_type() -> ros2_client::ActionTypeName {
    ros2_client::ActionTypeName::new("nav2_msgs", "FollowPath")
}

/// How the action's services lay out requests and replies: `rmw_cyclonedds`'s (a 16-byte
/// header of the client's GUID and sequence number before each, echoed in the reply), the one
/// the CycloneDDS peer tests can speak.
pub const SERVICE_MAPPING: ros2_client::ServiceMapping = ros2_client::ServiceMapping::Cyclone;

/// The ROS 2 distribution whose `FollowPath` layout the node speaks.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Distro {
    /// ROS 2 Humble (Nav2 1.1): result without an error code. Default: TurtleBot3's LTS.
    #[default]
    Humble,
    /// ROS 2 Jazzy (Nav2 1.3): goal with a progress checker id, result with code and message.
    Jazzy,
}

/// `std_msgs/msg/Empty`: ROS 2 gives an empty message one byte, as C has no empty struct.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Empty {
    /// Always 0.
    pub structure_needs_at_least_one_member: u8,
}

/// `FollowPath` goal, Humble.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct HumbleGoal {
    /// The path to follow.
    pub path: Path,
    /// Which controller plugin (the node has one; ignored).
    pub controller_id: String,
    /// Which goal checker (the node has one; ignored).
    pub goal_checker_id: String,
}

/// `FollowPath` goal, Jazzy.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct JazzyGoal {
    /// The path to follow.
    pub path: Path,
    /// Which controller plugin (ignored).
    pub controller_id: String,
    /// Which goal checker (ignored).
    pub goal_checker_id: String,
    /// Which progress checker (ignored).
    pub progress_checker_id: String,
}

/// `FollowPath` result, Humble.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct HumbleResult {
    /// Nothing.
    pub result: Empty,
}

/// `FollowPath` result, Jazzy.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct JazzyResult {
    /// Nothing.
    pub result: Empty,
    /// One of [`error_code`].
    pub error_code: u16,
    /// What went wrong, for people.
    pub error_msg: String,
}

/// `FollowPath` feedback (both distributions).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Feedback {
    /// Path length left from the robot's progress to the last pose (m).
    pub distance_to_goal: f32,
    /// The odometry's linear speed (m/s).
    pub speed: f32,
}

impl ros2_client::Message for crate::msgs::Path {}
impl ros2_client::Message for HumbleGoal {}
impl ros2_client::Message for JazzyGoal {}
impl ros2_client::Message for HumbleResult {}
impl ros2_client::Message for JazzyResult {}
impl ros2_client::Message for Feedback {}

/// How a goal ended, as the action reports it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum End {
    /// Within the goal tolerance of the last pose.
    Succeeded,
    /// Given up (the code says why), or preempted by a new goal.
    Aborted,
    /// Cancelled by the client.
    Canceled,
}

/// A goal's end: what the result and the status topic carry.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct PathEnd {
    /// How it ended.
    pub end: End,
    /// One of [`error_code`].
    pub error_code: u16,
    /// Why, for people (empty on success).
    pub error_msg: String,
}

impl PathEnd {
    /// Success.
    pub fn succeeded() -> Self {
        Self {
            end: End::Succeeded,
            error_code: error_code::NONE,
            error_msg: String::new(),
        }
    }

    /// Aborted with `code` for `why`.
    pub fn aborted(code: u16, why: impl Into<String>) -> Self {
        Self {
            end: End::Aborted,
            error_code: code,
            error_msg: why.into(),
        }
    }

    /// Cancelled by the client.
    pub fn canceled() -> Self {
        Self {
            end: End::Canceled,
            error_code: error_code::NONE,
            error_msg: String::new(),
        }
    }
}

/// One distribution's goal and result types.
pub trait Layout {
    /// The goal message.
    type Goal: ros2_client::Message + DeserializeOwned + Clone + 'static;
    /// The result message.
    type Result: ros2_client::Message + Serialize + Clone + 'static;
    /// The path a goal carries.
    fn path(goal: &Self::Goal) -> &Path;
    /// The goal of `path` (the ids empty: Nav2's defaults), as a behaviour tree sends it.
    fn goal(path: Path) -> Self::Goal;
    /// The result message of an end.
    fn result(end: &PathEnd) -> Self::Result;
    /// The error code a result carries (none in Humble's).
    fn error_code(result: &Self::Result) -> Option<u16>;
}

/// Humble's layout.
pub struct Humble;

impl Layout for Humble {
    type Goal = HumbleGoal;
    type Result = HumbleResult;
    fn path(goal: &HumbleGoal) -> &Path {
        &goal.path
    }
    fn goal(path: Path) -> HumbleGoal {
        HumbleGoal {
            path,
            ..HumbleGoal::default()
        }
    }
    fn result(_: &PathEnd) -> HumbleResult {
        HumbleResult::default()
    }
    fn error_code(_: &HumbleResult) -> Option<u16> {
        None
    }
}

/// Jazzy's layout.
pub struct Jazzy;

impl Layout for Jazzy {
    type Goal = JazzyGoal;
    type Result = JazzyResult;
    fn path(goal: &JazzyGoal) -> &Path {
        &goal.path
    }
    fn goal(path: Path) -> JazzyGoal {
        JazzyGoal {
            path,
            ..JazzyGoal::default()
        }
    }
    fn error_code(result: &JazzyResult) -> Option<u16> {
        Some(result.error_code)
    }
    fn result(end: &PathEnd) -> JazzyResult {
        JazzyResult {
            result: Empty::default(),
            error_code: end.error_code,
            error_msg: end.error_msg.clone(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msgs::{Header, PoseStamped, Time};
    use ros2_client::dds::rustdds::cdr_encoding::to_vec;

    type Le = byteorder::LittleEndian;

    #[test]
    fn the_layouts_differ_where_the_distributions_do() {
        let path = Path {
            header: Header {
                stamp: Time::default(),
                frame_id: "map".into(),
            },
            poses: vec![PoseStamped::default()],
        };
        let humble = to_vec::<_, Le>(&HumbleGoal {
            path: path.clone(),
            ..HumbleGoal::default()
        })
        .unwrap();
        let jazzy = to_vec::<_, Le>(&JazzyGoal {
            path,
            ..JazzyGoal::default()
        })
        .unwrap();
        // Jazzy's goal ends with one more empty string: padding to 4, its length (4), its NUL.
        let padding = (4 - humble.len() % 4) % 4;
        assert_eq!(jazzy.len(), humble.len() + padding + 4 + 1);
        assert_eq!(&jazzy[..humble.len()], &humble[..]);
        // Humble's result is std_msgs/Empty's one byte; Jazzy's adds a u16 code and a string.
        assert_eq!(
            to_vec::<_, Le>(&Humble::result(&PathEnd::succeeded())).unwrap(),
            [0]
        );
        let jazzy = to_vec::<_, Le>(&Jazzy::result(&PathEnd::aborted(
            error_code::INVALID_PATH,
            "x",
        )))
        .unwrap();
        assert_eq!(jazzy, [0, 0, 103, 0, 2, 0, 0, 0, b'x', 0]);
    }
}
