//! The robot's frame: its pose in the world, the fan of the state's 24 rays, and angles wrapped
//! to (-pi, pi]. What the state ([`crate::state`]) and the motion of others ([`crate::motion`])
//! both stand on, in a module of its own so that neither imports the other's basics.

/// Number of LIDAR rays in the state (LDS-01 downsampled to 24, ray 0 ahead, counter-clockwise).
pub const N_RAYS: usize = 24;

/// Angle between two rays (rad).
pub const RAY_STEP: f32 = core::f32::consts::TAU / N_RAYS as f32;

/// Planar pose of the robot in the world frame.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Pose {
    /// x position (m).
    pub x: f32,
    /// y position (m).
    pub y: f32,
    /// Heading (rad, counter-clockwise from +x, REP-103).
    pub yaw: f32,
}

/// Wraps an angle to (-pi, pi].
pub fn wrap_angle(angle: f32) -> f32 {
    use core::f32::consts::{PI, TAU};
    if !angle.is_finite() {
        return 0.0;
    }
    let mut a = libm::remainderf(angle, TAU); // in [-pi, pi]
    if a <= -PI {
        a += TAU;
    }
    a
}
