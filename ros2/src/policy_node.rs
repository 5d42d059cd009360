//! The node's logic, without DDS: messages in, one [`Decision`] per scan out. Pure and
//! deterministic (the caller passes the time), so every safety rule is a unit test.
//!
//! A scan becomes the 24 state ranges by `policy_core::scan::pool_sectors` (any beam count and
//! direction; NaN, 0 and inf beams are "no return"), the goal is carried into the odometry frame
//! (through `/tf` when it is given in another, [`crate::tf`]), the state is assembled as on every other robot front end and the int8 model picks an action,
//! whose saturated twist is the command. The robot is told to stop (a zero twist) when:
//! - no goal is set, or the goal is reached (`d_g < goal_radius`; the goal is then spent until a
//!   new one arrives);
//! - the odometry is missing, non-finite or older than `stale_periods` control periods when a
//!   scan arrives;
//! - the scan cannot be pooled (no beams, bad angles, a sector without beams);
//! - the goal's frame can no longer be carried into the odometry frame (a transform went stale);
//! - a path ([`PolicyNode::on_path`], Nav2's `FollowPath`) ends: reached, no progress within the
//!   patience time, no valid command for the failure tolerance, a transform error, cancelled;
//! - no scan has arrived for `stale_periods` periods ([`PolicyNode::on_tick`]);
//! - the node stops (Ctrl-C).
//!
//! A scan or odometry sample stamped before the last one taken is out of order: ignored, and
//! nothing is published for it. A stop also starts the state with motion over.
//!
//! A path is followed by steering the policy to a carrot on it ([`crate::follow_path`]): the
//! carrot is the goal, in the path's frame, set anew every scan. How a path ended waits in
//! [`PolicyNode::take_path_end`] for the action server to report it.

use policy_core::scan::{ScanError, ScanGeometry, pool_sectors};
use policy_core::state::{
    IDX_GOAL_BEARING, IDX_GOAL_DISTANCE, LidarLimits, Pose, StateHistory, assemble_state,
};
use policy_core::{Model, RobotLimits};
use serde::Serialize;

use crate::follow_path::{FollowSettings, PathFollower, Step};
use crate::msgs::{LaserScan, Odometry, Path, PoseStamped, Time, Twist};
use crate::nav2::{Feedback, PathEnd, error_code};
use crate::tf::{FrameTree, TfError, TfMessage};

/// The node's rules, each default with its source.
#[derive(Clone, Debug, PartialEq)]
pub struct NodeSettings {
    /// Periods after which a scan or the odometry counts as stale. Default 3: the firmware's
    /// safety stop (docs/SPEC.md section 17).
    pub stale_periods: u32,
    /// The goal is reached below this distance (m). Default 0.2: docs/SPEC.md section 3.
    pub goal_radius: f32,
    /// The odometry frame, in which the policy steers; a goal in another frame is carried into it
    /// through `/tf`, and an empty frame id is taken as this one. Default `odom`: the TurtleBot3's.
    pub odom_frame: String,
    /// Seconds a `/tf` transform counts after it arrived (`/tf_static` never expires). Default
    /// 1.0: Nav2 AMCL's `transform_tolerance`, so a map goal outlives the gaps between
    /// localisation updates that Nav2 itself accepts.
    pub tf_timeout: f64,
    /// The state's range limits. Default LDS-01, 0.12-3.5 m: what every model was trained on
    /// (docs/SPEC.md section 1).
    pub lidar: LidarLimits,
    /// Wheel geometry and saturation. Default: TurtleBot3 Burger (docs/SPEC.md section 1).
    pub robot: RobotLimits,
    /// How paths are followed (look-ahead, tolerance, patience): [`FollowSettings`]' defaults.
    pub follow: FollowSettings,
}

impl Default for NodeSettings {
    fn default() -> Self {
        Self {
            stale_periods: 3,
            goal_radius: 0.2,
            odom_frame: "odom".into(),
            tf_timeout: 1.0,
            lidar: LidarLimits::LDS01,
            robot: RobotLimits::BURGER,
            follow: FollowSettings::default(),
        }
    }
}

/// Why the node told the robot to stop.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum StopReason {
    /// No goal has been set.
    NoGoal,
    /// The goal was reached; waiting for the next.
    GoalReached,
    /// No odometry yet, or a non-finite one.
    NoOdometry,
    /// The odometry is older than `stale_periods` periods.
    StaleOdometry,
    /// No scan for `stale_periods` periods.
    StaleScan,
    /// The scan could not be pooled into the state.
    BadScan,
    /// The goal's frame could not be carried into the odometry frame (a stale transform).
    TfError,
    /// The path was given up: no progress within the patience time.
    NoProgress,
    /// The node is shutting down.
    Shutdown,
}

/// What the node publishes for a scan (or a tick): the command and the status.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Decision {
    /// The command (`/cmd_vel`).
    #[serde(skip)]
    pub twist: Twist,
    /// `driving` or `stopped`.
    pub status: &'static str,
    /// Why it stopped (none while driving).
    pub reason: Option<StopReason>,
    /// The action the model chose (none when stopped).
    pub action: Option<usize>,
    /// The goal's distance (m) and bearing (rad) in the state, when one was built.
    pub goal_distance: Option<f32>,
    /// See `goal_distance`.
    pub goal_bearing: Option<f32>,
    /// The scan's stamp this answers (none for a tick).
    #[serde(skip)]
    pub stamp: Option<Time>,
    /// A detail for people (the scan error, the transform error, why the last goal was refused).
    pub detail: Option<String>,
}

impl Decision {
    fn stop(reason: StopReason) -> Self {
        Self {
            twist: Twist::default(),
            status: "stopped",
            reason: Some(reason),
            action: None,
            goal_distance: None,
            goal_bearing: None,
            stamp: None,
            detail: None,
        }
    }
}

/// Counters, for the status topic and the tests.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct Counters {
    /// Scans answered with a decision.
    pub scans: u64,
    /// Scans that could not be pooled.
    pub bad_scans: u64,
    /// Samples (scans, odometry) ignored as out of order.
    pub out_of_order: u64,
    /// Odometry samples with a non-finite pose.
    pub bad_odometry: u64,
    /// Goals refused (a frame `/tf` cannot carry into the odometry frame, non-finite).
    pub refused_goals: u64,
    /// `/tf` transforms refused (non-finite, a frame its own parent).
    pub bad_transforms: u64,
    /// Samples that did not deserialise (counted by the DDS loop).
    pub undecodable: u64,
}

/// Why a goal was refused.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum GoalRefused {
    /// Its frame cannot be carried into the odometry frame now.
    #[error("goal in frame {frame:?}: {reason}")]
    Frame {
        /// The goal's frame.
        frame: String,
        /// Why `/tf` cannot carry it.
        reason: TfError,
    },
    /// A NaN or infinite position.
    #[error("goal position is not finite")]
    NotFinite,
}

/// A goal as it was given: its frame and position there.
#[derive(Clone, Debug, PartialEq)]
struct Goal {
    frame: String,
    x: f64,
    y: f64,
}

/// A path being followed.
struct ActivePath {
    follower: PathFollower,
    /// Since when no valid command could be made (s), while that lasts.
    failing_since: Option<f64>,
}

/// The node's state between messages.
pub struct PolicyNode<'m> {
    model: Model<'m>,
    settings: NodeSettings,
    history: StateHistory,
    /// The latest odometry: pose, its stamp, when it arrived (s).
    odometry: Option<(Pose, Time, f64)>,
    /// The latest scan's stamp and arrival time (s).
    last_scan: Option<(Time, f64)>,
    goal: Option<Goal>,
    goal_spent: bool,
    /// The path whose carrot `goal` is, while one is followed.
    path: Option<ActivePath>,
    /// How the last path ended, until the action server takes it.
    path_end: Option<PathEnd>,
    /// The odometry's linear speed (m/s), for the path's feedback.
    speed: f32,
    /// Why the last goal was refused, until one is taken (the status's detail meanwhile).
    refusal: Option<String>,
    /// `/tf` and `/tf_static`.
    frames: FrameTree,
    /// Counters.
    pub counters: Counters,
}

impl<'m> PolicyNode<'m> {
    /// A node running `model` under `settings`.
    pub fn new(model: Model<'m>, settings: NodeSettings) -> Self {
        Self {
            history: StateHistory::new(model.layout()),
            frames: FrameTree::new(settings.tf_timeout),
            model,
            settings,
            odometry: None,
            last_scan: None,
            goal: None,
            goal_spent: false,
            path: None,
            path_end: None,
            speed: 0.0,
            refusal: None,
            counters: Counters::default(),
        }
    }

    /// The state layout of the model.
    pub fn layout(&self) -> policy_core::StateLayout {
        self.model.layout()
    }

    /// The model's control period (s): one action per scan.
    pub fn period(&self) -> f32 {
        self.model.control_period()
    }

    fn stale_after(&self) -> f64 {
        f64::from(self.settings.stale_periods) * f64::from(self.period())
    }

    /// Takes an odometry sample that arrived at `now` (s).
    pub fn on_odometry(&mut self, odom: &Odometry, now: f64) {
        let stamp = odom.header.stamp;
        if matches!(self.odometry, Some((_, last, _)) if stamp < last) {
            self.counters.out_of_order += 1;
            return;
        }
        let p = &odom.pose.pose;
        let pose = Pose {
            x: p.position.x as f32,
            y: p.position.y as f32,
            yaw: p.orientation.yaw() as f32,
        };
        if !(pose.x.is_finite() && pose.y.is_finite() && pose.yaw.is_finite()) {
            self.counters.bad_odometry += 1;
            self.odometry = None;
            return;
        }
        self.odometry = Some((pose, stamp, now));
        let v = &odom.twist.twist.linear;
        self.speed = v.x.hypot(v.y) as f32;
    }

    /// Takes a `/tf` (`is_static` false) or `/tf_static` message that arrived at `now` (s).
    pub fn on_tf(&mut self, message: &TfMessage, is_static: bool, now: f64) {
        self.counters.bad_transforms += self.frames.insert(message, is_static, now) as u64;
    }

    /// Takes a goal that arrived at `now` (s), in the odometry frame or one `/tf` carries into it;
    /// `Ok(true)` when it differs from the goal held (a goal sent again re-arms a reached one, and
    /// is not news).
    pub fn on_goal(&mut self, goal: &PoseStamped, now: f64) -> Result<bool, GoalRefused> {
        let frame = match goal.header.frame_id.as_str() {
            "" => self.settings.odom_frame.clone(),
            f => f.to_owned(),
        };
        let (x, y) = (goal.pose.position.x, goal.pose.position.y);
        let odom = &self.settings.odom_frame;
        let result = if !(x.is_finite() && y.is_finite()) {
            Err(GoalRefused::NotFinite)
        } else {
            match self.frames.lookup(odom, &frame, now) {
                Err(reason) => Err(GoalRefused::Frame { frame, reason }),
                Ok(carry) => Ok(
                    // A goal in one of the robot's own frames ("1 m ahead") is a place: carried
                    // into the odometry frame once, here, or it would move ahead with the robot.
                    if self.frames.is_below(&frame, odom, now) {
                        let (x, y) = carry.apply((x, y));
                        Goal {
                            frame: odom.clone(),
                            x,
                            y,
                        }
                    } else {
                        Goal { frame, x, y }
                    },
                ),
            }
        };
        let result = result.map(|goal| {
            if self.path.is_some() {
                self.end_path(PathEnd::aborted(
                    error_code::NONE,
                    "preempted by a goal on the goal topic",
                ));
            }
            let changed = self.goal.as_ref() != Some(&goal);
            self.goal = Some(goal);
            self.goal_spent = false;
            changed
        });
        match &result {
            Ok(_) => self.refusal = None,
            Err(e) => {
                self.counters.refused_goals += 1;
                self.refusal = Some(e.to_string());
            }
        }
        result
    }

    /// Takes a path to follow from `now` (s), in the odometry frame or one `/tf` carries into it,
    /// in place of any goal or path held. A path that cannot be followed (empty, not finite, in a
    /// frame `/tf` cannot carry) ends at once: the robot stops, and the end is returned (and not
    /// left for [`Self::take_path_end`]).
    pub fn on_path(&mut self, path: &Path, now: f64) -> Result<(), PathEnd> {
        self.path = None;
        self.goal = None;
        self.goal_spent = false;
        let mut path = path.clone();
        if path.header.frame_id.is_empty() {
            path.header.frame_id = self.settings.odom_frame.clone();
        }
        let refuse = |node: &mut Self, end: PathEnd| {
            node.counters.refused_goals += 1;
            node.refusal = Some(end.error_msg.clone());
            Err(end)
        };
        let follower = match PathFollower::new(&path, self.settings.follow.clone(), now) {
            Ok(f) => f,
            Err(e) => {
                return refuse(
                    self,
                    PathEnd::aborted(error_code::INVALID_PATH, e.to_string()),
                );
            }
        };
        if let Err(reason) = self
            .frames
            .lookup(&self.settings.odom_frame, follower.frame(), now)
        {
            let why = format!("path in frame {:?}: {reason}", follower.frame());
            return refuse(self, PathEnd::aborted(error_code::TF_ERROR, why));
        }
        let (x, y) = follower.end();
        self.goal = Some(Goal {
            frame: follower.frame().to_owned(),
            x,
            y,
        });
        self.path = Some(ActivePath {
            follower,
            failing_since: None,
        });
        self.refusal = None;
        Ok(())
    }

    /// Stops following the path (a cancel): the robot stops at the next decision.
    pub fn cancel_path(&mut self) {
        if self.path.take().is_some() {
            self.goal = None;
        }
    }

    /// Whether a path is being followed.
    pub fn following(&self) -> bool {
        self.path.is_some()
    }

    /// How the path ended, once, since the last call.
    pub fn take_path_end(&mut self) -> Option<PathEnd> {
        self.path_end.take()
    }

    /// The feedback of the path being followed, as of the last scan.
    pub fn path_feedback(&self) -> Option<Feedback> {
        self.path.as_ref().map(|p| Feedback {
            distance_to_goal: p.follower.remaining() as f32,
            speed: self.speed,
        })
    }

    fn end_path(&mut self, end: PathEnd) {
        let Some(path) = self.path.take() else {
            return;
        };
        if end.end == crate::nav2::End::Succeeded {
            // Held as a reached goal: the robot stays stopped with "goal-reached".
            let (x, y) = path.follower.end();
            self.goal = Some(Goal {
                frame: path.follower.frame().to_owned(),
                x,
                y,
            });
            self.goal_spent = true;
        } else {
            self.goal = None;
            self.refusal = Some(end.error_msg.clone());
        }
        self.path_end = Some(end);
    }

    /// The path's step for the robot at `pose` (odometry frame): the carrot set as the goal, or
    /// the stop of its end.
    fn follow(&mut self, pose: Pose, now: f64) -> Option<Decision> {
        let path = self.path.as_mut()?;
        let frame = path.follower.frame().to_owned();
        let robot = match self.frames.lookup(&frame, &self.settings.odom_frame, now) {
            Ok(t) => t.apply((f64::from(pose.x), f64::from(pose.y))),
            Err(e) => {
                let why = format!("path in frame {frame:?}: {e}");
                self.end_path(PathEnd::aborted(error_code::TF_ERROR, why.clone()));
                return Some(Decision {
                    detail: Some(why),
                    ..Decision::stop(StopReason::TfError)
                });
            }
        };
        match path.follower.step(robot, now) {
            Step::Carrot { x, y } => {
                self.goal = Some(Goal { frame, x, y });
                None
            }
            Step::Reached => {
                self.end_path(PathEnd::succeeded());
                Some(Decision::stop(StopReason::GoalReached))
            }
            Step::NoProgress => {
                let s = &path.follower.settings();
                let why = format!(
                    "the path left did not shrink by {} m in {} s",
                    s.required_progress, s.patience
                );
                self.end_path(PathEnd::aborted(error_code::FAILED_TO_MAKE_PROGRESS, why));
                Some(Decision::stop(StopReason::NoProgress))
            }
        }
    }

    /// Counts a stop that leaves the path without a valid command; ends the path once that has
    /// lasted the failure tolerance.
    fn note_failure(&mut self, reason: Option<StopReason>, now: f64) {
        let Some(path) = self.path.as_mut() else {
            return;
        };
        let Some(reason) = reason.filter(|r| {
            matches!(
                r,
                StopReason::BadScan
                    | StopReason::NoOdometry
                    | StopReason::StaleOdometry
                    | StopReason::StaleScan
            )
        }) else {
            path.failing_since = None;
            return;
        };
        let since = *path.failing_since.get_or_insert(now);
        if now - since >= path.follower.settings().failure_tolerance {
            let why = format!("no valid command for {:.1} s ({reason:?})", now - since);
            self.end_path(PathEnd::aborted(error_code::NO_VALID_CONTROL, why));
        }
    }

    /// The goal in the odometry frame at `now`, as the state takes it.
    fn goal_in_odom(&self, goal: &Goal, now: f64) -> Result<(f32, f32), TfError> {
        let odom = self
            .frames
            .lookup(&self.settings.odom_frame, &goal.frame, now)?;
        let (x, y) = odom.apply((goal.x, goal.y));
        Ok((x as f32, y as f32))
    }

    /// The decision for a scan that arrived at `now` (s); `None` for an out-of-order scan (nothing
    /// to publish).
    pub fn on_scan(&mut self, scan: &LaserScan, now: f64) -> Option<Decision> {
        let stamp = scan.header.stamp;
        if matches!(self.last_scan, Some((last, _)) if stamp < last) {
            self.counters.out_of_order += 1;
            return None;
        }
        self.last_scan = Some((stamp, now));
        self.counters.scans += 1;
        let mut decision = self.decide(scan, now);
        self.note_failure(decision.reason, now);
        if decision.reason.is_some() {
            self.history.reset();
        }
        decision.stamp = Some(stamp);
        Some(decision)
    }

    fn decide(&mut self, scan: &LaserScan, now: f64) -> Decision {
        let geometry = ScanGeometry {
            angle_min: scan.angle_min,
            angle_increment: scan.angle_increment,
        };
        let ranges = match pool_sectors(&scan.ranges, geometry, &self.settings.lidar) {
            Ok(r) => r,
            Err(e) => {
                self.counters.bad_scans += 1;
                return Decision {
                    detail: Some(scan_error_text(e, scan.ranges.len())),
                    ..Decision::stop(StopReason::BadScan)
                };
            }
        };
        let Some((pose, _, at)) = self.odometry else {
            return Decision::stop(StopReason::NoOdometry);
        };
        if now - at > self.stale_after() {
            return Decision::stop(StopReason::StaleOdometry);
        }
        if let Some(end) = self.follow(pose, now) {
            return end;
        }
        let Some(goal) = &self.goal else {
            return self.no_goal();
        };
        let goal = match self.goal_in_odom(goal, now) {
            Ok(g) => g,
            Err(e) => {
                return Decision {
                    detail: Some(e.to_string()),
                    ..Decision::stop(StopReason::TfError)
                };
            }
        };
        let state = assemble_state(&ranges, pose, goal, &self.settings.lidar);
        let (distance, bearing) = (state[IDX_GOAL_DISTANCE], state[IDX_GOAL_BEARING]);
        // A path's carrot is never "reached": the follower decides when the path is.
        if self.goal_spent || (self.path.is_none() && distance < self.settings.goal_radius) {
            self.goal_spent = true;
            return Decision {
                goal_distance: Some(distance),
                goal_bearing: Some(bearing),
                ..Decision::stop(StopReason::GoalReached)
            };
        }
        let input = self.history.push(&state, pose);
        let inference = self
            .model
            .infer(input)
            .expect("the history gives states of the model's layout");
        // The state with the last commands holds the one sent now (ignored by the others).
        self.history.record_command(inference.action);
        let robot = &self.settings.robot;
        let (v, w) = robot.twist(robot.command(self.model.action_table(), inference.action));
        Decision {
            twist: Twist::planar(v, w),
            status: "driving",
            reason: None,
            action: Some(inference.action),
            goal_distance: Some(distance),
            goal_bearing: Some(bearing),
            stamp: None,
            detail: None,
        }
    }

    /// Called once a period: a stop when no scan has arrived for `stale_periods` periods (or
    /// ever), else nothing.
    pub fn on_tick(&mut self, now: f64) -> Option<Decision> {
        let fresh = matches!(self.last_scan, Some((_, at)) if now - at <= self.stale_after());
        if fresh {
            return None;
        }
        self.history.reset();
        self.note_failure(Some(StopReason::StaleScan), now);
        Some(Decision::stop(StopReason::StaleScan))
    }

    /// A stop now, as the next decision would make it without a goal (a cancelled path).
    pub fn halt(&mut self) -> Decision {
        self.history.reset();
        self.no_goal()
    }

    /// The stop without a goal, with why the last goal or path was refused or ended, if one was.
    fn no_goal(&self) -> Decision {
        Decision {
            detail: self.refusal.clone(),
            ..Decision::stop(StopReason::NoGoal)
        }
    }

    /// The stop the node sends as it shuts down.
    pub fn shutdown(&mut self) -> Decision {
        self.history.reset();
        self.end_path(PathEnd::aborted(
            error_code::NONE,
            "the node is shutting down",
        ));
        Decision::stop(StopReason::Shutdown)
    }
}

fn scan_error_text(e: ScanError, beams: usize) -> String {
    format!("scan of {beams} beams not used: {e}")
}
