//! PER-D2MQN: Chen, Yu & Qian, "An Enhanced Deep Q Network Algorithm for Localized Obstacle
//! Avoidance in Indoor Robot Path Planning", Appl. Sci. 2024, 14(23), 11195 (Sec. 3,
//! Algorithm 1).
//!
//! The dueling network ([`super::duel_dqn`]), prioritized replay ([`super::pmr_dqn`]) and the
//! Munchausen target of Vieillard, Pietquin & Geist, "Munchausen Reinforcement Learning",
//! NeurIPS 2020 (the paper's Eq. 9), with the target network's softmax policy
//! `pi'(.|s) = softmax(q'(s, .) / tau)`:
//!
//! `y = r + alpha clip(tau log pi'(a|s), l0, 0)
//!        + gamma (1 - d) sum_a' pi'(a'|s') (q'(s', a') - tau log pi'(a'|s'))`
//!
//! Defaults alpha 0.9, tau 0.03, l0 -1 (google-research `munchausen_rl`).

use super::{AlgoSpec, TargetKind};
use crate::nets::{N_ACTIONS, NetKind};

/// PER-D2MQN: dueling network, prioritized replay, Munchausen target.
pub const SPEC: AlgoSpec = AlgoSpec {
    net: NetKind::Dueling,
    prioritized: true,
    target: TargetKind::Munchausen,
};

/// The Munchausen constants.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Munchausen {
    /// Scaling of the log-policy bonus, alpha.
    pub alpha: f64,
    /// Entropy temperature, tau.
    pub tau: f64,
    /// Lower clip of `tau log pi`, l0.
    pub clip: f64,
}

/// `tau log pi'(.|s)` for `pi' = softmax(q / tau)`: `q - tau logsumexp(q / tau)`, computed
/// in f64 around the maximum so a small tau does not overflow.
pub fn tau_log_policy(q: &[f32; N_ACTIONS], tau: f64) -> [f64; N_ACTIONS] {
    let max = q.iter().copied().fold(f32::NEG_INFINITY, f32::max) as f64;
    let sum: f64 = q.iter().map(|&x| ((f64::from(x) - max) / tau).exp()).sum();
    let log_z = max + tau * sum.ln();
    core::array::from_fn(|a| f64::from(q[a]) - log_z)
}

/// The Munchausen target (paper Eq. 9) of one transition.
///
/// `q_s` and `q_next` are the target network on `s` and `s'`, `action` the action taken,
/// `discount = gamma (1 - d)`.
pub fn target(
    reward: f32,
    discount: f32,
    action: usize,
    q_s: &[f32; N_ACTIONS],
    q_next: &[f32; N_ACTIONS],
    m: Munchausen,
) -> f32 {
    // alpha clip(tau log pi'(a|s), l0, 0): the Munchausen bonus.
    let bonus = m.alpha * tau_log_policy(q_s, m.tau)[action].clamp(m.clip, 0.0);
    // sum_a' pi'(a'|s') (q'(s', a') - tau log pi'(a'|s')): the soft value of s'.
    let tau_log_pi_next = tau_log_policy(q_next, m.tau);
    let soft_value: f64 = (0..N_ACTIONS)
        .map(|a| {
            let pi = (tau_log_pi_next[a] / m.tau).exp();
            pi * (f64::from(q_next[a]) - tau_log_pi_next[a])
        })
        .sum();
    (f64::from(reward) + bonus + f64::from(discount) * soft_value) as f32
}

#[cfg(test)]
mod tests {
    use super::*;

    /// tau log softmax(q / tau)_a, computed by hand in f64.
    fn tau_log_pi(q: &[f64], a: usize, tau: f64) -> f64 {
        let max = q.iter().cloned().fold(f64::MIN, f64::max);
        let lse = q.iter().map(|x| ((x - max) / tau).exp()).sum::<f64>().ln() + max / tau;
        tau * (q[a] / tau - lse)
    }

    #[test]
    fn target_on_a_hand_made_batch() {
        let m = Munchausen {
            alpha: 0.9,
            tau: 0.03,
            clip: -1.0,
        };
        let gamma = 0.99;
        // Row 0: near-equal q (the bonus stays inside the clip); row 1: the taken action is far
        // below the best (the bonus clips at l0); row 2 terminal.
        let q_s = [
            [0.10, 0.12, 0.11, 0.09, 0.10],
            [5.0, 1.0, 4.0, 4.5, 3.0],
            [0.0, 0.0, 0.0, 0.0, 0.0],
        ];
        let q_next = [
            [1.0, 1.02, 0.98, 1.01, 0.99],
            [2.0, 2.0, 2.0, 2.0, 2.0],
            [7.0, 8.0, 9.0, 1.0, 2.0],
        ];
        let actions = [3i64, 1, 2];
        let rewards = [0.5, -5.0, -1000.0];
        let discounts = [gamma, gamma, 0.0];

        // By hand, term by term.
        let mut expected = [0.0f64; 3];
        for i in 0..3 {
            let bonus =
                m.alpha * tau_log_pi(&q_s[i], actions[i] as usize, m.tau).clamp(m.clip, 0.0);
            let soft_v: f64 = (0..5)
                .map(|a| {
                    let lp = tau_log_pi(&q_next[i], a, m.tau);
                    (lp / m.tau).exp() * (q_next[i][a] - lp)
                })
                .sum();
            expected[i] = rewards[i] + bonus + discounts[i] * soft_v;
        }
        // Spot checks of the hand computation itself: row 1's bonus clips at -1 (x0.9), row 1's
        // soft value of equal q's is 2 + tau ln 5.
        assert!((tau_log_pi(&q_s[1], 1, 0.03) + 4.0).abs() < 1e-3);
        let soft1 = expected[1] - (-5.0 - 0.9);
        assert!((soft1 - 0.99 * (2.0 + 0.03 * 5f64.ln())).abs() < 1e-9);

        let f = |q: &[f64; 5]| q.map(|x| x as f32);
        let got: Vec<f32> = (0..3)
            .map(|i| {
                target(
                    rewards[i] as f32,
                    discounts[i] as f32,
                    actions[i] as usize,
                    &f(&q_s[i]),
                    &f(&q_next[i]),
                    m,
                )
            })
            .collect();
        for i in 0..3 {
            assert!(
                (f64::from(got[i]) - expected[i]).abs() < 1e-4 * expected[i].abs().max(1.0),
                "row {i}: {} vs {}",
                got[i],
                expected[i]
            );
        }
    }
}
