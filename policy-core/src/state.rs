//! The 28-value state of the paper's Eq. 10 (`SPEC.md` section 2):
//! `[r_0 .. r_23, d_g, theta_g, d_o, n]`.
//!
//! # Range cleaning rule
//! A LIDAR driver reports "no return" in several ways (0, `inf`, `NaN`, a value past the maximum).
//! Every range goes through [`LidarLimits::clean`] before it enters the state:
//! - non-finite, zero or negative, or above `range_max` -> `range_max` (no return, SPEC section 1);
//! - positive but below `range_min` -> `range_min` (something is closer than the sensor can see:
//!   keep it as close as it can be, never as "free").
//!
//! The minimum range `d_o` and its index `n` are taken over the cleaned ranges (first index on ties).

/// Number of LIDAR rays in the state (LDS-01 downsampled to 24, ray 0 ahead, counter-clockwise).
pub const N_RAYS: usize = 24;
/// Length of the state vector: 24 ranges, goal distance, goal bearing, minimum range, its index.
pub const STATE_LEN: usize = N_RAYS + 4;

/// Index of `d_g` (distance to the goal, m) in the state.
pub const IDX_GOAL_DISTANCE: usize = N_RAYS;
/// Index of `theta_g` (goal bearing relative to heading, rad, (-pi, pi], + = left) in the state.
pub const IDX_GOAL_BEARING: usize = N_RAYS + 1;
/// Index of `d_o` (minimum cleaned range, m) in the state.
pub const IDX_MIN_RANGE: usize = N_RAYS + 2;
/// Index of `n` (index of the minimum range, 0..23) in the state.
pub const IDX_MIN_INDEX: usize = N_RAYS + 3;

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

/// Range limits of the LIDAR, used to clean raw ranges.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LidarLimits {
    /// Closest measurable range (m). Default 0.12: LDS-01 datasheet (SPEC section 1).
    pub range_min: f32,
    /// Farthest range, also the "no return" value (m). Default 3.5: LDS-01 datasheet (SPEC section 1).
    pub range_max: f32,
}

impl Default for LidarLimits {
    fn default() -> Self {
        Self::LDS01
    }
}

impl LidarLimits {
    /// The LDS-01 on the TurtleBot3 Burger: 0.12 to 3.5 m.
    pub const LDS01: Self = Self {
        range_min: 0.12,
        range_max: 3.5,
    };

    /// Applies the module's range cleaning rule to one raw range.
    pub fn clean(&self, raw: f32) -> f32 {
        // One float comparison pair: NaN fails both, +inf fails the second, -inf the first (the
        // Cortex-M7 pays ~40 instructions per ray for `is_finite` done on the bits).
        if !(raw > 0.0 && raw <= self.range_max) {
            self.range_max
        } else if raw < self.range_min {
            self.range_min
        } else {
            raw
        }
    }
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

/// Builds the 28-value state from raw ranges, the robot pose and the goal position (m).
///
/// A non-finite pose or goal (a corrupt odometry frame) makes distance and bearing non-finite;
/// those are replaced by 0 so that no NaN reaches the network.
pub fn assemble_state(
    ranges: &[f32; N_RAYS],
    pose: Pose,
    goal: (f32, f32),
    limits: &LidarLimits,
) -> [f32; STATE_LEN] {
    let mut state = [0.0f32; STATE_LEN];
    let mut min_range = f32::INFINITY;
    let mut min_index = 0usize;
    for (i, &raw) in ranges.iter().enumerate() {
        let r = limits.clean(raw);
        state[i] = r;
        if r < min_range {
            min_range = r;
            min_index = i;
        }
    }
    let dx = goal.0 - pose.x;
    let dy = goal.1 - pose.y;
    // Not `hypotf`, which computes in f64 (soft-float on the M7, ~350 instructions): `sqrtf` is
    // correctly rounded on every target, so host and robot still agree bit for bit, and
    // coordinates in metres cannot overflow the squares.
    let distance = libm::sqrtf(dx * dx + dy * dy);
    let bearing = wrap_angle(libm::atan2f(dy, dx) - pose.yaw);
    state[IDX_GOAL_DISTANCE] = if distance.is_finite() { distance } else { 0.0 };
    state[IDX_GOAL_BEARING] = if bearing.is_finite() { bearing } else { 0.0 };
    state[IDX_MIN_RANGE] = min_range;
    state[IDX_MIN_INDEX] = min_index as f32;
    state
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::f32::consts::{FRAC_PI_2, PI};

    const L: LidarLimits = LidarLimits::LDS01;

    #[test]
    fn cleaning_rule_covers_every_bad_range() {
        assert_eq!(L.clean(f32::NAN), 3.5);
        assert_eq!(L.clean(f32::INFINITY), 3.5);
        assert_eq!(L.clean(f32::NEG_INFINITY), 3.5);
        assert_eq!(L.clean(0.0), 3.5);
        assert_eq!(L.clean(-0.3), 3.5);
        assert_eq!(L.clean(7.0), 3.5);
        assert_eq!(L.clean(0.05), 0.12);
        assert_eq!(L.clean(1.25), 1.25);
        assert_eq!(L.clean(3.5), 3.5);
        assert_eq!(L.clean(0.12), 0.12);
    }

    #[test]
    fn state_layout_matches_eq10() {
        let mut ranges = [2.0f32; N_RAYS];
        ranges[5] = 0.4;
        ranges[9] = 0.4; // tie: first index wins
        ranges[3] = f32::NAN; // cleaned to 3.5
        let pose = Pose {
            x: 1.0,
            y: 1.0,
            yaw: FRAC_PI_2,
        };
        // Goal straight to the robot's left (world -x from a robot facing +y).
        let s = assemble_state(&ranges, pose, (0.0, 1.0), &L);
        assert_eq!(s[3], 3.5);
        assert_eq!(s[IDX_GOAL_DISTANCE], 1.0);
        assert!((s[IDX_GOAL_BEARING] - FRAC_PI_2).abs() < 1e-6);
        assert_eq!(s[IDX_MIN_RANGE], 0.4);
        assert_eq!(s[IDX_MIN_INDEX], 5.0);
    }

    #[test]
    fn goal_on_the_right_is_negative_and_behind_is_pi() {
        let ranges = [3.5f32; N_RAYS];
        let s = assemble_state(&ranges, Pose::default(), (0.0, -2.0), &L);
        assert!((s[IDX_GOAL_BEARING] + FRAC_PI_2).abs() < 1e-6);
        let s = assemble_state(&ranges, Pose::default(), (-2.0, 0.0), &L);
        assert_eq!(s[IDX_GOAL_BEARING], PI);
    }

    #[test]
    fn wrap_is_half_open() {
        assert_eq!(wrap_angle(-PI), PI);
        assert_eq!(wrap_angle(PI), PI);
        assert!((wrap_angle(3.0 * PI + 0.5) - (-PI + 0.5)).abs() < 1e-5);
        assert_eq!(wrap_angle(f32::NAN), 0.0);
    }

    #[test]
    fn non_finite_pose_never_yields_nan() {
        let ranges = [3.5f32; N_RAYS];
        let pose = Pose {
            x: f32::NAN,
            y: 0.0,
            yaw: f32::INFINITY,
        };
        let s = assemble_state(&ranges, pose, (1.0, 1.0), &L);
        assert!(s.iter().all(|v| v.is_finite()));
    }
}
