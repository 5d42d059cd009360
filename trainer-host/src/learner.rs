//! The agent: online and target networks, Adam, the replay buffer, and the one update that all
//! four algorithms share (the paper's Algorithm 1, lines 9-19), with the TD target chosen by the
//! algorithm ([`crate::algos`]).

use rand::RngExt;
use tch::Tensor;

use crate::adam::{Adam, AdamParams};
use crate::algos::per_d2mqn::Munchausen;
use crate::algos::{AlgoSpec, TargetKind, dqn, per_d2mqn};
use crate::config::{LossKind, TrainConfig};
use crate::nets::{FlatGrad, N_ACTIONS, QNet};
use crate::replay::{Batch, PerParams, Replay};
use crate::timing::{Laps, StepTiming};

/// What one gradient step measured.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct UpdateStats {
    /// The (importance-weighted) loss.
    pub loss: f64,
    /// Mean |delta| over the batch.
    pub mean_abs_td: f64,
}

/// Online network, target network, optimiser and replay of one run.
pub struct Learner {
    /// Network, replay and target of the algorithm.
    pub spec: AlgoSpec,
    /// The network being trained, q.
    pub online: QNet,
    /// The target network, q' (a hard copy of `online` every `target_update` steps).
    pub target: QNet,
    /// Adam over `online`'s flat parameters.
    pub adam: Adam,
    /// The replay buffer.
    pub replay: Replay,
    /// Where the time of training goes: the update's parts, written here by [`Self::update`],
    /// and the loop's, by the trainer.
    pub timing: StepTiming,
    batch_size: usize,
    /// No update until the buffer holds this many transitions (and at least one batch).
    learning_starts: usize,
    munchausen: Munchausen,
    loss: LossKind,
    huber_delta: f64,
    grad: FlatGrad,
    /// DQfD's demonstrations and their term's weight and gradient (`TrainConfig::demo_weight`).
    demos: Option<Demos>,
    batch: Batch,
    q_target: Vec<f32>,
    q_online: Vec<f32>,
    y: Vec<f32>,
    dq: Vec<f32>,
    abs_td: Vec<f32>,
}

impl Learner {
    /// A fresh learner for `config`, its networks initialised from `rng`.
    pub fn new(config: &TrainConfig, rng: &mut impl rand::Rng) -> Self {
        let spec = config.algo.spec();
        let inputs = config.state.state_len();
        let online = QNet::new(spec.net, inputs, rng);
        let mut target = QNet::from_flat(spec.net, inputs, &online.to_vec());
        target.copy_from(&online);
        let per = spec.prioritized.then_some(PerParams {
            alpha: config.per_alpha,
            eps: config.per_eps,
        });
        Self {
            spec,
            adam: Adam::new(adam_params(config), spec.net.n_params(inputs)),
            online,
            target,
            replay: Replay::new(config.buffer_size, inputs, per),
            timing: StepTiming::default(),
            batch_size: config.batch_size,
            learning_starts: config.learning_starts,
            munchausen: Munchausen {
                alpha: config.m_alpha,
                tau: config.m_tau,
                clip: config.m_clip,
            },
            loss: config.loss,
            huber_delta: config.huber_delta,
            grad: FlatGrad::new(spec.net, inputs),
            demos: None,
            batch: Batch::default(),
            q_target: vec![0.0; 2 * config.batch_size * N_ACTIONS],
            q_online: vec![0.0; config.batch_size * N_ACTIONS],
            y: vec![0.0; config.batch_size],
            dq: vec![0.0; config.batch_size * N_ACTIONS],
            abs_td: vec![0.0; config.batch_size],
        }
    }

    /// Epsilon-greedy action for a normalised state (Algorithm 1, line 5).
    pub fn act(&self, state: &[f32], epsilon: f64, rng: &mut impl rand::Rng) -> usize {
        if rng.random::<f64>() < epsilon {
            rng.random_range(0..N_ACTIONS)
        } else {
            self.online.greedy(state)
        }
    }

    /// Stores a transition (normalised states; `discount = gamma * (1 - terminal)`).
    pub fn remember(
        &mut self,
        state: &[f32],
        action: usize,
        reward: f32,
        discount: f32,
        next: &[f32],
    ) {
        self.replay.push(state, next, action, reward, discount);
    }

    /// Copies the online network into the target network (Algorithm 1, line 20).
    pub fn sync_target(&mut self) {
        self.target.copy_from(&self.online);
    }

    /// One gradient step on a batch drawn from the replay buffer (Algorithm 1, lines 9-19), with
    /// importance weights at `beta` under prioritized replay. Returns `None` while the buffer
    /// holds fewer than `learning_starts` transitions or fewer than a batch.
    ///
    /// libtorch does the network work (three forward passes' worth of matrix products, the
    /// backward pass, Adam); the per-transition arithmetic on 5-vectors (targets, TD errors,
    /// priorities, the loss's gradient) is done on the host, where it costs less than one
    /// libtorch call. Two small copies come back from libtorch: the target network's and the
    /// online network's Q-values.
    pub fn update(&mut self, beta: f64, rng: &mut impl rand::Rng) -> Option<UpdateStats> {
        if self.replay.len() < self.batch_size.max(self.learning_starts) {
            return None;
        }
        let bsz = self.batch_size;
        let b = bsz as i64;
        let n = self.online.inputs() as i64;
        let mut laps = Laps::start();
        // (s, a, r, s', d) ~ D, with P(i) and w_i under PER (lines 9-10).
        self.replay.sample_into(bsz, beta, rng, &mut self.batch);
        let batch = &self.batch;
        let states = Tensor::from_slice(&batch.states).view([2 * b, n]);
        let s = states.narrow(0, 0, b);
        laps.lap(&mut self.timing.sample_s);

        // The TD target y from the target network (line 15).
        match self.spec.target {
            TargetKind::Dqn => {
                let q_next = self.target.forward(&states.narrow(0, b, b));
                q_next.copy_data(&mut self.q_target[bsz * N_ACTIONS..], bsz * N_ACTIONS);
                for i in 0..bsz {
                    self.y[i] = dqn::target(
                        batch.rewards[i],
                        batch.discounts[i],
                        &row(&self.q_target, bsz + i),
                    );
                }
            }
            TargetKind::Munchausen => {
                // One pass of q' over s and s' together.
                let q_both = self.target.forward(&states);
                q_both.copy_data(&mut self.q_target, 2 * bsz * N_ACTIONS);
                for i in 0..bsz {
                    self.y[i] = per_d2mqn::target(
                        batch.rewards[i],
                        batch.discounts[i],
                        batch.actions[i],
                        &row(&self.q_target, i),
                        &row(&self.q_target, bsz + i),
                        self.munchausen,
                    );
                }
            }
        }

        laps.lap(&mut self.timing.target_s);

        // delta = q(s, a) - y (line 16).
        let (q, cache) = self.online.forward_cached(&s);
        q.copy_data(&mut self.q_online, bsz * N_ACTIONS);
        laps.lap(&mut self.timing.online_s);
        let stats = weighted_td_loss(
            TdLoss {
                kind: self.loss,
                huber_delta: self.huber_delta,
            },
            &self.q_online,
            &self.y,
            batch,
            &mut self.dq,
            &mut self.abs_td,
        );
        // New priorities |delta| + eps (line 12).
        self.replay
            .update_priorities(&self.batch.slots, &self.abs_td);
        laps.lap(&mut self.timing.loss_s);

        // Gradient step on theta (line 19).
        let dq = Tensor::from_slice(&self.dq).view([b, N_ACTIONS as i64]);
        self.online.backward(&s, &cache, &dq, &self.grad);
        self.add_demonstration_term(rng);
        laps.lap(&mut self.timing.backward_s);
        self.adam.step(self.online.flat_mut(), self.grad.flat());
        laps.lap(&mut self.timing.adam_s);
        self.timing.updates += 1;
        Some(stats)
    }
}

impl Learner {
    /// One gradient step of supervised learning towards a teacher's actions, DQfD's large-margin
    /// loss (Hester et al. 2018, Eq. 2) alone, for a teacher with a set of right answers `G_i`
    /// (`good[i]`: bit a set for action a; one bit for a teacher with one answer):
    /// `L = mean_i [max_a (q(s_i, a) + l_i(a)) - max_{a in G_i} q(s_i, a)]`, `l_i(a) = margin`
    /// for `a` outside `G_i` and 0 inside; zero once a right answer leads every wrong one by the
    /// margin. `states` are `good.len()` normalised states, back to back. Returns the batch's
    /// loss.
    pub fn imitation_step(&mut self, states: &[f32], good: &[u8], margin: f32) -> f64 {
        let loss = margin_gradient(&self.online, states, good, margin, &self.grad);
        self.adam.step(self.online.flat_mut(), self.grad.flat());
        loss
    }

    /// Adds DQfD's large-margin term on `states` (normalised, back to back) and their right
    /// answers `good` to every later update, weighted by `weight` (`TrainConfig::demo_weight`).
    pub fn set_demonstrations(&mut self, states: Vec<f32>, good: Vec<u8>, weight: f64) {
        let (kind, inputs) = (self.online.kind(), self.online.inputs());
        self.demos = (weight > 0.0 && !good.is_empty()).then(|| Demos {
            states,
            good,
            weight,
            grad: FlatGrad::new(kind, inputs),
            batch_states: Vec::new(),
            batch_good: Vec::new(),
        });
    }

    /// The demonstrations' term for one update: a batch of them drawn from `rng`, its margin
    /// loss's gradient added, weighted, into the update's.
    fn add_demonstration_term(&mut self, rng: &mut impl rand::Rng) {
        let Some(d) = &mut self.demos else {
            return;
        };
        d.draw(self.batch_size, self.online.inputs(), rng);
        margin_gradient(
            &self.online,
            &d.batch_states,
            &d.batch_good,
            DEMO_MARGIN,
            &d.grad,
        );
        self.grad.add_scaled(&d.grad, d.weight);
    }
}

/// Demonstrations for DQfD's large-margin term: normalised states back to back and the
/// teacher's right answers (bit a: action a), with the term's weight and its own gradient.
struct Demos {
    states: Vec<f32>,
    good: Vec<u8>,
    weight: f64,
    grad: FlatGrad,
    batch_states: Vec<f32>,
    batch_good: Vec<u8>,
}

impl Demos {
    /// Draws `batch` demonstrations (at most as many as there are), uniformly with replacement,
    /// into `batch_states` and `batch_good`: each state of `inputs` values with its own answers.
    fn draw(&mut self, batch: usize, inputs: usize, rng: &mut impl rand::Rng) {
        self.batch_states.clear();
        self.batch_good.clear();
        for _ in 0..batch.min(self.good.len()) {
            let i = rng.random_range(0..self.good.len());
            self.batch_states
                .extend_from_slice(&self.states[i * inputs..(i + 1) * inputs]);
            self.batch_good.push(self.good[i]);
        }
    }
}

/// DQfD's margin (Hester et al. 2018: 0.8), as `imitate`'s default.
pub const DEMO_MARGIN: f32 = 0.8;

/// The large-margin loss of a batch and its gradient with respect to the Q-values `q`
/// (`[B, 5]` back to back) into `dq` (module docs of [`Learner::imitation_step`]).
fn margin_loss(q: &[f32], good: &[u8], margin: f32, dq: &mut [f32]) -> f64 {
    let b = good.len();
    dq.iter_mut().for_each(|x| *x = 0.0);
    let share = 1.0 / b as f32;
    let mut loss = 0.0;
    let argmax = |q: &[f32], keep: &dyn Fn(usize) -> bool, extra: &dyn Fn(usize) -> f32| {
        (0..N_ACTIONS)
            .filter(|&a| keep(a))
            .map(|a| (a, q[a] + extra(a)))
            .fold((usize::MAX, f32::NEG_INFINITY), |m, c| {
                if c.1 > m.1 { c } else { m }
            })
    };
    for (i, &mask) in good.iter().enumerate() {
        let q_i = &q[i * N_ACTIONS..(i + 1) * N_ACTIONS];
        let right = |a: usize| mask & (1 << a) != 0;
        let (best_right, right_value) = argmax(q_i, &right, &|_| 0.0);
        if best_right == usize::MAX {
            continue; // no right answer given: nothing to learn here
        }
        let (best, value) = argmax(q_i, &|_| true, &|a| if right(a) { 0.0 } else { margin });
        loss += f64::from(value - right_value);
        dq[i * N_ACTIONS + best] += share;
        dq[i * N_ACTIONS + best_right] -= share;
    }
    loss / b.max(1) as f64
}

/// Writes into `grad` the gradient of the large-margin loss of `net` on `states` (normalised,
/// back to back) with right answers `good` ([`Learner::imitation_step`]); returns the loss.
fn margin_gradient(net: &QNet, states: &[f32], good: &[u8], margin: f32, grad: &FlatGrad) -> f64 {
    let b = good.len();
    let x = Tensor::from_slice(states).view([b as i64, net.inputs() as i64]);
    let (q, cache) = net.forward_cached(&x);
    let mut qv = vec![0.0f32; b * N_ACTIONS];
    q.copy_data(&mut qv, b * N_ACTIONS);
    let mut dq = vec![0.0f32; b * N_ACTIONS];
    let loss = margin_loss(&qv, good, margin, &mut dq);
    let dq = Tensor::from_slice(&dq).view([b as i64, N_ACTIONS as i64]);
    net.backward(&x, &cache, &dq, grad);
    loss
}

/// The TD loss function l and its threshold.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TdLoss {
    /// Squared error or Huber.
    pub kind: LossKind,
    /// Huber threshold k.
    pub huber_delta: f64,
}

/// The importance-weighted loss `L = (1/B) sum_i w_i l(delta_i)` of `delta_i = q(s_i, a_i) - y_i`
/// (Algorithm 1, lines 16-18), with `l = delta^2` or Huber (`delta^2 / 2` inside `[-k, k]`,
/// `k (|delta| - k / 2)` outside). Writes `dL/dq(s_i, a)` into `dq` (`(w_i / B) l'(delta_i)` at
/// `a = a_i`, 0 elsewhere; `q` and `dq` row-major `[B, 5]`) and `|delta_i|` into `abs_td` (the new
/// priorities' input, line 12).
pub fn weighted_td_loss(
    loss: TdLoss,
    q: &[f32],
    y: &[f32],
    batch: &Batch,
    dq: &mut [f32],
    abs_td: &mut [f32],
) -> UpdateStats {
    let bsz = y.len();
    let inv_b = 1.0 / bsz as f64;
    let k = loss.huber_delta;
    let (mut total, mut abs_sum) = (0.0f64, 0.0f64);
    dq.iter_mut().for_each(|g| *g = 0.0);
    for i in 0..bsz {
        let a = batch.actions[i];
        let delta = f64::from(q[i * N_ACTIONS + a] - y[i]);
        let w = f64::from(batch.weights[i]);
        let (l, dl) = match loss.kind {
            LossKind::Mse => (delta * delta, 2.0 * delta),
            LossKind::Huber if delta.abs() < k => (0.5 * delta * delta, delta),
            LossKind::Huber => (k * (delta.abs() - 0.5 * k), k * delta.signum()),
        };
        total += w * l;
        abs_sum += delta.abs();
        abs_td[i] = delta.abs() as f32;
        dq[i * N_ACTIONS + a] = (w * dl * inv_b) as f32;
    }
    UpdateStats {
        loss: total * inv_b,
        mean_abs_td: abs_sum * inv_b,
    }
}

/// Row `i` of a row-major `[_, 5]` array.
fn row(values: &[f32], i: usize) -> [f32; N_ACTIONS] {
    core::array::from_fn(|a| values[i * N_ACTIONS + a])
}

/// Adam's settings from the configuration (betas: PyTorch's defaults 0.9, 0.999).
pub fn adam_params(config: &TrainConfig) -> AdamParams {
    AdamParams {
        lr: config.lr,
        beta1: 0.9,
        beta2: 0.999,
        eps: config.adam_eps,
    }
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;

    use super::*;
    use crate::config::Algo;
    use crate::nets::STATE_LEN;

    fn batch(actions: Vec<usize>, weights: Vec<f32>) -> Batch {
        Batch {
            actions,
            weights,
            ..Batch::default()
        }
    }

    #[test]
    fn the_weighted_loss_and_its_gradient_are_the_hand_computed_ones() {
        // Two transitions: q(s0, 1) = 3 against y0 = 1 (delta 2), q(s1, 4) = -1 against y1 = 0.5
        // (delta -1.5); importance weights 1 and 0.5.
        let mut q = vec![0.0f32; 2 * N_ACTIONS];
        q[1] = 3.0;
        q[N_ACTIONS + 4] = -1.0;
        let y = [1.0, 0.5];
        let b = batch(vec![1, 4], vec![1.0, 0.5]);
        let (mut dq, mut abs_td) = (vec![9.0f32; 2 * N_ACTIONS], vec![0.0f32; 2]);

        let mse = TdLoss {
            kind: LossKind::Mse,
            huber_delta: 1.0,
        };
        let s = weighted_td_loss(mse, &q, &y, &b, &mut dq, &mut abs_td);
        // L = (1 * 2^2 + 0.5 * 1.5^2) / 2 = 2.5625; dL/dq = w l'(delta) / B = 2, -0.75.
        assert_eq!(s.loss, 2.5625);
        assert_eq!(s.mean_abs_td, 1.75);
        assert_eq!(abs_td, [2.0, 1.5]);
        let mut want = vec![0.0f32; 2 * N_ACTIONS];
        want[1] = 2.0;
        want[N_ACTIONS + 4] = -0.75;
        assert_eq!(dq, want, "only the taken actions get a gradient");

        let huber = TdLoss {
            kind: LossKind::Huber,
            huber_delta: 1.0,
        };
        let s = weighted_td_loss(huber, &q, &y, &b, &mut dq, &mut abs_td);
        // Both outside k = 1: l = |delta| - 1/2 = 1.5, 1.0; l' = sign(delta).
        assert_eq!(s.loss, (1.0 * 1.5 + 0.5 * 1.0) / 2.0);
        want[1] = 0.5;
        want[N_ACTIONS + 4] = -0.25;
        assert_eq!(dq, want);
        let wide = TdLoss {
            kind: LossKind::Huber,
            huber_delta: 4.0,
        };
        let s = weighted_td_loss(wide, &q, &y, &b, &mut dq, &mut abs_td);
        // Inside k = 4 Huber is half the squared error.
        assert_eq!(s.loss, 2.5625 / 2.0);
        assert_eq!((dq[1], dq[N_ACTIONS + 4]), (1.0, -0.375));
    }

    /// Q-values of `net` on the rows of `states` (row-major, `rows` x 28).
    fn q_values(net: &QNet, states: &[f32], rows: usize) -> Vec<f32> {
        let x = Tensor::from_slice(states).view([rows as i64, STATE_LEN as i64]);
        let mut out = vec![0.0f32; rows * N_ACTIONS];
        tch::no_grad(|| net.forward(&x)).copy_data(&mut out, rows * N_ACTIONS);
        out
    }

    /// The large-margin loss: zero where a right answer already leads by the margin, the
    /// gradient on the best wrong and best right answer otherwise; a few hundred steps teach
    /// two states their right answers.
    #[test]
    fn imitation_steps_teach_the_right_answers() {
        let config = TrainConfig {
            lr: 0.001,
            ..TrainConfig::default()
        };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let mut learner = Learner::new(&config, &mut rng);
        let a: [f32; STATE_LEN] = core::array::from_fn(|i| (i as f32 * 0.37).sin());
        let b: [f32; STATE_LEN] = core::array::from_fn(|i| (i as f32 * 0.91).cos());
        let states: Vec<f32> = a.iter().chain(&b).copied().collect();
        // State a: action 1 only; state b: 3 or 4 are as good.
        let good = [1u8 << 1, (1 << 3) | (1 << 4)];
        let first = learner.imitation_step(&states, &good, 0.8);
        assert!(first > 0.0);
        let mut last = first;
        for _ in 0..400 {
            last = learner.imitation_step(&states, &good, 0.8);
        }
        assert!(last < 1e-3, "loss {first} -> {last}");
        assert_eq!(learner.online.greedy(&a), 1);
        assert!([3, 4].contains(&learner.online.greedy(&b)));
        // Zero loss, zero step: the network no longer moves.
        let before = learner.online.to_vec();
        assert_eq!(learner.imitation_step(&states, &good, 0.8), 0.0);
        let after = learner.online.to_vec();
        let moved = before
            .iter()
            .zip(&after)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f32::max);
        assert!(moved < 1e-6, "moved by {moved}");
    }

    /// DQfD's term: with demonstrations the same update moves the network differently; with none
    /// (weight 0) the update is the paper's, bit for bit.
    #[test]
    fn demonstrations_add_their_margin_term_to_the_update() {
        let config = TrainConfig {
            batch_size: 8,
            buffer_size: 64,
            learning_starts: 8,
            ..TrainConfig::default()
        };
        let run = |weight: f64| {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
            let mut learner = Learner::new(&config, &mut rng);
            for i in 0..16 {
                let s: [f32; STATE_LEN] = core::array::from_fn(|k| ((i * 31 + k) as f32).sin());
                learner.remember(&s, i % 5, 1.0, 0.99, &s);
            }
            let demos: Vec<f32> = (0..4 * STATE_LEN).map(|k| (k as f32 * 0.1).cos()).collect();
            learner.set_demonstrations(demos, vec![1, 2, 4, 8], weight);
            learner.update(0.4, &mut rng).unwrap();
            learner.online.to_vec()
        };
        let (plain, none, taught) = (run(0.0), run(0.0), run(10.0));
        assert_eq!(plain, none);
        assert_ne!(plain, taught);
    }

    /// The demonstrations' batches: uniform over the demonstrations (each of 10 drawn within 20%
    /// of its share in 20,000 draws), every state with its own answers, and no more than there
    /// are.
    #[test]
    fn demonstration_batches_are_uniform_and_keep_each_state_with_its_answers() {
        let n = 3;
        let states: Vec<f32> = (0..10 * n).map(|k| k as f32).collect();
        let good: Vec<u8> = (0..10).map(|i| 1 << (i % 5)).collect();
        let mut demos = Demos {
            states,
            good: good.clone(),
            weight: 1.0,
            grad: FlatGrad::new(crate::nets::NetKind::Dueling, n),
            batch_states: Vec::new(),
            batch_good: Vec::new(),
        };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let mut counts = [0u32; 10];
        for _ in 0..20_000 / 8 {
            demos.draw(8, n, &mut rng);
            assert_eq!(
                (demos.batch_states.len(), demos.batch_good.len()),
                (8 * n, 8)
            );
            for (row, &answers) in demos.batch_states.chunks_exact(n).zip(&demos.batch_good) {
                let i = row[0] as usize / n;
                assert_eq!(
                    row,
                    &[(i * n) as f32, (i * n + 1) as f32, (i * n + 2) as f32]
                );
                assert_eq!(answers, good[i]);
                counts[i] += 1;
            }
        }
        assert!(
            counts.iter().all(|&c| (1600..=2400).contains(&c)),
            "{counts:?}"
        );
        demos.draw(64, n, &mut rng);
        assert_eq!(
            demos.batch_good.len(),
            10,
            "a batch is at most the demonstrations"
        );
    }

    /// One PER-D2MQN update on a seeded buffer, recomputed by hand from the networks it started
    /// with: the returned loss and mean |delta|, the gradient libtorch's backward pass produced
    /// (against central finite differences of the hand loss), and the priorities written back.
    #[test]
    fn an_update_returns_the_loss_gradient_and_priorities_of_its_batch() {
        let config = TrainConfig {
            algo: Algo::PerD2mqn,
            batch_size: 8,
            buffer_size: 64,
            learning_starts: 8,
            loss: LossKind::Mse,
            ..TrainConfig::default()
        };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let mut learner = Learner::new(&config, &mut rng);
        // A target network that differs from the online one, as after some training.
        learner.target = QNet::new(config.algo.spec().net, STATE_LEN, &mut rng);
        for i in 0..32 {
            let s: [f32; STATE_LEN] = core::array::from_fn(|_| rng.random_range(-1.0..1.0));
            let next: [f32; STATE_LEN] = core::array::from_fn(|_| rng.random_range(-1.0..1.0));
            let discount = if i % 5 == 0 { 0.0 } else { config.gamma as f32 };
            learner.remember(
                &s,
                i % N_ACTIONS,
                rng.random_range(-5.0..5.0),
                discount,
                &next,
            );
        }
        let before = learner.online.to_vec();
        let stats = learner.update(0.4, &mut rng).expect("a full batch");
        let b = learner.batch.clone();
        let bsz = config.batch_size;

        // The hand computation, in f64 from the f32 Q-values.
        let target_q = q_values(&learner.target, &b.states, 2 * bsz);
        let y: Vec<f64> = (0..bsz)
            .map(|i| {
                f64::from(per_d2mqn::target(
                    b.rewards[i],
                    b.discounts[i],
                    b.actions[i],
                    &row(&target_q, i),
                    &row(&target_q, bsz + i),
                    learner.munchausen,
                ))
            })
            .collect();
        let hand_loss = |params: &[f32]| -> (f64, Vec<f64>) {
            let net = QNet::from_flat(config.algo.spec().net, STATE_LEN, params);
            let q = q_values(&net, &b.states[..bsz * STATE_LEN], bsz);
            let deltas: Vec<f64> = (0..bsz)
                .map(|i| f64::from(q[i * N_ACTIONS + b.actions[i]]) - y[i])
                .collect();
            let loss = (0..bsz)
                .map(|i| f64::from(b.weights[i]) * deltas[i] * deltas[i])
                .sum::<f64>()
                / bsz as f64;
            (loss, deltas)
        };
        let (loss, deltas) = hand_loss(&before);
        let close =
            |a: f64, b: f64, tol: f64| (a - b).abs() <= tol * a.abs().max(b.abs()).max(1e-3);
        assert!(close(stats.loss, loss, 1e-5), "{} vs {loss}", stats.loss);
        let mean_abs = deltas.iter().map(|d| d.abs()).sum::<f64>() / bsz as f64;
        assert!(close(stats.mean_abs_td, mean_abs, 1e-5));

        // Priorities |delta| + eps, raised to alpha in the sum tree.
        let priorities = learner.replay.state().priorities;
        for (slot, delta) in b.slots.iter().zip(&deltas) {
            let want = (delta.abs() + config.per_eps).powf(config.per_alpha);
            assert!(close(priorities[*slot], want, 1e-5), "slot {slot}");
        }

        // dL/dtheta against central differences, on the 12 largest gradient entries.
        let mut grad = vec![0.0f32; before.len()];
        learner.grad.flat().copy_data(&mut grad, before.len());
        let mut order: Vec<usize> = (0..grad.len()).collect();
        order.sort_by(|&i, &j| grad[j].abs().total_cmp(&grad[i].abs()));
        for &j in &order[..12] {
            let h = 1e-2;
            let (mut plus, mut minus) = (before.clone(), before.clone());
            plus[j] += h;
            minus[j] -= h;
            let numeric = (hand_loss(&plus).0 - hand_loss(&minus).0) / (2.0 * f64::from(h));
            assert!(
                close(f64::from(grad[j]), numeric, 2e-2),
                "parameter {j}: backward {} vs finite difference {numeric}",
                grad[j]
            );
        }
        assert_ne!(learner.online.to_vec(), before, "Adam moved the parameters");
    }

    /// The first update waits for `learning_starts` transitions when that is more than a batch.
    #[test]
    fn no_update_before_learning_starts() {
        let config = TrainConfig {
            batch_size: 8,
            buffer_size: 64,
            learning_starts: 20,
            ..TrainConfig::default()
        };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(6);
        let mut learner = Learner::new(&config, &mut rng);
        for i in 0..20 {
            assert!(learner.update(0.4, &mut rng).is_none(), "{i} transitions");
            let s = [0.1 * i as f32; STATE_LEN];
            learner.remember(&s, i % N_ACTIONS, 1.0, 0.99, &s);
        }
        assert!(learner.update(0.4, &mut rng).is_some(), "20 transitions");
    }
}
