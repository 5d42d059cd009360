//! The ROS 2 messages the node and the simulated robot exchange, as serde structs in the field
//! order of their `.msg` files: CDR carries no field names, so the order *is* the format. Fixed
//! arrays (`float64[36]`) are Rust arrays, which CDR writes without a length; sequences are
//! `Vec`s. Each type's DDS name is `pkg::msg::dds_::Type_` ([`MsgType`]); a topic `/x` is `rt/x`
//! on the wire.

use serde::{Deserialize, Serialize};

/// A message type's ROS package and name (`sensor_msgs`, `LaserScan`).
pub trait MsgType {
    /// The package.
    const PACKAGE: &'static str;
    /// The type's name in the package.
    const NAME: &'static str;
}

macro_rules! msg_type {
    ($t:ty, $pkg:literal, $name:literal) => {
        impl MsgType for $t {
            const PACKAGE: &'static str = $pkg;
            const NAME: &'static str = $name;
        }
    };
}

/// `builtin_interfaces/msg/Time`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
pub struct Time {
    /// Seconds.
    pub sec: i32,
    /// Nanoseconds within the second.
    pub nanosec: u32,
}

impl Time {
    /// `seconds` (>= 0) as a stamp, rounded to the nanosecond.
    pub fn from_seconds(seconds: f64) -> Self {
        let ns = (seconds.max(0.0) * 1e9).round() as u64;
        Self {
            sec: (ns / 1_000_000_000).min(i32::MAX as u64) as i32,
            nanosec: (ns % 1_000_000_000) as u32,
        }
    }

    /// The stamp in seconds.
    pub fn seconds(&self) -> f64 {
        f64::from(self.sec) + f64::from(self.nanosec) * 1e-9
    }
}

/// `std_msgs/msg/Header`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Header {
    /// When the data was taken.
    pub stamp: Time,
    /// The frame the data is in.
    pub frame_id: String,
}

/// `sensor_msgs/msg/LaserScan`: beam `k` at `angle_min + k * angle_increment` (rad,
/// counter-clockwise, 0 ahead).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct LaserScan {
    /// Stamp and frame (`base_scan` on a TurtleBot3).
    pub header: Header,
    /// Direction of the first beam (rad).
    pub angle_min: f32,
    /// Direction of the last beam (rad).
    pub angle_max: f32,
    /// Angle between beams (rad).
    pub angle_increment: f32,
    /// Time between beams (s).
    pub time_increment: f32,
    /// Time between scans (s).
    pub scan_time: f32,
    /// Closest valid range (m).
    pub range_min: f32,
    /// Farthest valid range (m).
    pub range_max: f32,
    /// Ranges (m); invalid returns are 0.0 (LDS-01), NaN (LDS-02) or inf.
    pub ranges: Vec<f32>,
    /// Intensities (device units; may be empty).
    pub intensities: Vec<f32>,
}
msg_type!(LaserScan, "sensor_msgs", "LaserScan");

/// `geometry_msgs/msg/Vector3`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Vector3 {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}

/// `geometry_msgs/msg/Twist`: the robot's command (`linear.x` m/s, `angular.z` rad/s).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Twist {
    /// Linear velocity (m/s).
    pub linear: Vector3,
    /// Angular velocity (rad/s).
    pub angular: Vector3,
}
msg_type!(Twist, "geometry_msgs", "Twist");

impl Twist {
    /// A planar twist: `v` forward (m/s), `omega` counter-clockwise (rad/s).
    pub fn planar(v: f32, omega: f32) -> Self {
        Self {
            linear: Vector3 {
                x: f64::from(v),
                ..Vector3::default()
            },
            angular: Vector3 {
                z: f64::from(omega),
                ..Vector3::default()
            },
        }
    }

    /// Whether every component is zero (a stop).
    pub fn is_zero(&self) -> bool {
        *self == Self::default()
    }
}

/// `geometry_msgs/msg/TwistStamped` (what Jazzy's navigation stack publishes).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TwistStamped {
    /// Stamp (the scan's it answers) and frame (`base_link`).
    pub header: Header,
    /// The command.
    pub twist: Twist,
}
msg_type!(TwistStamped, "geometry_msgs", "TwistStamped");

/// `geometry_msgs/msg/Point`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Point {
    /// x (m).
    pub x: f64,
    /// y (m).
    pub y: f64,
    /// z (m).
    pub z: f64,
}

/// `geometry_msgs/msg/Quaternion`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
    /// w.
    pub w: f64,
}

impl Default for Quaternion {
    fn default() -> Self {
        Self::from_yaw(0.0)
    }
}

impl Quaternion {
    /// A rotation of `yaw` (rad) about z.
    pub fn from_yaw(yaw: f64) -> Self {
        let (s, c) = (0.5 * yaw).sin_cos();
        Self {
            x: 0.0,
            y: 0.0,
            z: s,
            w: c,
        }
    }

    /// The rotation's yaw (rad, in [-pi, pi]), for any (not necessarily unit) quaternion; NaN for
    /// a zero or non-finite one.
    pub fn yaw(&self) -> f64 {
        let Self { x, y, z, w } = *self;
        let norm = x * x + y * y + z * z + w * w;
        if !(norm.is_finite() && norm > 0.0) {
            return f64::NAN;
        }
        // Scale-free form of atan2(2 (wz + xy), 1 - 2 (y^2 + z^2)).
        (2.0 * (w * z + x * y)).atan2(w * w + x * x - y * y - z * z)
    }
}

/// `geometry_msgs/msg/Transform`: a child frame's pose in its parent.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Transform {
    /// Translation (m).
    pub translation: Vector3,
    /// Rotation.
    pub rotation: Quaternion,
}

/// `geometry_msgs/msg/TransformStamped`: `header.frame_id` is the parent.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TransformStamped {
    /// Stamp and parent frame.
    pub header: Header,
    /// The child frame.
    pub child_frame_id: String,
    /// The child's pose in the parent.
    pub transform: Transform,
}

/// `geometry_msgs/msg/Pose`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// Position (m).
    pub position: Point,
    /// Orientation.
    pub orientation: Quaternion,
}

/// `geometry_msgs/msg/PoseStamped`: RViz's "2D Goal Pose" on `/goal_pose`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PoseStamped {
    /// Stamp and frame (the goal's frame: the node takes goals in the odometry frame).
    pub header: Header,
    /// The pose.
    pub pose: Pose,
}
msg_type!(PoseStamped, "geometry_msgs", "PoseStamped");

/// `geometry_msgs/msg/PoseWithCovariance`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PoseWithCovariance {
    /// The pose.
    pub pose: Pose,
    /// Row-major 6x6 covariance (`float64[36]`: an array, no length on the wire).
    pub covariance: [[f64; 6]; 6],
}

/// `geometry_msgs/msg/TwistWithCovariance`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TwistWithCovariance {
    /// The twist.
    pub twist: Twist,
    /// Row-major 6x6 covariance.
    pub covariance: [[f64; 6]; 6],
}

/// `nav_msgs/msg/Odometry` on `/odom`: the pose in the odometry frame.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Odometry {
    /// Stamp and frame (`odom`).
    pub header: Header,
    /// The body frame (`base_footprint` on a TurtleBot3).
    pub child_frame_id: String,
    /// The pose in `header.frame_id`.
    pub pose: PoseWithCovariance,
    /// The velocity in `child_frame_id`.
    pub twist: TwistWithCovariance,
}
msg_type!(Odometry, "nav_msgs", "Odometry");

/// `nav_msgs/msg/Path`: what Nav2's planner makes and its `FollowPath` action carries.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Path {
    /// Stamp and frame (`map` from Nav2's planner); the poses are in this frame.
    pub header: Header,
    /// The poses, start to end.
    pub poses: Vec<PoseStamped>,
}
msg_type!(Path, "nav_msgs", "Path");

/// `std_msgs/msg/String`: the node's status, one JSON object per message.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StringMsg {
    /// The text.
    pub data: String,
}
msg_type!(StringMsg, "std_msgs", "String");

#[cfg(test)]
mod tests {
    use super::*;
    use ros2_client::dds::rustdds::cdr_encoding::{from_bytes, to_vec};

    type Le = byteorder::LittleEndian;

    #[test]
    fn fixed_arrays_have_no_length_and_sequences_do() {
        let p = PoseWithCovariance {
            covariance: core::array::from_fn(|r| core::array::from_fn(|c| (6 * r + c) as f64)),
            ..PoseWithCovariance::default()
        };
        let bytes = to_vec::<_, Le>(&p).unwrap();
        // Pose: 7 f64, then the 36 covariances, no u32 length between.
        assert_eq!(bytes.len(), 7 * 8 + 36 * 8);
        assert_eq!(&bytes[64..72], &1.0f64.to_le_bytes());
        let (back, _) = from_bytes::<PoseWithCovariance, Le>(&bytes).unwrap();
        assert_eq!(back, p);
        let scan = LaserScan {
            ranges: vec![1.0, f32::NAN],
            ..LaserScan::default()
        };
        let bytes = to_vec::<_, Le>(&scan).unwrap();
        // Header (stamp 8, string "" as length 1 + NUL, padded), 7 f32, then u32 2 and 2 f32,
        // then u32 0.
        let (back, _) = from_bytes::<LaserScan, Le>(&bytes).unwrap();
        assert_eq!(back.ranges.len(), 2);
        assert!(back.ranges[1].is_nan());
    }

    #[test]
    fn yaw_survives_the_quaternion_in_f32() {
        for k in -400..=400 {
            let yaw = k as f32 * 0.00787;
            let yaw = policy_core::state::wrap_angle(yaw);
            let back = Quaternion::from_yaw(f64::from(yaw)).yaw() as f32;
            assert_eq!(back.to_bits(), yaw.to_bits(), "{yaw}");
        }
        assert!(
            Quaternion {
                x: 0.0,
                y: 0.0,
                z: 0.0,
                w: 0.0
            }
            .yaw()
            .is_nan()
        );
        let t = Time::from_seconds(12.3456789);
        assert_eq!((t.sec, t.nanosec), (12, 345_678_900));
    }
}
