//! The part of Nav2's behaviour tree that `sim-host ros2-robot --follow-path` plays: for each goal,
//! a path planned on the scenario's map ([`crate::planner`], as Nav2's planner server would) sent
//! as a `FollowPath` goal to the controller (`turtlenav-ros2`), and re-planned from the robot's
//! pose every `replan_period_s` (Nav2's `navigate_w_replanning_and_recovery.xml` re-plans at 1 Hz;
//! each new path is a new goal that preempts the last, as the tree's `FollowPath` node sends it).
//! The result of each goal is asked for once it is accepted, as the tree does, and counted.

use std::time::{Duration, Instant};

use ros2_client::action::{ActionClient, ActionClientQosPolicies, GoalId, GoalStatusEnum};
use ros2_client::{Node, RmwRequestId};
use serde::Serialize;
use turtlenav_ros2::dds::{self, DdsError};
use turtlenav_ros2::msgs::{Header, Path, Point, Pose, PoseStamped, Quaternion, Time};
use turtlenav_ros2::nav2::{self, Distro, Feedback, Humble, Jazzy, Layout};
use turtlenav_ros2::tf::Planar;

use crate::planner::{Planner, PlannerParams};
use crate::{Env, Observation};

/// What the tree sent and heard, for the run's summary.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct TreeCounts {
    /// Paths planned and sent as goals.
    pub goals_sent: u64,
    /// Goals the controller accepted.
    pub accepted: u64,
    /// Results: succeeded, aborted (preempted ones included), canceled.
    pub succeeded: u64,
    /// See `succeeded`.
    pub aborted: u64,
    /// See `succeeded`.
    pub canceled: u64,
    /// Aborts by error code (Jazzy's results carry it): no progress (105).
    pub no_progress: u64,
    /// Feedback messages.
    pub feedback: u64,
    /// Plans that found no path (the start or goal too near an obstacle, or no way).
    pub plans_failed: u64,
    /// From sending a goal to its acceptance (us): the median and the largest.
    pub accept_median_us: u64,
    /// See `accept_median_us`.
    pub accept_max_us: u64,
}

/// One distribution's `FollowPath` client.
struct Client<L: Layout> {
    actions: ActionClient<L::Goal, L::Result, Feedback>,
    /// Goal requests sent, awaiting their response.
    pending: Vec<(RmwRequestId, GoalId)>,
}

/// The client of either distribution.
trait PathActions {
    /// Sends `path` as a new goal; the request's id.
    fn send(&mut self, path: Path) -> Option<RmwRequestId>;
    /// Reads goal responses (asking for the accepted goals' results), results and feedback;
    /// whether the request `awaited` was answered.
    fn poll(&mut self, counts: &mut TreeCounts, awaited: Option<RmwRequestId>) -> bool;
}

impl<L: Layout> PathActions for Client<L>
where
    L::Goal: Serialize,
{
    fn send(&mut self, path: Path) -> Option<RmwRequestId> {
        let (request, goal) = self.actions.send_goal(L::goal(path)).ok()?;
        self.pending.push((request, goal));
        Some(request)
    }

    fn poll(&mut self, counts: &mut TreeCounts, awaited: Option<RmwRequestId>) -> bool {
        let mut answered = false;
        while let Ok(Some((request, response))) = self.actions.goal_client().receive_response() {
            let Some(k) = self.pending.iter().position(|(r, _)| *r == request) else {
                continue;
            };
            let (_, goal) = self.pending.swap_remove(k);
            answered |= Some(request) == awaited;
            if response.accepted {
                counts.accepted += 1;
                let _ = self.actions.request_result(goal);
            }
        }
        while let Ok(Some((_, response))) = self.actions.result_client().receive_response() {
            match response.status {
                GoalStatusEnum::Succeeded => counts.succeeded += 1,
                GoalStatusEnum::Canceled => counts.canceled += 1,
                _ => {
                    counts.aborted += 1;
                    let code = L::error_code(&response.result);
                    counts.no_progress += u64::from(
                        code == Some(turtlenav_ros2::nav2::error_code::FAILED_TO_MAKE_PROGRESS),
                    );
                }
            }
        }
        while let Ok(Some(_)) = self.actions.feedback_subscription().take() {
            counts.feedback += 1;
        }
        answered
    }
}

/// The behaviour tree's part.
pub struct BehaviourTree {
    client: Box<dyn PathActions>,
    /// The costmap of the episode's world, made at each episode's first period.
    planner: Option<Planner>,
    replan_periods: u64,
    since_plan: u64,
    /// The goal (its id and place) the last path led to.
    last_goal: Option<(u8, (f32, f32))>,
    counts: TreeCounts,
    /// Each goal's time to its acceptance (us).
    accept_us: Vec<u64>,
}

/// How long a new goal's acceptance is waited for before the period's scan is sent (so that the
/// controller steers that scan by the new path).
const ACCEPT_WAIT: Duration = Duration::from_millis(200);

impl BehaviourTree {
    /// The tree's client of action `name` on `node`, speaking `distro`'s layout, re-planning every
    /// `replan_periods` control periods.
    pub fn open(
        node: &mut Node,
        name: &str,
        distro: Distro,
        replan_periods: u64,
    ) -> Result<Self, DdsError> {
        let client: Box<dyn PathActions> = match distro {
            Distro::Humble => Box::new(client::<Humble>(node, name)?),
            Distro::Jazzy => Box::new(client::<Jazzy>(node, name)?),
        };
        Ok(Self {
            client,
            planner: None,
            replan_periods: replan_periods.max(1),
            since_plan: 0,
            last_goal: None,
            counts: TreeCounts::default(),
            accept_us: Vec::new(),
        })
    }

    /// Makes the next [`Self::tick`] plan and send a path whatever the goal (a goal sent before
    /// the controller was discovered is lost).
    pub fn replan_now(&mut self) {
        self.last_goal = None;
    }

    /// At each period before its scan: a new path when the goal changed or a re-plan is due,
    /// planned from the robot's true pose (Nav2's localisation) in the episode's world and given
    /// in `map` (with `odom_in_map`) or `odom`; the path sent, if one was.
    pub fn tick(
        &mut self,
        env: &Env,
        obs: &Observation,
        goal_id: u8,
        stamp: Time,
        odom_in_map: Option<Planar>,
    ) -> Option<Path> {
        self.client.poll(&mut self.counts, None);
        if obs.time == 0.0 || self.planner.is_none() {
            let params = PlannerParams::burger(env.params());
            self.planner = Some(Planner::new(env.world_scenario(), params));
            self.last_goal = None;
        }
        let goal = Some((goal_id, obs.goal));
        self.since_plan += 1;
        if goal == self.last_goal && self.since_plan < self.replan_periods {
            return None;
        }
        self.since_plan = 0;
        self.last_goal = goal;
        let planner = self.planner.as_ref().expect("made above");
        let start = [obs.pose.x, obs.pose.y];
        let Ok(points) = planner.plan(start, [obs.goal.0, obs.goal.1]) else {
            self.counts.plans_failed += 1;
            return None;
        };
        let path = path_message(&points, stamp, odom_in_map);
        self.counts.goals_sent += 1;
        let request = self.client.send(path.clone())?;
        let sent = Instant::now();
        loop {
            if self.client.poll(&mut self.counts, Some(request)) {
                self.accept_us.push(sent.elapsed().as_micros() as u64);
                break;
            }
            if sent.elapsed() > ACCEPT_WAIT {
                break;
            }
            std::thread::sleep(Duration::from_micros(200));
        }
        Some(path)
    }

    /// What the tree sent and heard so far.
    pub fn counts(&self) -> TreeCounts {
        let mut sorted = self.accept_us.clone();
        sorted.sort_unstable();
        TreeCounts {
            accept_median_us: sorted.get(sorted.len() / 2).copied().unwrap_or(0),
            accept_max_us: sorted.last().copied().unwrap_or(0),
            ..self.counts
        }
    }
}

fn client<L: Layout>(node: &mut Node, name: &str) -> Result<Client<L>, DdsError>
where
    L::Goal: Serialize,
{
    let parsed = dds::parse_name(name)?;
    let qos = ActionClientQosPolicies {
        goal_service: dds::reliable_qos(),
        result_service: dds::reliable_qos(),
        cancel_service: dds::reliable_qos(),
        feedback_subscription: dds::reliable_qos(),
        status_subscription: dds::action_status_qos(),
    };
    let actions = node
        .create_action_client(nav2::SERVICE_MAPPING, &parsed, &nav2::action_type(), qos)
        .map_err(|e| DdsError::Create(format!("{e:?}")))?;
    Ok(Client {
        actions,
        pending: Vec::new(),
    })
}

/// The planner's points (world = odometry frame at the reset) as a `nav_msgs/Path` in `map`
/// (with `odom_in_map`) or `odom`.
fn path_message(points: &[[f32; 2]], stamp: Time, odom_in_map: Option<Planar>) -> Path {
    let frame = if odom_in_map.is_some() { "map" } else { "odom" };
    let header = Header {
        stamp,
        frame_id: frame.into(),
    };
    let poses = points
        .iter()
        .map(|p| {
            let world = (f64::from(p[0]), f64::from(p[1]));
            let (x, y) = odom_in_map.map_or(world, |odom| odom.apply(world));
            PoseStamped {
                header: header.clone(),
                pose: Pose {
                    position: Point { x, y, z: 0.0 },
                    orientation: Quaternion::from_yaw(0.0),
                },
            }
        })
        .collect();
    Path { header, poses }
}
