//! DQN: Mnih et al., "Human-level control through deep reinforcement learning", Nature 518,
//! 529-533 (2015); the paper's baseline (Sec. 2.1, Eq. 1-2).
//!
//! A 28-64-128-5 MLP, uniform replay, a hard-copied target network `q'`, and the target
//! `y = r + gamma (1 - d) max_a' q'(s', a')`.

use super::{AlgoSpec, TargetKind};
use crate::nets::{N_ACTIONS, NetKind};

/// DQN: plain MLP, uniform replay, DQN target.
pub const SPEC: AlgoSpec = AlgoSpec {
    net: NetKind::Plain,
    prioritized: false,
    target: TargetKind::Dqn,
};

/// The DQN target (paper Eq. 2) of one transition:
/// `y = r + gamma (1 - d) max_a' q'(s', a')`.
///
/// `discount` is `gamma (1 - d)`, `d` = 1 only for a terminal state (a collision); a time-limit
/// truncation keeps `d = 0` and bootstraps. `q_next` is the target network on `s'`.
pub fn target(reward: f32, discount: f32, q_next: &[f32; N_ACTIONS]) -> f32 {
    let max_next = q_next.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    reward + discount * max_next
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn target_on_a_hand_made_batch() {
        // Three transitions: an ordinary one, a terminal one (collision), a truncated one.
        let gamma = 0.99f32;
        let reward = [1.0f32, -1000.0, 2.5];
        let discount = [gamma, 0.0, gamma];
        let q_next = [
            [0.0f32, 3.0, -1.0, 2.0, 1.0],
            [9.0, 9.0, 9.0, 9.0, 9.0],
            [-4.0, -2.0, -3.0, -5.0, -2.5],
        ];
        let got: Vec<f32> = (0..3)
            .map(|i| target(reward[i], discount[i], &q_next[i]))
            .collect();
        // By hand: 1 + 0.99*3; -1000 + 0; 2.5 + 0.99*(-2).
        let expected = [1.0 + 0.99 * 3.0, -1000.0, 2.5 - 0.99 * 2.0];
        for i in 0..3 {
            assert!(
                (got[i] - expected[i]).abs() < 1e-5,
                "{got:?} vs {expected:?}"
            );
        }
    }
}
