//! Action index -> body twist (v, omega) -> left/right wheel velocities (`docs/SPEC.md` section 1),
//! saturated to the robot's limits whatever the model says.
//!
//! The simulator drives the robot with [`RobotLimits::twist`] of the saturated command, so the
//! trainer, the evaluator and the robot on the bus all move the robot the same way.

/// Number of discrete actions (paper Table 1).
pub const N_ACTIONS: usize = 5;

/// The discrete action set: a fixed linear speed and one angular velocity per action.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ActionTable {
    /// Linear speed of every action (m/s). Default 0.15: paper Sec. 4.1 / docs/SPEC.md section 1.
    pub linear: f32,
    /// Angular velocity of each action (rad/s, + = counter-clockwise).
    /// Default `[-1.5, -0.75, 0, 0.75, 1.5]`: paper Table 1.
    pub angular: [f32; N_ACTIONS],
}

impl Default for ActionTable {
    fn default() -> Self {
        Self::PAPER
    }
}

impl ActionTable {
    /// The paper's Table 1.
    pub const PAPER: Self = Self {
        linear: 0.15,
        angular: [-1.5, -0.75, 0.0, 0.75, 1.5],
    };

    /// The (v, omega) that action `index` asks for, or `None` for an index outside the table.
    pub fn twist(&self, index: usize) -> Option<(f32, f32)> {
        self.angular.get(index).map(|&w| (self.linear, w))
    }
}

/// Geometry and speed limits of the robot (TurtleBot3 Burger).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RobotLimits {
    /// Wheel radius (m). Default 0.033: TurtleBot3 Burger spec (docs/SPEC.md section 1).
    pub wheel_radius: f32,
    /// Distance between the wheels (m). Default 0.160: TurtleBot3 Burger spec (docs/SPEC.md
    /// section 1).
    pub wheel_separation: f32,
    /// Largest wheel speed either way (rad/s). Default 8.08 = 337 x 0.229 rpm, the
    /// `LIMIT_X_MAX_VELOCITY` of the ROBOTIS OpenCR firmware for the XL430 motors. The paper's
    /// outer wheel at |omega| = 1.5 asks for 8.18 rad/s, so a0 and a4 are scaled down by 1.2%.
    pub max_wheel_speed: f32,
}

impl Default for RobotLimits {
    fn default() -> Self {
        Self::BURGER
    }
}

impl RobotLimits {
    /// TurtleBot3 Burger.
    pub const BURGER: Self = Self {
        wheel_radius: 0.033,
        wheel_separation: 0.160,
        max_wheel_speed: 337.0 * 0.229 * core::f32::consts::TAU / 60.0,
    };

    /// Wheel velocities for a body twist, saturated: if either wheel would exceed
    /// `max_wheel_speed`, both are scaled by the same factor so the path's curvature is kept.
    /// A non-finite twist gives a stop.
    pub fn wheels(&self, v: f32, omega: f32) -> WheelCommand {
        let half = 0.5 * self.wheel_separation;
        let left = (v - omega * half) / self.wheel_radius;
        let right = (v + omega * half) / self.wheel_radius;
        if !left.is_finite() || !right.is_finite() {
            return WheelCommand::STOP;
        }
        let peak = left.abs().max(right.abs());
        let scale = if peak > self.max_wheel_speed {
            self.max_wheel_speed / peak
        } else {
            1.0
        };
        WheelCommand {
            left: left * scale,
            right: right * scale,
        }
    }

    /// The saturated wheel command for action `index` of `table`; a stop for an unknown index.
    pub fn command(&self, table: &ActionTable, index: usize) -> WheelCommand {
        match table.twist(index) {
            Some((v, w)) => self.wheels(v, w),
            None => WheelCommand::STOP,
        }
    }

    /// The body twist (v, omega) that a wheel command produces (inverse of [`Self::wheels`]).
    pub fn twist(&self, command: WheelCommand) -> (f32, f32) {
        let v = 0.5 * (command.left + command.right) * self.wheel_radius;
        let omega = (command.right - command.left) * self.wheel_radius / self.wheel_separation;
        (v, omega)
    }
}

/// Left and right wheel angular velocities (rad/s, + drives the robot forward).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct WheelCommand {
    /// Left wheel (rad/s).
    pub left: f32,
    /// Right wheel (rad/s).
    pub right: f32,
}

impl WheelCommand {
    /// Both wheels stopped.
    pub const STOP: Self = Self {
        left: 0.0,
        right: 0.0,
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    const R: RobotLimits = RobotLimits::BURGER;

    #[test]
    fn straight_action_matches_spec_formula() {
        let c = R.command(&ActionTable::PAPER, 2);
        assert!((c.left - 0.15 / 0.033).abs() < 1e-5);
        assert_eq!(c.left, c.right);
    }

    #[test]
    fn half_turn_actions_are_unsaturated_and_invert() {
        for i in [1, 3] {
            let (v, w) = ActionTable::PAPER.twist(i).unwrap();
            let c = R.command(&ActionTable::PAPER, i);
            assert!((c.left - (v - w * 0.08) / 0.033).abs() < 1e-4);
            assert!((c.right - (v + w * 0.08) / 0.033).abs() < 1e-4);
            let (v2, w2) = R.twist(c);
            assert!((v2 - v).abs() < 1e-6 && (w2 - w).abs() < 1e-6);
        }
    }

    #[test]
    fn full_turn_actions_are_saturated_keeping_curvature() {
        for i in [0, 4] {
            let (v, w) = ActionTable::PAPER.twist(i).unwrap();
            let c = R.command(&ActionTable::PAPER, i);
            let peak = c.left.abs().max(c.right.abs());
            assert!((peak - R.max_wheel_speed).abs() < 1e-4, "peak {peak}");
            let (v2, w2) = R.twist(c);
            assert!((w2 / v2 - w / v).abs() < 1e-4);
            assert!(v2 < v);
        }
    }

    #[test]
    fn anything_is_within_limits() {
        for &(v, w) in &[
            (100.0, 0.0),
            (-3.0, 50.0),
            (0.0, -1e9),
            (f32::NAN, 1.0),
            (1.0, f32::INFINITY),
        ] {
            let c = R.wheels(v, w);
            assert!(c.left.abs() <= R.max_wheel_speed && c.right.abs() <= R.max_wheel_speed);
        }
        assert_eq!(R.command(&ActionTable::PAPER, 5), WheelCommand::STOP);
        assert_eq!(
            R.command(&ActionTable::PAPER, usize::MAX),
            WheelCommand::STOP
        );
    }
}
