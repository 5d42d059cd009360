//! `sim-host ros2-robot`: the simulated TurtleBot3 as a ROS 2 robot, what `turtlenav-ros2` (or
//! any ROS 2 controller) drives, as `sim-host robot` is for the CAN bus.
//!
//! Every control period the robot publishes the goal (`/goal_pose`, in the odometry frame, which
//! is the world frame at the reset), the odometry (`/odom`, the pose the robot senses of itself)
//! and the scan (`/scan`: the [`ScanModel`]'s beams, faults encoded as the sensor's driver does;
//! the paper's 24 rays as a 24-beam scan), all stamped with the simulated time, then takes the
//! command answering that scan from `/cmd_vel`. A twist that is exactly an action's saturated
//! twist steps the world with that action (so a policy node on the same episodes moves the robot
//! bit for bit as `trainer-host eval` does); any other twist becomes wheel speeds.
//!
//! With `--twist-stamped` the answer is the `TwistStamped` stamped with the scan's stamp; with
//! `Twist` it is the first twist after the scan (older ones are dropped first). Clocks, episodes
//! and figures: [`crate::robot_loop`], whose [`Transport`] this module's link is.
//!
//! Before the first period the robot waits for a controller: it publishes the first period's
//! goal, odometry and scan (stamp 0) every 0.1 s until a twist that moves the robot comes back,
//! so that discovery is over and the controller holds the goal. Episode `e` of `--seed S` is
//! `trainer-host eval --seed S`'s episode `e`.
//!
//! With `--follow-path` the robot plays Nav2's behaviour tree instead of sending `/goal_pose`
//! ([`crate::nav2_tree`]): each goal becomes a path planned on the scenario's map, sent to the
//! controller's `FollowPath` action and re-planned every `--replan-period-s`.

use std::io::Write;
use std::time::{Duration, Instant};

use policy_core::{N_ACTIONS, WheelCommand};
use ros2_client::{Publisher, Subscription};
use smol::Timer;
use smol::future::FutureExt;
use turtlenav_ros2::dds::{self, DdsError};
use turtlenav_ros2::msgs::{LaserScan, Odometry, PoseStamped, Time, Twist, TwistStamped};
use turtlenav_ros2::nav2::Distro;
use turtlenav_ros2::tf::{Planar, TfMessage};

use crate::mcap_log::{McapLog, McapLogError, Topics};
use crate::nav2_tree::BehaviourTree;

use crate::robot_loop::{RobotEnvError, RobotLoopConfig, Transport};
use crate::robot_report::RobotReport;
use crate::rollout::{Command, eval_episode_seed};
use crate::ros2_period::PeriodMessages;
use crate::sensor::{DriveModel, ScanModel};
use crate::trajectory::TrajectoryError;
use crate::{Env, Observation};

/// Why a ROS 2 robot run stopped.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Ros2RobotError {
    /// The world could not be made (the scenario, or a sensor or drive option).
    #[error(transparent)]
    Env(#[from] RobotEnvError),
    /// DDS could not be set up.
    #[error(transparent)]
    Dds(#[from] DdsError),
    /// The console or a file failed.
    #[error("{0}")]
    Io(#[from] std::io::Error),
    /// The trajectory file could not be written.
    #[error(transparent)]
    Trajectory(#[from] TrajectoryError),
    /// The config could not be written next to the trajectory.
    #[error("cannot write the config: {0}")]
    Config(#[from] toml::ser::Error),
    /// The MCAP recording (`--mcap`) failed.
    #[error(transparent)]
    Mcap(#[from] McapLogError),
    /// No controller answered before the first period.
    #[error(
        "no controller answered on domain {domain} within {seconds} s (is turtlenav-ros2 running on the same ROS_DOMAIN_ID?)"
    )]
    NoController {
        /// The domain id.
        domain: u16,
        /// How long the robot waited.
        seconds: f32,
    },
    /// Lock-step: no answer to this many scans in a row.
    #[error("no answer to {0} scans in a row: the controller stopped answering")]
    Lost(u32),
}

/// Settings of `sim-host ros2-robot`.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::Args))]
pub struct Ros2RobotConfig {
    /// The LIDAR published on `/scan`: a preset (`paper`, `lds01`, `lds02`) or a TOML inline
    /// table (docs/SPEC.md section 22). Default `lds01`: 360 beams, invalid returns as 0.0.
    #[cfg_attr(feature = "cli", arg(long, default_value = "lds01", value_parser = ScanModel::parse_arg))]
    pub scan: ScanModel,
    /// Command latency, wheel noise, odometry drift (docs/SPEC.md section 22). Default none.
    #[cfg_attr(feature = "cli", arg(long, default_value = "none", value_parser = DriveModel::parse_arg))]
    pub drive: DriveModel,
    /// Longest wait for a controller before the first period (s). Default 30.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 30.0))]
    pub wait_for_controller_s: f32,
    /// ROS domain id. Default: `ROS_DOMAIN_ID`, 0 when unset.
    #[cfg_attr(feature = "cli", arg(long))]
    pub domain_id: Option<u16>,
    /// Keep DDS on 127.0.0.1.
    #[cfg_attr(feature = "cli", arg(long))]
    pub localhost_only: bool,
    /// Take `geometry_msgs/TwistStamped` commands (stamped with the scan they answer) instead of
    /// `Twist`.
    #[cfg_attr(feature = "cli", arg(long))]
    pub twist_stamped: bool,
    /// The scan's topic.
    #[cfg_attr(feature = "cli", arg(long, default_value = "/scan"))]
    pub scan_topic: String,
    /// The odometry's topic.
    #[cfg_attr(feature = "cli", arg(long, default_value = "/odom"))]
    pub odom_topic: String,
    /// The goal's topic.
    #[cfg_attr(feature = "cli", arg(long, default_value = "/goal_pose"))]
    pub goal_topic: String,
    /// The command's topic.
    #[cfg_attr(feature = "cli", arg(long, default_value = "/cmd_vel"))]
    pub cmd_vel_topic: String,
    /// Where the odometry frame sits in a `map` frame, `X,Y,YAW` (m, m, rad): publishes `map` ->
    /// `odom` on `/tf` each period, as AMCL or SLAM Toolbox would, and the goal in `map`, so
    /// the controller must carry it through TF. Default: none (the goal in `odom`). `/tf` always
    /// has `odom` -> `base_footprint`.
    #[cfg_attr(feature = "cli", arg(long, value_parser = parse_map_offset, allow_hyphen_values = true))]
    pub map_offset: Option<[f64; 3]>,
    /// Play Nav2's behaviour tree: send each goal as a path planned on the scenario's map
    /// (`sim_host::planner`) to the controller's `FollowPath` action, re-planned every
    /// `--replan-period-s`, instead of publishing it on the goal topic. The controller's goal
    /// tolerance must be below the scenario's goal radius (0.2 m), or it stops short of it.
    #[cfg_attr(feature = "cli", arg(long))]
    #[serde(default)]
    pub follow_path: bool,
    /// Seconds between re-plans (`--follow-path`). Default 1.0: the `RateController hz="1.0"`
    /// of Nav2's `navigate_w_replanning_and_recovery.xml`.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 1.0))]
    #[serde(default = "default_replan_period")]
    pub replan_period_s: f32,
    /// The `FollowPath` action's name (`--follow-path`).
    #[cfg_attr(feature = "cli", arg(long, default_value = "/follow_path"))]
    #[serde(default = "default_follow_path_action")]
    pub follow_path_action: String,
    /// Record the run as MCAP with ROS 2's message encoding (docs/ROS2.md, "Replaying a run"):
    /// every period's messages as published, and the command that answered it.
    #[cfg_attr(feature = "cli", arg(long))]
    #[serde(default)]
    pub mcap: Option<std::path::PathBuf>,
    /// Write the behaviour tree's counts (`--follow-path`: goals sent, accepted, results by end,
    /// plans that failed, the time to each acceptance) to this JSON file at the end.
    #[cfg_attr(feature = "cli", arg(long))]
    #[serde(default)]
    pub tree_report: Option<std::path::PathBuf>,
    /// The `FollowPath` layout to speak (`--follow-path`): the controller's `--nav2-distro`.
    #[cfg_attr(feature = "cli", arg(long, value_enum, default_value_t = Distro::Humble))]
    #[serde(default)]
    pub nav2_distro: Distro,
    /// Scenario, seed, episodes, clock, trajectory, report.
    #[cfg_attr(feature = "cli", command(flatten))]
    #[serde(flatten)]
    pub run: RobotLoopConfig,
}

fn default_replan_period() -> f32 {
    1.0
}

fn default_follow_path_action() -> String {
    "/follow_path".into()
}

/// `X,Y,YAW` as three finite numbers.
pub fn parse_map_offset(text: &str) -> Result<[f64; 3], String> {
    let parts: Vec<f64> = text
        .split(',')
        .map(|p| p.trim().parse::<f64>().map_err(|e| format!("{p:?}: {e}")))
        .collect::<Result<_, _>>()?;
    match parts[..] {
        [x, y, yaw] if parts.iter().all(|v| v.is_finite()) => Ok([x, y, yaw]),
        _ => Err(format!("{text:?}: want X,Y,YAW, three finite numbers")),
    }
}

/// The command reader of either type.
enum CommandReader {
    Plain(Subscription<Twist>),
    Stamped(Subscription<TwistStamped>),
}

impl CommandReader {
    /// The next command until `deadline`: `(twist, stamp)` (the stamp is `None` for a `Twist`);
    /// `None` when the deadline passes. Undecodable samples are skipped.
    fn next(&self, deadline: Instant) -> Option<(Twist, Option<Time>)> {
        smol::block_on(async {
            loop {
                let taken = async {
                    Some(match self {
                        Self::Plain(s) => s.async_take().await.map(|(t, _)| (t, None)).ok(),
                        Self::Stamped(s) => s
                            .async_take()
                            .await
                            .map(|(t, _)| (t.twist, Some(t.header.stamp)))
                            .ok(),
                    })
                }
                .or(async {
                    Timer::at(deadline).await;
                    None
                })
                .await;
                match taken {
                    Some(Some(answer)) => return Some(answer),
                    Some(None) => continue,
                    None => return None,
                }
            }
        })
    }

    /// Drops every command received so far.
    fn drain(&self) {
        match self {
            Self::Plain(s) => while let Ok(Some(_)) = s.take() {},
            Self::Stamped(s) => while let Ok(Some(_)) = s.take() {},
        }
    }
}

/// The robot's ROS 2 side.
struct Ros2Link {
    scans: Publisher<LaserScan>,
    odometry: Publisher<Odometry>,
    goals: Publisher<PoseStamped>,
    transforms: Publisher<TfMessage>,
    /// `odom`'s pose in `map` (`--map-offset`).
    odom_in_map: Option<Planar>,
    /// Nav2's behaviour tree (`--follow-path`): goals go as paths, not on the goal topic.
    tree: Option<BehaviourTree>,
    /// The recording (`--mcap`).
    log: Option<McapLog>,
    commands: CommandReader,
    /// Periods published so far: the next stamp is this many control periods (the wait for a
    /// controller is stamp 0), simulated time over the whole run, so stamps only grow.
    periods: u64,
    /// The stamp of the last period sent, which a stamped answer must carry.
    stamp: Time,
    /// Kept alive for the readers and writers.
    _node: ros2_client::Node,
}

impl Ros2Link {
    fn open(
        config: &Ros2RobotConfig,
        domain: u16,
        control_period: f32,
    ) -> Result<Self, Ros2RobotError> {
        let mut node = dds::node("turtlenav_sim_robot", domain, config.localhost_only)?;
        // Reliable, so that lock-step loses no period; a best-effort reader matches it too.
        let qos = dds::reliable_qos;
        let commands = if config.twist_stamped {
            CommandReader::Stamped(dds::subscription(&mut node, &config.cmd_vel_topic, qos())?)
        } else {
            CommandReader::Plain(dds::subscription(&mut node, &config.cmd_vel_topic, qos())?)
        };
        let tree = if config.follow_path {
            let periods = config.replan_period_s / control_period;
            Some(BehaviourTree::open(
                &mut node,
                &config.follow_path_action,
                config.nav2_distro,
                periods.round().max(1.0) as u64,
            )?)
        } else {
            None
        };
        let log = match &config.mcap {
            Some(path) => Some(McapLog::create_with_topics(
                path,
                &Topics {
                    scan: config.scan_topic.clone(),
                    odom: config.odom_topic.clone(),
                    goal: config.goal_topic.clone(),
                    cmd_vel: config.cmd_vel_topic.clone(),
                    plan: config.follow_path.then(|| "/plan".into()),
                },
            )?),
            None => None,
        };
        Ok(Self {
            tree,
            log,
            scans: dds::publisher(&mut node, &config.scan_topic, qos())?,
            odometry: dds::publisher(&mut node, &config.odom_topic, qos())?,
            goals: dds::publisher(&mut node, &config.goal_topic, qos())?,
            transforms: dds::publisher(&mut node, "/tf", dds::tf_qos())?,
            odom_in_map: config.map_offset.map(|[x, y, yaw]| Planar { x, y, yaw }),
            commands,
            periods: 1,
            stamp: Time::default(),
            _node: node,
        })
    }

    /// Publishes the transforms, the goal, the odometry and the scan of one period, in that
    /// order: a goal in `map` is taken with the transforms sent before it. A full send window
    /// means the controller is gone; the missed answer shows it.
    fn publish(&self, period: PeriodMessages) {
        for transform in period.transforms {
            let _ = self.transforms.publish(transform);
        }
        if self.tree.is_none() {
            let _ = self.goals.publish(period.goal);
        }
        let _ = self.odometry.publish(period.odometry);
        let _ = self.scans.publish(period.scan);
    }
}

/// The command a twist is: an action when it is exactly one's saturated twist, else wheels.
fn command_of(env: &Env, twist: &Twist) -> Command {
    let (v, w) = (twist.linear.x as f32, twist.angular.z as f32);
    let p = env.params();
    let robot = &p.robot;
    for a in 0..N_ACTIONS {
        let (av, aw) = robot.twist(robot.command(&p.actions, a));
        if av.to_bits() == v.to_bits() && aw.to_bits() == w.to_bits() {
            return Command::Action(a);
        }
    }
    if v.is_finite() && w.is_finite() {
        Command::Wheels(robot.wheels(v, w))
    } else {
        Command::Wheels(WheelCommand::STOP)
    }
}

impl Transport for Ros2Link {
    type Error = Ros2RobotError;

    fn send(&mut self, env: &Env, obs: &Observation, goal_id: u8) -> Result<(), Ros2RobotError> {
        self.stamp = crate::ros2_period::period_stamp(self.periods, env.params().control_period);
        self.periods += 1;
        self.commands.drain();
        if let Some(tree) = &mut self.tree
            && let Some(path) = tree.tick(env, obs, goal_id, self.stamp, self.odom_in_map)
            && let Some(log) = &mut self.log
        {
            log.plan(&path)?;
        }
        let period = PeriodMessages::of(env, obs, self.stamp, self.odom_in_map);
        if let Some(log) = &mut self.log {
            log.period(env, &period)?;
        }
        self.publish(period);
        Ok(())
    }

    fn answer(&mut self, env: &Env, deadline: Instant) -> Result<Option<Command>, Ros2RobotError> {
        while let Some((twist, answered)) = self.commands.next(deadline) {
            if answered.is_none_or(|s| s == self.stamp) {
                if let Some(log) = &mut self.log {
                    log.command(&twist, self.stamp)?;
                }
                return Ok(Some(command_of(env, &twist)));
            }
        }
        Ok(None)
    }

    fn lost(&self, scans: u32) -> Ros2RobotError {
        Ros2RobotError::Lost(scans)
    }
}

/// Runs the robot over ROS 2; prints goals and collisions as they happen.
pub fn run(config: &Ros2RobotConfig, out: &mut impl Write) -> Result<RobotReport, Ros2RobotError> {
    let mut env = config.run.env(config.scan, config.drive)?;
    let domain = match config.domain_id {
        Some(d) => dds::parse_domain_id(&d.to_string())?,
        None => dds::domain_id_from_env()?,
    };
    let mut link = Ros2Link::open(config, domain, env.params().control_period)?;
    // Wait for a controller that drives: the first episode's first period, stamp 0.
    let first = env.reset(eval_episode_seed(config.run.seed, 0));
    let waited = Instant::now();
    let mut tries = 0u64;
    loop {
        if let Some(tree) = &mut link.tree {
            // Each try a new goal: one sent before discovery ended is lost.
            if tries.is_multiple_of(5) {
                tree.replan_now();
            }
            let _ = tree.tick(&env, &first, 0, Time::default(), link.odom_in_map);
            tries += 1;
        }
        // Not recorded: the same stamp-0 period until a controller answers.
        link.publish(PeriodMessages::of(
            &env,
            &first,
            Time::default(),
            link.odom_in_map,
        ));
        let moved = link
            .commands
            .next(Instant::now() + Duration::from_millis(100))
            .is_some_and(|(t, _)| !t.is_zero());
        if moved {
            break;
        }
        if waited.elapsed().as_secs_f32() > config.wait_for_controller_s {
            return Err(Ros2RobotError::NoController {
                domain,
                seconds: config.wait_for_controller_s,
            });
        }
    }
    writeln!(
        out,
        "robot/ros2: controller answering after {:.1} s; domain {domain}",
        waited.elapsed().as_secs_f32()
    )?;
    let report = crate::robot_loop::run(&config.run, config, &mut env, &mut link, out)?;
    if let Some(log) = link.log.take() {
        log.finish()?;
    }
    if let Some(tree) = &link.tree {
        let counts = serde_json::to_string(&tree.counts()).unwrap_or_default();
        writeln!(out, "robot/ros2: follow_path {counts}")?;
        if let Some(path) = &config.tree_report {
            std::fs::write(path, counts + "\n")
                .map_err(|e| std::io::Error::new(e.kind(), format!("{}: {e}", path.display())))?;
        }
    }
    Ok(report)
}
