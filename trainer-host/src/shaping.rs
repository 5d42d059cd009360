//! Potential-based progress shaping (Ng, Harada & Russell 1999; not the paper's): with the
//! potential `Phi(s) = k (D - d_g(s))`, `k` per metre of distance to the goal and `D = 7` m (the
//! state's goal-distance scale, docs/SPEC.md section 2), every stored reward gains
//! `F = gamma Phi(s') - Phi(s)`, the learner's own `gamma`. Along the way to one goal the terms
//! telescope (Ng et al., Theorem 1): their discounted sum is `gamma^T Phi(s_T) - Phi(s_0)`, so a
//! path that comes back where it started earns `(gamma^T - 1) Phi(s_0)` whatever it did in
//! between, and nothing at `gamma = 1`; among the ways to one goal no ranking changes. What it adds
//! is credit for each step's progress at once (`gamma k` per metre closer against standing),
//! rather than through bootstrapping; and, because `Phi > 0` inside `D`, a step that makes no
//! progress costs `(1 - gamma) Phi(s)`, more the nearer the goal (waiting costs: a goal's terms
//! sum to more the sooner it is reached), and a collision gives up `Phi(s)`.
//!
//! Which goal `s'` is measured to is the run's `ProgressScope` (`crate::config`). On the step
//! that reaches a goal the environment already shows the next one (docs/SPEC.md section 4).
//! - `leg` (the default): to the goal that `s` pursued, so the new goal's distance is not
//!   charged as progress lost. The potential is that of each goal's leg, not of the whole
//!   episode: every goal reached adds `gamma^T Phi(at the goal) - Phi(where it appeared)` (about
//!   `k (d_0 - 0.2)` when reached at once, less the later), which Ng et al.'s theorem does not
//!   cover; over several goals the term can change which policy is optimal, towards reaching
//!   goals and reaching them sooner.
//! - `episode`: to the goal `s'` shows, so a goal's step is charged the new goal's distance
//!   (`gamma Phi_new(s') - Phi_old(s)`, about `-k (d_new - 0.2)`). Then the terms of a whole
//!   episode telescope, and Ng et al.'s theorem holds: no optimal policy changes.
//!
//! After a collision (terminal) the potential is 0; beyond `D` it is negative (goals farther
//! than 7 m: the open floor's diagonal, a drawn room's far corner).

use policy_core::Pose;
use sim_host::env::{Observation, distance_to};

use crate::config::ProgressScope;

/// `D`: the distance (m) at which the potential is 0, the state's goal-distance scale
/// (`policy_core::Normalisation::default_for_lds01`'s `d_g / 7`).
pub const POTENTIAL_REACH: f32 = 7.0;

/// The shaping of one run: `k` per metre, the learner's discount and the goal a step's end is
/// measured to.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ProgressShaping {
    /// `k`: reward per metre closer to the goal (`TrainConfig::progress_potential`).
    pub per_metre: f32,
    /// The learner's `gamma`.
    pub gamma: f32,
    /// `leg` or `episode` (`TrainConfig::progress_scope`).
    pub scope: ProgressScope,
}

impl ProgressShaping {
    /// `Phi` at `distance` metres from the goal.
    pub fn potential(&self, distance: f32) -> f32 {
        self.per_metre * (POTENTIAL_REACH - distance)
    }

    /// `F` of one environment step: from `pursuing` (the odometry and the goal the step began
    /// with) to `end`, the step's observation, which a collision (`terminated`) ends at
    /// potential 0. `leg` measures `end` to the goal the step began with, `episode` to the one
    /// `end` shows.
    pub fn step_term(
        &self,
        pursuing: (Pose, (f32, f32)),
        end: &Observation,
        terminated: bool,
    ) -> f32 {
        let measured_to = match self.scope {
            ProgressScope::Leg => pursuing.1,
            ProgressScope::Episode => end.goal,
        };
        let before = distance_to(pursuing.0, pursuing.1);
        let after = (!terminated).then(|| distance_to(end.odom, measured_to));
        self.term(before, after)
    }

    /// `F` of a step from `before` metres from the goal to `after` metres from the same goal
    /// (`None`: the step ended in a collision, a terminal state of potential 0).
    pub fn term(&self, before: f32, after: Option<f32>) -> f32 {
        self.gamma * after.map_or(0.0, |d| self.potential(d)) - self.potential(before)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The discounted sum of the terms along `distances` (each step's distance after it).
    fn discounted_sum(s: ProgressShaping, distances: &[f32]) -> f64 {
        let mut sum = 0.0f64;
        let mut factor = 1.0f64;
        for pair in distances.windows(2) {
            sum += factor * f64::from(s.term(pair[0], Some(pair[1])));
            factor *= f64::from(s.gamma);
        }
        sum
    }

    proptest! {
        /// A closed path, one that ends as far from the goal as it began, earns nothing at
        /// `gamma = 1`, however it wandered.
        #[test]
        fn a_closed_path_earns_zero(
            per_metre in 0.1f32..100.0,
            start in 0.2f32..7.0,
            wander in proptest::collection::vec(0.2f32..7.0, 0..200),
        ) {
            let s = ProgressShaping { per_metre, gamma: 1.0, scope: ProgressScope::Leg };
            let mut path = vec![start];
            path.extend(wander);
            path.push(start);
            let sum = discounted_sum(s, &path);
            prop_assert!(sum.abs() <= 1e-4 * f64::from(per_metre) * path.len() as f64, "{sum}");
        }

        /// Discounted, the terms telescope: their sum is `gamma^T Phi(s_T) - Phi(s_0)`, so it
        /// depends on the path's ends alone (Ng et al. 1999), which is why the optimal policy
        /// does not change.
        #[test]
        fn the_discounted_terms_telescope(
            per_metre in 0.1f32..100.0,
            gamma in 0.9f32..1.0,
            path in proptest::collection::vec(0.2f32..7.0, 2..200),
        ) {
            let s = ProgressShaping { per_metre, gamma, scope: ProgressScope::Leg };
            let t = (path.len() - 1) as i32;
            let ends = f64::from(gamma).powi(t) * f64::from(s.potential(path[path.len() - 1]))
                - f64::from(s.potential(path[0]));
            let sum = discounted_sum(s, &path);
            prop_assert!((sum - ends).abs() <= 1e-4 * f64::from(per_metre) * path.len() as f64,
                "{sum} against {ends}");
        }
    }

    #[test]
    fn progress_earns_waiting_costs_and_a_collision_gives_up_the_potential() {
        let s = ProgressShaping {
            per_metre: 10.0,
            gamma: 0.99,
            scope: ProgressScope::Leg,
        };
        // 3 cm closer from 2 m: 0.99 x 10 x (7 - 1.97) - 10 x (7 - 2).
        let closer = s.term(2.0, Some(1.97));
        assert!((closer - (0.99 * 50.3 - 50.0)).abs() < 1e-4, "{closer}");
        // Standing 2 m from the goal costs 1% of the potential; nearer, more; a step closer
        // earns gamma k per metre more than standing.
        let standing = s.term(2.0, Some(2.0));
        assert!((standing + 0.5).abs() < 1e-4, "{standing}");
        assert!(s.term(0.5, Some(0.5)) < standing);
        assert!((closer - standing - 0.99 * 10.0 * 0.03).abs() < 1e-4);
        // A collision 2 m from the goal gives up the potential there.
        assert_eq!(s.term(2.0, None), -50.0);
    }
}
