//! The reward of docs/SPEC.md section 3 (paper Eq. 11-15, ROBOTIS `turtlebot3_dqn` stage 4), term
//! by term.

use core::f32::consts::{FRAC_PI_8, PI};

use policy_core::state::wrap_angle;

/// Heading change that action `i` of the 5-action table aims at: `phi_i = (i - 2) * pi / 8`
/// (action 0 the hardest right turn, action 4 the hardest left turn, paper Table 1).
pub fn action_heading(i: usize) -> f32 {
    (i as f32 - 2.0) * FRAC_PI_8
}

/// Yaw term (paper Eq. 11): `r_yaw(i) = 1 - 2 * |wrap(theta_g - phi_i)| / pi`, in [-1, 1].
///
/// This is ROBOTIS's `1 - 4 * |0.5 - frac(0.25 + 0.5 * (angle mod 2 pi) / pi)|` without the modular
/// tricks (a unit test checks that they agree); `theta_g` is the goal bearing of the state after
/// the action, as in ROBOTIS.
pub fn yaw_reward(theta_g: f32, action: usize) -> f32 {
    1.0 - 2.0 * wrap_angle(theta_g - action_heading(action)).abs() / PI
}

/// Distance rate (paper Eq. 12): `r_d = 2^(d_c / d_start)`, `d_start` the distance to the goal when
/// it was spawned. A `d_start` of zero (a goal spawned under the robot) gives 1.
pub fn distance_rate(d_current: f32, d_start: f32) -> f32 {
    if d_start > 0.0 {
        (d_current / d_start).exp2()
    } else {
        1.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ROBOTIS `setReward`, literally (Python float semantics), mapped to our action order: ROBOTIS
    /// action j turns at `(2 - j) * 0.75` rad/s, ours i at `(i - 2) * 0.75`, so j = 4 - i.
    fn robotis_frac_form(heading: f64, i: usize) -> f64 {
        use std::f64::consts::PI;
        let j = (4 - i) as f64;
        let angle = -PI / 4.0 + heading + (PI / 8.0 * j) + PI / 2.0;
        // Python: 0.5 * angle % (2 * pi) / pi parses as ((0.5 * angle) % (2 pi)) / pi, and % is
        // floored.
        let a = 0.5 * angle;
        let m = a - (2.0 * PI) * (a / (2.0 * PI)).floor();
        let x = 0.25 + m / PI;
        let frac = x - x.trunc(); // math.modf(x)[0], x >= 0 here
        1.0 - 4.0 * (0.5 - frac).abs()
    }

    #[test]
    fn closed_form_matches_robotis_frac_form_over_a_sweep() {
        let n = 20_000;
        for k in 0..=n {
            let theta = -PI + 2.0 * PI * k as f32 / n as f32;
            for i in 0..5 {
                let ours = yaw_reward(theta, i);
                let theirs = robotis_frac_form(theta as f64, i);
                assert!(
                    (ours as f64 - theirs).abs() < 2e-5,
                    "theta {theta} action {i}: {ours} vs {theirs}"
                );
                assert!((-1.0..=1.0).contains(&ours));
            }
        }
    }

    #[test]
    fn values_at_zero_bearing() {
        let expect = [0.5, 0.75, 1.0, 0.75, 0.5];
        for (i, e) in expect.iter().enumerate() {
            assert!((yaw_reward(0.0, i) - e).abs() < 1e-6, "action {i}");
        }
        // Goal on the left favours the left turns.
        assert!(yaw_reward(0.5, 4) > yaw_reward(0.5, 0));
    }

    #[test]
    fn distance_rate_is_two_at_spawn_and_one_at_the_goal() {
        assert_eq!(distance_rate(1.3, 1.3), 2.0);
        assert_eq!(distance_rate(0.0, 1.3), 1.0);
        assert_eq!(distance_rate(0.5, 0.0), 1.0);
    }
}
