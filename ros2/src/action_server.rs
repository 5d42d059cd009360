//! The node's `FollowPath` action server (Nav2's controller server's action) over ros2-client:
//! goals become paths of [`PolicyNode::on_path`], every decision while one is followed sends its
//! feedback, and each end ([`PolicyNode::take_path_end`], a cancel, a new goal) its result.
//!
//! ROS 2's action protocol, as `rclcpp_action` serves it and Nav2's behaviour tree uses it:
//! - a goal is answered at once (Nav2's tree gives the server 20 ms, `default_server_timeout`)
//!   and accepted even when its path is unusable: Nav2 aborts such goals with an error code
//!   rather than rejecting them, so the caller learns why;
//! - one goal at a time: a new goal preempts the running one, which ends aborted (as Nav2's
//!   `SimpleActionServer` ends it), with no stop between the two;
//! - a result request is answered when its goal ends (at once for an ended goal; `UNKNOWN` for
//!   a goal never heard of); the last [`ENDED_KEPT`] ended goals are kept for that;
//! - the status topic lists the running goal and the ended ones kept, after every change.
//!
//! Requests are read by polling (`poll`, every few milliseconds from the event loop):
//! ros2-client 0.12's synchronous server hands out its three services only one at a time.

use std::collections::VecDeque;

use ros2_client::action::{
    ActionServer, ActionServerQosPolicies, CancelGoalRequest, CancelGoalResponse,
    GetResultResponse, GoalId, GoalInfo, GoalStatusEnum, SendGoalResponse,
};
use ros2_client::action_msgs::{CancelGoalResponseEnum, GoalStatus, GoalStatusArray};
use ros2_client::builtin_interfaces::Time as RosTime;
use ros2_client::{Node, RmwRequestId};
use serde::Serialize;

use crate::dds::{self, DdsError};
use crate::nav2::{self, End, Feedback, Layout, PathEnd};
use crate::policy_node::PolicyNode;

/// Ended goals kept for late result requests and the status topic (`rclcpp_action` keeps them
/// for 15 min; a behaviour tree asks for the result as soon as its goal is accepted).
pub const ENDED_KEPT: usize = 16;

/// How a goal ended, for the status topic (`{"follow_path": ...}`), beside the result.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EndReport {
    /// The goal's id (32 hex digits).
    pub goal_id: String,
    /// How it ended, its code and why.
    #[serde(flatten)]
    pub end: PathEnd,
}

struct EndedGoal<R> {
    info: GoalInfo,
    status: GoalStatusEnum,
    result: R,
}

/// The `FollowPath` server of one distribution's layout `L`.
pub struct FollowPathServer<L: Layout> {
    server: ActionServer<L::Goal, L::Result, Feedback>,
    running: Option<GoalInfo>,
    ended: VecDeque<EndedGoal<L::Result>>,
    /// Result requests for the running goal, answered when it ends.
    waiting: Vec<(RmwRequestId, GoalId)>,
}

fn hex(id: &GoalId) -> String {
    id.uuid.simple().to_string()
}

fn status_of(end: End) -> GoalStatusEnum {
    match end {
        End::Succeeded => GoalStatusEnum::Succeeded,
        End::Aborted => GoalStatusEnum::Aborted,
        End::Canceled => GoalStatusEnum::Canceled,
    }
}

/// Whether a cancel request for `request` covers the goal `goal` (`action_msgs/CancelGoal`:
/// a zero id and a zero stamp cancel all; a stamp, every goal accepted at or before it; an id,
/// that goal).
pub fn cancel_covers(request: &GoalInfo, goal: &GoalInfo) -> bool {
    let by_id = request.goal_id != GoalId::ZERO && request.goal_id == goal.goal_id;
    let by_stamp = request.stamp != RosTime::ZERO && goal.stamp <= request.stamp;
    let all = request.goal_id == GoalId::ZERO && request.stamp == RosTime::ZERO;
    all || by_id || by_stamp
}

/// The goal info of a cancel request: ros2-client 0.12 keeps `CancelGoalRequest`'s one field
/// private, so it is read back through serde (both sides are the same serde data model).
fn cancel_target(request: &CancelGoalRequest) -> Option<GoalInfo> {
    #[derive(serde::Deserialize)]
    struct Visible {
        goal_info: GoalInfo,
    }
    let value = serde_json::to_value(request).ok()?;
    serde_json::from_value::<Visible>(value)
        .ok()
        .map(|v| v.goal_info)
}

impl<L: Layout> FollowPathServer<L> {
    /// The server of action `name` (`/follow_path`) on `node`, with rmw_cyclonedds' service
    /// mapping and ROS 2's action QoS (services and feedback reliable, keep last 10; the status
    /// reliable and transient local, keep last 1).
    pub fn open(node: &mut Node, name: &str) -> Result<Self, DdsError> {
        let parsed = dds::parse_name(name)?;
        let qos = ActionServerQosPolicies {
            goal_service: dds::reliable_qos(),
            result_service: dds::reliable_qos(),
            cancel_service: dds::reliable_qos(),
            feedback_publisher: dds::reliable_qos(),
            status_publisher: dds::action_status_qos(),
        };
        let server = node
            .create_action_server(nav2::SERVICE_MAPPING, &parsed, &nav2::action_type(), qos)
            .map_err(|e| DdsError::Create(format!("{e:?}")))?;
        Ok(Self {
            server,
            running: None,
            ended: VecDeque::new(),
            waiting: Vec::new(),
        })
    }

    /// Answers every goal, cancel and result request already received, at `now` (s, the core's
    /// clock); returns the reports of the goals that ended.
    pub fn poll(&mut self, core: &mut PolicyNode<'_>, now: f64) -> Vec<EndReport> {
        let mut reports = Vec::new();
        while let Ok(Some((request_id, request))) = self.server.receive_goal() {
            reports.extend(self.take_goal(core, request_id, request.goal_id, &request.goal, now));
        }
        while let Ok(Some((request_id, request))) = self.server.receive_cancel_request() {
            reports.extend(self.cancel(core, request_id, &request));
        }
        while let Ok(Some((request_id, request))) = self.server.receive_result_request() {
            self.answer_result(request_id, request.goal_id);
        }
        reports
    }

    /// After a decision: the running goal's end when the core reached one, else its feedback.
    pub fn after_decision(&mut self, core: &mut PolicyNode<'_>) -> Option<EndReport> {
        if let Some(end) = core.take_path_end() {
            return self.finish(end);
        }
        if let (Some(info), Some(feedback)) = (&self.running, core.path_feedback()) {
            let _ = self.server.send_feedback(info.goal_id, feedback);
        }
        None
    }

    fn take_goal(
        &mut self,
        core: &mut PolicyNode<'_>,
        request_id: RmwRequestId,
        goal_id: GoalId,
        goal: &L::Goal,
        now: f64,
    ) -> Vec<EndReport> {
        let stamp = RosTime::now();
        let _ = self.server.send_goal_response(
            request_id,
            SendGoalResponse {
                accepted: true,
                stamp,
            },
        );
        let mut reports = Vec::new();
        if self.running.is_some() {
            core.cancel_path();
            reports.extend(self.finish(PathEnd::aborted(
                crate::nav2::error_code::NONE,
                "preempted by a new goal",
            )));
        }
        self.running = Some(GoalInfo { goal_id, stamp });
        match core.on_path(L::path(goal), now) {
            Ok(()) => self.publish_statuses(),
            Err(end) => reports.extend(self.finish(end)),
        }
        reports
    }

    fn cancel(
        &mut self,
        core: &mut PolicyNode<'_>,
        request_id: RmwRequestId,
        request: &CancelGoalRequest,
    ) -> Option<EndReport> {
        let target = cancel_target(request);
        let covered = match (&target, &self.running) {
            (Some(t), Some(running)) if cancel_covers(t, running) => Some(running.clone()),
            _ => None,
        };
        let return_code = match (&covered, &target) {
            (Some(_), _) => CancelGoalResponseEnum::None,
            (None, Some(t)) if t.goal_id != GoalId::ZERO => {
                if self.ended.iter().any(|g| g.info.goal_id == t.goal_id) {
                    CancelGoalResponseEnum::GoalTerminated
                } else {
                    CancelGoalResponseEnum::UnknownGoal
                }
            }
            _ => CancelGoalResponseEnum::Rejected,
        };
        let _ = self.server.send_cancel_response(
            request_id,
            CancelGoalResponse {
                return_code,
                goals_canceling: covered.iter().cloned().collect(),
            },
        );
        covered.as_ref()?;
        core.cancel_path();
        self.finish(PathEnd::canceled())
    }

    /// Ends the running goal with `end`: its result to every waiting request, the status topic.
    fn finish(&mut self, end: PathEnd) -> Option<EndReport> {
        let info = self.running.take()?;
        let result = L::result(&end);
        let status = status_of(end.end);
        let (answer, keep): (Vec<_>, Vec<_>) = self
            .waiting
            .drain(..)
            .partition(|(_, id)| *id == info.goal_id);
        self.waiting = keep;
        for (request_id, _) in answer {
            let _ = self.server.send_result(
                request_id,
                GetResultResponse {
                    status,
                    result: result.clone(),
                },
            );
        }
        if self.ended.len() == ENDED_KEPT {
            self.ended.pop_front();
        }
        let goal_id = hex(&info.goal_id);
        self.ended.push_back(EndedGoal {
            info,
            status,
            result,
        });
        self.publish_statuses();
        Some(EndReport { goal_id, end })
    }

    fn answer_result(&mut self, request_id: RmwRequestId, goal_id: GoalId) {
        if self.running.as_ref().is_some_and(|g| g.goal_id == goal_id) {
            self.waiting.push((request_id, goal_id));
            return;
        }
        let (status, result) = match self.ended.iter().find(|g| g.info.goal_id == goal_id) {
            Some(g) => (g.status, g.result.clone()),
            None => (
                GoalStatusEnum::Unknown,
                L::result(&PathEnd::aborted(
                    crate::nav2::error_code::NONE,
                    "unknown goal",
                )),
            ),
        };
        let _ = self
            .server
            .send_result(request_id, GetResultResponse { status, result });
    }

    fn publish_statuses(&self) {
        let ended = self.ended.iter().map(|g| GoalStatus {
            goal_info: g.info.clone(),
            status: g.status,
        });
        let running = self.running.iter().map(|info| GoalStatus {
            goal_info: info.clone(),
            status: GoalStatusEnum::Executing,
        });
        let _ = self.server.send_goal_statuses(GoalStatusArray {
            status_list: ended.chain(running).collect(),
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn info(id: u8, seconds: i32) -> GoalInfo {
        GoalInfo {
            goal_id: GoalId {
                uuid: uuid::Uuid::from_bytes([id; 16]),
            },
            stamp: RosTime::new(seconds, 0),
        }
    }

    #[test]
    fn cancel_requests_cover_goals_as_action_msgs_says() {
        let goal = info(7, 100);
        let zero = GoalInfo {
            goal_id: GoalId::ZERO,
            stamp: RosTime::ZERO,
        };
        assert!(cancel_covers(&zero, &goal), "zero id, zero stamp: all");
        assert!(cancel_covers(&info(7, 0), &goal), "its id");
        assert!(!cancel_covers(&info(8, 0), &goal), "another id");
        let before = |s| GoalInfo {
            goal_id: GoalId::ZERO,
            stamp: RosTime::new(s, 0),
        };
        assert!(cancel_covers(&before(100), &goal), "accepted at the stamp");
        assert!(
            !cancel_covers(&before(99), &goal),
            "accepted after the stamp"
        );
        assert!(
            cancel_covers(&info(8, 100), &goal),
            "another id, but a stamp after it"
        );
    }

    #[test]
    fn a_cancel_requests_goal_info_is_read_back() {
        let request: CancelGoalRequest =
            serde_json::from_value(serde_json::json!({"goal_info": info(3, 5)})).unwrap();
        let back = cancel_target(&request).unwrap();
        assert_eq!(back.goal_id, info(3, 5).goal_id);
        assert_eq!(back.stamp, RosTime::new(5, 0));
    }
}
