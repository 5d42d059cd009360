//! n-step returns (Sutton & Barto 2018, section 7.1; as in Rainbow, Hessel et al. 2018): the
//! replay holds `(s_t, a_t, r_t + g r_{t+1} + ... + g^{n-1} r_{t+n-1}, g^n (1 - d), s_{t+n})`, so a
//! collision's -1000 reaches the states n periods before it in one update instead of n. The
//! learner's targets already bootstrap with the stored discount, so nothing else changes; the
//! Munchausen bonus stays that of `(s_t, a_t)`. With n = 1 (the default, the paper's one-step
//! target) every transition is the one-step transition, bit for bit.
//!
//! An episode's last transitions are flushed when it ends: a collision with discount 0, a
//! truncation bootstrapped from the last state with `g^m` for the m steps left. Checkpoints are
//! written between episodes, when nothing is pending, so resume stays exact.

use std::collections::VecDeque;

/// One transition as the replay stores it.
#[derive(Clone, Debug, PartialEq)]
pub struct Transition {
    /// `s_t` (normalised).
    pub state: Vec<f32>,
    /// `a_t`.
    pub action: usize,
    /// The discounted sum of the (up to) n rewards.
    pub reward: f32,
    /// `g^m` for the m rewards summed, 0 after a terminal step.
    pub discount: f32,
    /// `s_{t+m}` (normalised).
    pub next: Vec<f32>,
}

/// How a step left the episode.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StepEnd {
    /// The episode goes on.
    Running,
    /// A collision: terminal, no bootstrap.
    Terminal,
    /// The step limit: the episode ends but bootstraps.
    Truncated,
}

/// The steps of the current episode that do not have their n rewards yet.
#[derive(Clone, Debug)]
pub struct NStep {
    n: usize,
    gamma: f32,
    pending: VecDeque<(Vec<f32>, usize, f32)>,
}

impl NStep {
    /// n-step returns with discount `gamma` (n >= 1).
    pub fn new(n: usize, gamma: f32) -> Self {
        assert!(n >= 1, "n-step needs n >= 1");
        Self {
            n,
            gamma,
            pending: VecDeque::with_capacity(n),
        }
    }

    /// Adds the step `(state, action, reward) -> next` and calls `emit` for every transition
    /// that is complete: the oldest pending one once n rewards are in, all of them when the
    /// episode ends.
    pub fn push(
        &mut self,
        state: &[f32],
        action: usize,
        reward: f32,
        next: &[f32],
        end: StepEnd,
        mut emit: impl FnMut(Transition),
    ) {
        let terminated = end == StepEnd::Terminal;
        self.pending.push_back((state.to_vec(), action, reward));
        if self.pending.len() == self.n {
            emit(self.oldest(next, terminated));
        }
        if end != StepEnd::Running {
            while !self.pending.is_empty() {
                emit(self.oldest(next, terminated));
            }
        }
    }

    /// Pops the oldest pending step as a transition to `next` over every pending reward.
    fn oldest(&mut self, next: &[f32], terminated: bool) -> Transition {
        let mut rewards = self.pending.iter().map(|p| p.2);
        // Starting from the first reward (not 0 + it) keeps n = 1 bit-identical to one step.
        let mut sum = rewards.next().expect("a pending step");
        let mut factor = self.gamma;
        for r in rewards {
            sum += factor * r;
            factor *= self.gamma;
        }
        let (state, action, _) = self.pending.pop_front().expect("a pending step");
        Transition {
            state,
            action,
            reward: sum,
            discount: if terminated { 0.0 } else { factor },
            next: next.to_vec(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::StepEnd::{Running, Terminal, Truncated};
    use super::*;

    fn s(x: f32) -> [f32; crate::nets::STATE_LEN] {
        [x; crate::nets::STATE_LEN]
    }

    /// The transitions of `steps` (step t: state t, action t, next state t + 1) as
    /// `(action, reward, discount, next state's value)`.
    fn run(n: usize, steps: &[(f32, StepEnd)]) -> Vec<(usize, f32, f32, f32)> {
        let mut q = NStep::new(n, 0.5);
        let mut out = Vec::new();
        for (t, &(r, end)) in steps.iter().enumerate() {
            q.push(&s(t as f32), t, r, &s(t as f32 + 1.0), end, |tr| {
                out.push((tr.action, tr.reward, tr.discount, tr.next[0]))
            });
        }
        out
    }

    #[test]
    fn one_step_is_the_one_step_transition() {
        let got = run(1, &[(1.0, Running), (2.0, Running), (-4.0, Terminal)]);
        assert_eq!(
            got,
            [(0, 1.0, 0.5, 1.0), (1, 2.0, 0.5, 2.0), (2, -4.0, 0.0, 3.0)]
        );
    }

    #[test]
    fn three_step_sums_discounted_rewards_and_flushes_at_a_collision() {
        let got = run(
            3,
            &[
                (1.0, Running),
                (2.0, Running),
                (4.0, Running),
                (8.0, Terminal),
            ],
        );
        assert_eq!(
            got,
            [
                (0, 1.0 + 0.5 * 2.0 + 0.25 * 4.0, 0.125, 3.0),
                (1, 2.0 + 0.5 * 4.0 + 0.25 * 8.0, 0.0, 4.0),
                (2, 4.0 + 0.5 * 8.0, 0.0, 4.0),
                (3, 8.0, 0.0, 4.0),
            ]
        );
    }

    #[test]
    fn a_truncation_bootstraps_from_the_last_state_with_the_steps_left() {
        let got = run(3, &[(1.0, Running), (2.0, Truncated)]);
        assert_eq!(got, [(0, 1.0 + 0.5 * 2.0, 0.25, 2.0), (1, 2.0, 0.5, 2.0)]);
    }
}
