//! Adam (Kingma & Ba 2015, Algorithm 1) over a network's flat parameter tensor, with PyTorch's
//! `torch.optim.Adam` semantics (bias correction, `eps` added after the square root, no weight
//! decay).
//!
//! Why not `tch::nn::Adam`: tch 0.27's optimiser wraps the C++ `torch::optim::Adam` and exposes no
//! way to read or write its moment estimates, so a resumed run would restart Adam from zero. Here
//! the state is three plain values (`m`, `v`, the step count) that a checkpoint stores, and the
//! update is ten tensor operations over all parameters at once instead of ten per parameter.

use tch::Tensor;

/// Adam's hyper-parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AdamParams {
    /// Learning rate.
    pub lr: f64,
    /// Decay of the first-moment estimate.
    pub beta1: f64,
    /// Decay of the second-moment estimate.
    pub beta2: f64,
    /// Added to the root of the second moment.
    pub eps: f64,
}

/// Adam's state for one flat parameter tensor.
pub struct Adam {
    params: AdamParams,
    m: Tensor,
    v: Tensor,
    step: u64,
}

impl Adam {
    /// Zero moments for `n` parameters.
    pub fn new(params: AdamParams, n: usize) -> Self {
        let zeros = || Tensor::zeros([n as i64], (tch::Kind::Float, tch::Device::Cpu));
        Self {
            params,
            m: zeros(),
            v: zeros(),
            step: 0,
        }
    }

    /// Restores a saved state (`m`, `v` as host vectors, the step count).
    pub fn from_state(params: AdamParams, m: &[f32], v: &[f32], step: u64) -> Self {
        Self {
            params,
            m: Tensor::from_slice(m),
            v: Tensor::from_slice(v),
            step,
        }
    }

    /// The first and second moments (host copies) and the step count.
    pub fn state(&self) -> (Vec<f32>, Vec<f32>, u64) {
        let n = self.m.numel();
        let mut m = vec![0.0f32; n];
        let mut v = vec![0.0f32; n];
        self.m.copy_data(&mut m, n);
        self.v.copy_data(&mut v, n);
        (m, v, self.step)
    }

    /// Number of steps taken.
    pub fn steps(&self) -> u64 {
        self.step
    }

    /// One Adam step: `params -= lr / (1 - b1^t) * m / (sqrt(v / (1 - b2^t)) + eps)` with
    /// `m = b1 m + (1 - b1) g`, `v = b2 v + (1 - b2) g^2`.
    pub fn step(&mut self, params: &mut Tensor, grad: &Tensor) {
        let AdamParams {
            lr,
            beta1,
            beta2,
            eps,
        } = self.params;
        self.step += 1;
        let t = self.step as i32;
        let bias1 = 1.0 - beta1.powi(t);
        let bias2 = 1.0 - beta2.powi(t);
        tch::no_grad(|| {
            let _ = self.m.lerp_(grad, 1.0 - beta1);
            let _ = self.v.lerp_(&grad.square(), 1.0 - beta2);
            let mut denom = self.v.sqrt();
            let _ = denom.g_div_scalar_(bias2.sqrt());
            let _ = denom.g_add_scalar_(eps);
            let mut update = &self.m / &denom;
            let _ = update.g_mul_scalar_(lr / bias1);
            let _ = params.g_sub_(&update);
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Adam against a scalar re-implementation of PyTorch's update, over a few steps.
    #[test]
    fn matches_the_reference_update() {
        let hp = AdamParams {
            lr: 0.1,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
        };
        let mut adam = Adam::new(hp, 2);
        let mut p = Tensor::from_slice(&[1.0f32, -2.0]);
        let (mut rp, mut rm, mut rv) = ([1.0f64, -2.0], [0.0f64; 2], [0.0f64; 2]);
        for t in 1..=5 {
            // f(p) = sum p^2 / 2 + p: gradient p + 1.
            let mut host = [0.0f32; 2];
            p.copy_data(&mut host, 2);
            let g = Tensor::from_slice(&[host[0] + 1.0, host[1] + 1.0]);
            adam.step(&mut p, &g);
            for i in 0..2 {
                let g = rp[i] + 1.0;
                rm[i] = 0.9 * rm[i] + 0.1 * g;
                rv[i] = 0.999 * rv[i] + 0.001 * g * g;
                let mhat = rm[i] / (1.0 - 0.9f64.powi(t));
                let vhat = rv[i] / (1.0 - 0.999f64.powi(t));
                rp[i] -= 0.1 * mhat / (vhat.sqrt() + 1e-8);
            }
            p.copy_data(&mut host, 2);
            for i in 0..2 {
                assert!(
                    (host[i] as f64 - rp[i]).abs() < 1e-5,
                    "step {t}: {host:?} vs {rp:?}"
                );
            }
        }
        let (m, v, step) = adam.state();
        assert_eq!(step, 5);
        assert!((m[0] as f64 - rm[0]).abs() < 1e-5 && (v[1] as f64 - rv[1]).abs() < 1e-5);
    }
}
