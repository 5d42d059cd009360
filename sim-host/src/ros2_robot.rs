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

use std::io::Write;
use std::time::{Duration, Instant};

use policy_core::{N_ACTIONS, WheelCommand};
use ros2_client::{Publisher, Subscription};
use smol::Timer;
use smol::future::FutureExt;
use turtlenav_ros2::dds::{self, DdsError};
use turtlenav_ros2::msgs::{
    Header, LaserScan, Odometry, Point, Pose, PoseStamped, PoseWithCovariance, Quaternion, Time,
    Twist, TwistStamped,
};
use turtlenav_ros2::tf::{Planar, TfMessage};

use crate::robot_loop::{RobotEnvError, RobotLoopConfig, Transport};
use crate::robot_report::RobotReport;
use crate::rollout::{Command, eval_episode_seed};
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
    /// Scenario, seed, episodes, clock, trajectory, report.
    #[cfg_attr(feature = "cli", command(flatten))]
    #[serde(flatten)]
    pub run: RobotLoopConfig,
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
    fn open(config: &Ros2RobotConfig, domain: u16) -> Result<Self, DdsError> {
        let mut node = dds::node("turtlenav_sim_robot", domain, config.localhost_only)?;
        // Reliable, so that lock-step loses no period; a best-effort reader matches it too.
        let qos = dds::reliable_qos;
        let commands = if config.twist_stamped {
            CommandReader::Stamped(dds::subscription(&mut node, &config.cmd_vel_topic, qos())?)
        } else {
            CommandReader::Plain(dds::subscription(&mut node, &config.cmd_vel_topic, qos())?)
        };
        Ok(Self {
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

    /// Publishes the goal, the odometry and the scan of one period, in that order.
    fn publish(&self, env: &Env, obs: &Observation, stamp: Time) {
        let header = |frame: &str| Header {
            stamp,
            frame_id: frame.into(),
        };
        let pose = |x: f32, y: f32, yaw: f32| Pose {
            position: Point {
                x: f64::from(x),
                y: f64::from(y),
                z: 0.0,
            },
            orientation: Quaternion::from_yaw(f64::from(yaw)),
        };
        // The transforms first: a goal in `map` is taken with the transforms sent before it.
        // A full send window means the controller is gone; the missed answer shows it.
        let robot = Planar {
            x: f64::from(obs.odom.x),
            y: f64::from(obs.odom.y),
            yaw: f64::from(obs.odom.yaw),
        };
        let _ = self
            .transforms
            .publish(TfMessage::one(header("odom"), "base_footprint", robot));
        let goal = (f64::from(obs.goal.0), f64::from(obs.goal.1));
        let (goal_frame, (x, y)) = match self.odom_in_map {
            Some(odom) => {
                let _ = self
                    .transforms
                    .publish(TfMessage::one(header("map"), "odom", odom));
                ("map", odom.apply(goal))
            }
            None => ("odom", goal),
        };
        let _ = self.goals.publish(PoseStamped {
            header: header(goal_frame),
            pose: Pose {
                position: Point { x, y, z: 0.0 },
                orientation: Quaternion::from_yaw(0.0),
            },
        });
        let _ = self.odometry.publish(Odometry {
            header: header("odom"),
            child_frame_id: "base_footprint".into(),
            pose: PoseWithCovariance {
                pose: pose(obs.odom.x, obs.odom.y, obs.odom.yaw),
                ..PoseWithCovariance::default()
            },
            ..Odometry::default()
        });
        let _ = self
            .scans
            .publish(laser_scan(env, obs, header("base_scan")));
    }
}

/// The scan of `obs` as a LaserScan: the sensor's beams, or the paper's 24 rays.
fn laser_scan(env: &Env, obs: &Observation, header: Header) -> LaserScan {
    let params = env.params();
    let (ranges, geometry, range_min, range_max) = if params.scan.is_paper_rays() {
        let g = policy_core::ScanGeometry::full_turn(obs.ranges.len());
        (
            obs.ranges.to_vec(),
            g,
            params.lidar.range_min,
            params.lidar.range_max,
        )
    } else {
        (
            env.beams().to_vec(),
            env.scan_geometry(),
            params.scan.range_min.max(params.lidar.range_min),
            params.scan.range_max,
        )
    };
    let n = ranges.len();
    LaserScan {
        header,
        angle_min: geometry.angle_min,
        angle_max: geometry.angle_min + geometry.angle_increment * (n as f32 - 1.0),
        angle_increment: geometry.angle_increment,
        time_increment: params.control_period / n as f32,
        scan_time: params.control_period,
        range_min,
        range_max,
        ranges,
        intensities: Vec::new(),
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

    fn send(&mut self, env: &Env, obs: &Observation, _: u8) -> Result<(), Ros2RobotError> {
        self.stamp =
            Time::from_seconds(self.periods as f64 * f64::from(env.params().control_period));
        self.periods += 1;
        self.commands.drain();
        self.publish(env, obs, self.stamp);
        Ok(())
    }

    fn answer(&mut self, env: &Env, deadline: Instant) -> Result<Option<Command>, Ros2RobotError> {
        while let Some((twist, answered)) = self.commands.next(deadline) {
            if answered.is_none_or(|s| s == self.stamp) {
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
    let mut link = Ros2Link::open(config, domain)?;
    // Wait for a controller that drives: the first episode's first period, stamp 0.
    let first = env.reset(eval_episode_seed(config.run.seed, 0));
    let waited = Instant::now();
    loop {
        link.publish(&env, &first, Time::default());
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
    crate::robot_loop::run(&config.run, config, &mut env, &mut link, out)
}
