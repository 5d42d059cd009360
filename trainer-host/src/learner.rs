//! The agent: online and target networks, Adam, the replay buffer, and the one update that all
//! four algorithms share (the paper's Algorithm 1, lines 9-19), with the TD target chosen by the
//! algorithm ([`crate::algos`]).

use rand::RngExt;
use tch::Tensor;

use crate::adam::{Adam, AdamParams};
use crate::algos::per_d2mqn::Munchausen;
use crate::algos::{AlgoSpec, TargetKind, dqn, per_d2mqn};
use crate::config::{LossKind, TrainConfig};
use crate::nets::{FlatGrad, N_ACTIONS, QNet, STATE_LEN};
use crate::replay::{Batch, COL_ACTION, COL_DISCOUNT, COL_REWARD, PerParams, ROW, Replay};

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
    batch_size: usize,
    munchausen: Munchausen,
    loss: LossKind,
    huber_delta: f64,
    grad: FlatGrad,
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
        let online = QNet::new(spec.net, rng);
        let mut target = QNet::from_flat(spec.net, &online.to_vec());
        target.copy_from(&online);
        let per = spec.prioritized.then_some(PerParams {
            alpha: config.per_alpha,
            eps: config.per_eps,
        });
        Self {
            spec,
            adam: Adam::new(adam_params(config), spec.net.n_params()),
            online,
            target,
            replay: Replay::new(config.buffer_size, per),
            batch_size: config.batch_size,
            munchausen: Munchausen {
                alpha: config.m_alpha,
                tau: config.m_tau,
                clip: config.m_clip,
            },
            loss: config.loss,
            huber_delta: config.huber_delta,
            grad: FlatGrad::new(spec.net),
            batch: Batch::default(),
            q_target: vec![0.0; 2 * config.batch_size * N_ACTIONS],
            q_online: vec![0.0; config.batch_size * N_ACTIONS],
            y: vec![0.0; config.batch_size],
            dq: vec![0.0; config.batch_size * N_ACTIONS],
            abs_td: vec![0.0; config.batch_size],
        }
    }

    /// Epsilon-greedy action for a normalised state (Algorithm 1, line 5).
    pub fn act(&self, state: &[f32; STATE_LEN], epsilon: f64, rng: &mut impl rand::Rng) -> usize {
        if rng.random::<f64>() < epsilon {
            rng.random_range(0..N_ACTIONS)
        } else {
            self.online.greedy(state)
        }
    }

    /// Stores a transition (normalised states; `discount = gamma * (1 - terminal)`).
    pub fn remember(
        &mut self,
        state: &[f32; STATE_LEN],
        action: usize,
        reward: f32,
        discount: f32,
        next: &[f32; STATE_LEN],
    ) {
        let mut row = [0.0f32; ROW];
        row[..STATE_LEN].copy_from_slice(state);
        row[STATE_LEN..2 * STATE_LEN].copy_from_slice(next);
        row[COL_ACTION] = action as f32;
        row[COL_REWARD] = reward;
        row[COL_DISCOUNT] = discount;
        self.replay.push(&row);
    }

    /// Copies the online network into the target network (Algorithm 1, line 20).
    pub fn sync_target(&mut self) {
        self.target.copy_from(&self.online);
    }

    /// One gradient step on a batch drawn from the replay buffer (Algorithm 1, lines 9-19), with
    /// importance weights at `beta` under prioritized replay. Returns `None` while the buffer
    /// holds fewer than a batch.
    ///
    /// libtorch does the network work (three forward passes' worth of matrix products, the
    /// backward pass, Adam); the per-transition arithmetic on 5-vectors (targets, TD errors,
    /// priorities, the loss's gradient) is done on the host, where it costs less than one
    /// libtorch call. Two small copies come back from libtorch: the target network's and the
    /// online network's Q-values.
    pub fn update(&mut self, beta: f64, rng: &mut impl rand::Rng) -> Option<UpdateStats> {
        if self.replay.len() < self.batch_size {
            return None;
        }
        let bsz = self.batch_size;
        let b = bsz as i64;
        let n = STATE_LEN as i64;
        // (s, a, r, s', d) ~ D, with P(i) and w_i under PER (lines 9-10).
        self.replay.sample_into(bsz, beta, rng, &mut self.batch);
        let batch = &self.batch;
        let states = Tensor::from_slice(&batch.states).view([2 * b, n]);
        let s = states.narrow(0, 0, b);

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

        // delta = q(s, a) - y (line 16).
        let (q, cache) = self.online.forward_cached(&s);
        q.copy_data(&mut self.q_online, bsz * N_ACTIONS);
        // The importance-weighted loss L = (1/B) sum_i w_i l(delta_i) (lines 17-18) and its
        // gradient with respect to q(s_i, a_i): (w_i / B) l'(delta_i), where l = delta^2
        // (l' = 2 delta) or Huber (l' = clamp(delta, -k, k)).
        let inv_b = 1.0 / bsz as f64;
        let k = self.huber_delta;
        let (mut loss, mut abs_sum) = (0.0f64, 0.0f64);
        self.dq.iter_mut().for_each(|g| *g = 0.0);
        for i in 0..bsz {
            let a = batch.actions[i];
            let delta = f64::from(self.q_online[i * N_ACTIONS + a] - self.y[i]);
            let w = f64::from(batch.weights[i]);
            let (l, dl) = match self.loss {
                LossKind::Mse => (delta * delta, 2.0 * delta),
                LossKind::Huber if delta.abs() < k => (0.5 * delta * delta, delta),
                LossKind::Huber => (k * (delta.abs() - 0.5 * k), k * delta.signum()),
            };
            loss += w * l;
            abs_sum += delta.abs();
            self.abs_td[i] = delta.abs() as f32;
            self.dq[i * N_ACTIONS + a] = (w * dl * inv_b) as f32;
        }
        // New priorities |delta| + eps (line 12).
        self.replay
            .update_priorities(&self.batch.slots, &self.abs_td);

        // Gradient step on theta (line 19).
        let dq = Tensor::from_slice(&self.dq).view([b, N_ACTIONS as i64]);
        self.online.backward(&s, &cache, &dq, &self.grad);
        self.adam.step(self.online.flat_mut(), self.grad.flat());
        Some(UpdateStats {
            loss: loss * inv_b,
            mean_abs_td: abs_sum * inv_b,
        })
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
