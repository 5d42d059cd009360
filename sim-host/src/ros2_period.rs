//! One control period of the simulated robot as the ROS 2 messages a TurtleBot3 publishes:
//! `/tf` (`odom` -> `base_footprint`, and `map` -> `odom` when the odometry frame sits in a map),
//! the goal, `/odom` and `/scan`, all stamped with the simulated time. What `sim-host ros2-robot`
//! sends each period, and what a run's MCAP recording holds.

use turtlenav_ros2::msgs::{
    Header, LaserScan, Odometry, Point, Pose, PoseStamped, PoseWithCovariance, Quaternion, Time,
};
use turtlenav_ros2::tf::{Planar, TfMessage};

use crate::{Env, Observation};

/// One period's messages, in the order the robot sends them.
#[derive(Clone, Debug, PartialEq)]
pub struct PeriodMessages {
    /// `odom` -> `base_footprint`, then `map` -> `odom` with a map.
    pub transforms: Vec<TfMessage>,
    /// The goal: in `map` with a map, else in `odom` (the world frame at the reset).
    pub goal: PoseStamped,
    /// The pose the robot senses of itself, in `odom`.
    pub odometry: Odometry,
    /// The sensor's beams (or the paper's 24 rays as a 24-beam scan), in `base_scan`.
    pub scan: LaserScan,
    /// Where `odom` sits in `map` (the `map` -> `odom` of `transforms`), when there is a map.
    pub odom_in_map: Option<Planar>,
}

/// The stamp of period `k` of a run (counted from 1 over all its episodes, so stamps only grow):
/// `k` control periods of simulated time, as the simulated robot stamps its messages.
pub fn period_stamp(k: u64, control_period: f32) -> Time {
    Time::from_seconds(k as f64 * f64::from(control_period))
}

fn pose(x: f64, y: f64, yaw: f64) -> Pose {
    Pose {
        position: Point { x, y, z: 0.0 },
        orientation: Quaternion::from_yaw(yaw),
    }
}

impl PeriodMessages {
    /// The messages of the period whose observation is `obs`, stamped `stamp`; `odom_in_map` is
    /// where the odometry frame sits in `map`, if anywhere.
    pub fn of(env: &Env, obs: &Observation, stamp: Time, odom_in_map: Option<Planar>) -> Self {
        let header = |frame: &str| Header {
            stamp,
            frame_id: frame.into(),
        };
        let robot = Planar {
            x: f64::from(obs.odom.x),
            y: f64::from(obs.odom.y),
            yaw: f64::from(obs.odom.yaw),
        };
        let mut transforms = vec![TfMessage::one(header("odom"), "base_footprint", robot)];
        let goal = (f64::from(obs.goal.0), f64::from(obs.goal.1));
        let (goal_frame, (x, y)) = match odom_in_map {
            Some(odom) => {
                transforms.push(TfMessage::one(header("map"), "odom", odom));
                ("map", odom.apply(goal))
            }
            None => ("odom", goal),
        };
        Self {
            transforms,
            goal: PoseStamped {
                header: header(goal_frame),
                pose: pose(x, y, 0.0),
            },
            odometry: Odometry {
                header: header("odom"),
                child_frame_id: "base_footprint".into(),
                pose: PoseWithCovariance {
                    pose: pose(robot.x, robot.y, robot.yaw),
                    ..PoseWithCovariance::default()
                },
                ..Odometry::default()
            },
            scan: laser_scan(env, obs, header("base_scan")),
            odom_in_map,
        }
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
