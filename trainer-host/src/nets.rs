//! The Q-networks of docs/SPEC.md section 6, on libtorch, with every parameter in one flat tensor.
//!
//! - [`NetKind::Plain`]: the DQN MLP N-64-128-5, ReLU.
//! - [`NetKind::Dueling`]: the N-64-128 trunk with a value head V (1) and an advantage head A (5),
//!   `Q = V + A - mean(A)` (Wang et al. 2016, Eq. 9; the paper's Eq. 3).
//!
//! N is the length of the state: 28 (the paper's, [`STATE_LEN`]) or 36 (with motion), from
//! `TrainConfig::state`.
//!
//! The parameters are named and shaped like PyTorch's `nn.Linear` (weight `(out, in)` row-major,
//! then bias) and like `policy_core::net::FloatNetwork`'s fields: `w1 b1 w2 b2` then `wq bq`
//! (plain) or `wv wa bv ba` (dueling). They all live, in that order, in one contiguous `f32`
//! tensor ([`QNet::flat`]); each named parameter is a leaf tensor sharing that storage. So the
//! optimiser ([`crate::adam`]) updates the whole network with a handful of tensor operations, the
//! hard target copy is one `copy_`, and a checkpoint is one array.
//!
//! Training does not use autograd: [`QNet::forward_cached`] keeps the two hidden activations and
//! [`QNet::backward`] writes the gradient of all parameters, by the chain rule written out below,
//! straight into one flat gradient tensor ([`FlatGrad`]). For a 3-layer MLP that is about twenty
//! tensor operations, against autograd's graph recording, its backward nodes and a concatenation
//! of eight gradients; a test checks the result against libtorch's autograd.

use rand::RngExt;
use tch::{Kind, Tensor};

/// Length of the paper's state vector (docs/SPEC.md section 2).
pub const STATE_LEN: usize = policy_core::STATE_LEN;
/// Number of actions (paper Table 1).
pub const N_ACTIONS: usize = 5;
/// Width of the first hidden layer (docs/SPEC.md section 6).
pub const HIDDEN1: usize = 64;
/// Width of the second hidden layer (docs/SPEC.md section 6).
pub const HIDDEN2: usize = 128;

/// Which head the network has.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NetKind {
    /// One linear layer 128 -> 5 gives Q (DQN).
    Plain,
    /// V (128 -> 1) and A (128 -> 5), `Q = V + A - mean(A)` (Duel DQN, PMR-DQN, PER-D2MQN).
    Dueling,
}

impl NetKind {
    /// Names and shapes of the parameters of a network on states of `inputs` values, in their
    /// order in the flat tensor.
    pub fn layout(self, inputs: usize) -> Vec<(&'static str, Vec<usize>)> {
        let mut out = vec![
            ("w1", vec![HIDDEN1, inputs]),
            ("b1", vec![HIDDEN1]),
            ("w2", vec![HIDDEN2, HIDDEN1]),
            ("b2", vec![HIDDEN2]),
        ];
        match self {
            NetKind::Plain => {
                out.push(("wq", vec![N_ACTIONS, HIDDEN2]));
                out.push(("bq", vec![N_ACTIONS]));
            }
            NetKind::Dueling => {
                // V and A weights next to each other, then their biases: together they are one
                // (6, 128) layer whose outputs [V, A] fold into Q (see `QNet::q_head`).
                out.push(("wv", vec![1, HIDDEN2]));
                out.push(("wa", vec![N_ACTIONS, HIDDEN2]));
                out.push(("bv", vec![1]));
                out.push(("ba", vec![N_ACTIONS]));
            }
        }
        out
    }

    /// Total number of parameters on states of `inputs` values.
    pub fn n_params(self, inputs: usize) -> usize {
        self.layout(inputs)
            .iter()
            .map(|(_, shape)| shape.iter().product::<usize>())
            .sum()
    }

    /// The kind a stored name is, `"plain"` or `"dueling"`.
    pub fn name(self) -> &'static str {
        match self {
            NetKind::Plain => "plain",
            NetKind::Dueling => "dueling",
        }
    }

    /// Inverse of [`NetKind::name`].
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "plain" => Some(NetKind::Plain),
            "dueling" => Some(NetKind::Dueling),
            _ => None,
        }
    }
}

/// A Q-network: the flat parameter tensor and the named leaves that view it.
pub struct QNet {
    kind: NetKind,
    inputs: usize,
    flat: Tensor,
    params: Vec<Tensor>,
    /// The dueling fold matrix `M` (5 x 6): `Q = M [V, A]`, i.e. `Q_j = V + A_j - mean(A)`.
    fold: Tensor,
    /// The Q layer `(M W_va, M b_va)` computed once for a network that does not change (the
    /// target network between copies); `None` for one that does.
    frozen: Option<(Tensor, Tensor)>,
}

impl QNet {
    /// A network with PyTorch's `nn.Linear` default initialisation: weights and biases uniform in
    /// `(-1/sqrt(fan_in), 1/sqrt(fan_in))`, drawn from `rng` (so a seed gives the same network
    /// whatever libtorch's own generator does).
    pub fn new(kind: NetKind, inputs: usize, rng: &mut impl rand::Rng) -> Self {
        let mut values = Vec::with_capacity(kind.n_params(inputs));
        // A bias takes the fan-in of the weight before it.
        let mut fan_in = inputs;
        for (_, shape) in kind.layout(inputs) {
            if let [_, width] = shape[..] {
                fan_in = width;
            }
            let bound = 1.0 / (fan_in as f32).sqrt();
            let n: usize = shape.iter().product();
            values.extend((0..n).map(|_| rng.random_range(-bound..bound)));
        }
        Self::from_flat(kind, inputs, &values)
    }

    /// A network holding the given parameters (in [`NetKind::layout`] order).
    ///
    /// # Panics
    /// If `values.len() != kind.n_params(inputs)`; callers check lengths read from files first.
    pub fn from_flat(kind: NetKind, inputs: usize, values: &[f32]) -> Self {
        assert_eq!(values.len(), kind.n_params(inputs), "parameter count");
        let flat = Tensor::from_slice(values);
        let params = views(kind, inputs, &flat);
        let fold: Vec<f32> = (0..N_ACTIONS)
            .flat_map(|j| {
                (0..=N_ACTIONS).map(move |c| match c {
                    0 => 1.0,
                    c if c == j + 1 => 1.0 - 1.0 / N_ACTIONS as f32,
                    _ => -1.0 / N_ACTIONS as f32,
                })
            })
            .collect();
        let fold = Tensor::from_slice(&fold).view([N_ACTIONS as i64, N_ACTIONS as i64 + 1]);
        Self {
            kind,
            inputs,
            flat,
            params,
            fold,
            frozen: None,
        }
    }

    /// The head this network has.
    pub fn kind(&self) -> NetKind {
        self.kind
    }

    /// The length of the states it takes.
    pub fn inputs(&self) -> usize {
        self.inputs
    }

    /// All parameters, one flat `f32` tensor (no gradient).
    pub fn flat(&self) -> &Tensor {
        &self.flat
    }

    /// Mutable access to the flat parameters, for the optimiser (un-freezes the network).
    pub fn flat_mut(&mut self) -> &mut Tensor {
        self.frozen = None;
        &mut self.flat
    }

    /// Computes the Q layer once, for a network whose parameters stay as they are until the
    /// next [`QNet::copy_from`] or [`QNet::flat_mut`].
    pub fn freeze(&mut self) {
        self.frozen = None;
        self.frozen = Some(self.q_head());
    }

    /// The output layer as one linear map `h2 -> Q`: `(wq, bq)` for the plain head; for the
    /// dueling head `(M W_va, M b_va)`, where `W_va = [wv; wa]` (6 x 128), `b_va = [bv; ba]` and
    /// `M` is the fold `Q_j = V + A_j - mean(A)` (paper Eq. 3), so one matrix product gives Q.
    fn q_head(&self) -> (Tensor, Tensor) {
        if let Some((w, b)) = &self.frozen {
            return (w.shallow_clone(), b.shallow_clone());
        }
        let p = &self.params;
        match self.kind {
            NetKind::Plain => (p[4].shallow_clone(), p[5].shallow_clone()),
            NetKind::Dueling => {
                let (w_va, b_va) = head_views(&self.flat, self.inputs);
                (self.fold.mm(&w_va), self.fold.mv(&b_va))
            }
        }
    }

    /// The named parameter leaves, in [`NetKind::layout`] order.
    pub fn params(&self) -> &[Tensor] {
        &self.params
    }

    /// The parameters copied to the host, in [`NetKind::layout`] order.
    pub fn to_vec(&self) -> Vec<f32> {
        let mut out = vec![0.0f32; self.kind.n_params(self.inputs)];
        let n = out.len();
        self.flat.copy_data(&mut out, n);
        out
    }

    /// Overwrites this network's parameters with `other`'s (the hard target update).
    pub fn copy_from(&mut self, other: &QNet) {
        assert_eq!(
            (self.kind, self.inputs),
            (other.kind, other.inputs),
            "network kinds differ"
        );
        tch::no_grad(|| self.flat.copy_(&other.flat));
        self.freeze();
    }

    /// Q-values for a batch of (normalised) states `x: [B, N]`, giving `[B, 5]`.
    pub fn forward(&self, x: &Tensor) -> Tensor {
        self.forward_cached(x).0
    }

    /// [`QNet::forward`] that also returns the hidden activations [`QNet::backward`] needs.
    pub fn forward_cached(&self, x: &Tensor) -> (Tensor, Cache) {
        let p = &self.params;
        let h1 = x.linear(&p[0], Some(&p[1])).relu();
        let h2 = h1.linear(&p[2], Some(&p[3])).relu();
        let (wq, bq) = self.q_head();
        let q = h2.linear(&wq, Some(&bq));
        (q, Cache { h1, h2, wq })
    }

    /// Writes into `grad` the gradient of a loss with respect to every parameter, given the
    /// loss's gradient `dq` with respect to the Q-values `[B, 5]` of the batch `x` that
    /// [`QNet::forward_cached`] saw (and its `cache`).
    pub fn backward(&self, x: &Tensor, cache: &Cache, dq: &Tensor, grad: &FlatGrad) {
        let p = &self.params;
        let g = &grad.views;
        let Cache { h1, h2, wq } = cache;
        // Output layer Q = h2 wq^T + bq: dL/dwq = dQ^T h2, dL/dbq = sum_i dQ_i.
        match self.kind {
            NetKind::Plain => {
                let _ = dq.tr().mm_out(&g[4], h2);
                let _ = dq.sum_intlist_out(&g[5], [0i64].as_slice(), false, Kind::Float);
            }
            NetKind::Dueling => {
                // wq = M W_va, bq = M b_va: dL/dW_va = M^T dL/dwq, dL/db_va = M^T dL/dbq.
                let (gw_va, gb_va) = head_views(&grad.flat, self.inputs);
                let fold_t = self.fold.tr();
                let _ = fold_t.mm_out(&gw_va, &dq.tr().mm(h2));
                let _ = fold_t.mv_out(&gb_va, &dq.sum_dim_intlist(0, false, Kind::Float));
            }
        }
        let dh2 = dq.mm(wq);
        // h2 = relu(h1 w2^T + b2)
        let dz2 = h2.threshold_backward(&dh2, 0.0);
        let _ = dz2.tr().mm_out(&g[2], h1);
        let _ = dz2.sum_intlist_out(&g[3], [0i64].as_slice(), false, Kind::Float);
        // h1 = relu(x w1^T + b1)
        let dz1 = h1.threshold_backward(&dz2.mm(&p[2]), 0.0);
        let _ = dz1.tr().mm_out(&g[0], x);
        let _ = dz1.sum_intlist_out(&g[1], [0i64].as_slice(), false, Kind::Float);
    }

    /// Greedy action for one normalised state.
    pub fn greedy(&self, state: &[f32]) -> usize {
        tch::no_grad(|| {
            let q = self.forward(&Tensor::from_slice(state).view([1, state.len() as i64]));
            q.argmax(-1, false).int64_value(&[0]) as usize
        })
    }
}

/// The hidden activations of a batch, kept by [`QNet::forward_cached`] for [`QNet::backward`].
pub struct Cache {
    h1: Tensor,
    h2: Tensor,
    wq: Tensor,
}

/// A flat gradient tensor (same layout as [`QNet::flat`]) and a view of it per parameter.
pub struct FlatGrad {
    flat: Tensor,
    views: Vec<Tensor>,
}

impl FlatGrad {
    /// A zero gradient for a network of `kind` on states of `inputs` values.
    pub fn new(kind: NetKind, inputs: usize) -> Self {
        let flat = Tensor::zeros(
            [kind.n_params(inputs) as i64],
            (Kind::Float, tch::Device::Cpu),
        );
        let views = views(kind, inputs, &flat);
        Self { flat, views }
    }

    /// The whole gradient.
    pub fn flat(&self) -> &Tensor {
        &self.flat
    }

    /// Adds `weight` x `other` into this gradient, in place.
    pub fn add_scaled(&mut self, other: &FlatGrad, weight: f64) {
        tch::no_grad(|| {
            let _ = self.flat.g_add_(&(&other.flat * weight));
        });
    }
}

/// The dueling head's `W_va = [wv; wa]` (6 x 128) and `b_va = [bv; ba]` (6) as views of a flat
/// parameter (or gradient) tensor.
fn head_views(flat: &Tensor, inputs: usize) -> (Tensor, Tensor) {
    let trunk = (HIDDEN1 * inputs + HIDDEN1 + HIDDEN2 * HIDDEN1 + HIDDEN2) as i64;
    let rows = N_ACTIONS as i64 + 1;
    let w = flat
        .narrow(0, trunk, rows * HIDDEN2 as i64)
        .view([rows, HIDDEN2 as i64]);
    let b = flat.narrow(0, trunk + rows * HIDDEN2 as i64, rows);
    (w, b)
}

/// A view of `flat` per parameter of `kind`, shaped as the parameter (sharing storage).
fn views(kind: NetKind, inputs: usize, flat: &Tensor) -> Vec<Tensor> {
    let mut out = Vec::new();
    let mut offset = 0i64;
    for (_, shape) in kind.layout(inputs) {
        let n: usize = shape.iter().product();
        let dims: Vec<i64> = shape.iter().map(|&d| d as i64).collect();
        out.push(flat.narrow(0, offset, n as i64).view(dims.as_slice()));
        offset += n as i64;
    }
    out
}

/// The network's function on parameters `p` (in layout order), V and A as separate layers:
/// the reference that tests hold [`QNet::forward`] and [`QNet::backward`] to (with autograd).
#[cfg(test)]
fn forward_with(kind: NetKind, p: &[Tensor], x: &Tensor) -> Tensor {
    let h = x
        .linear(&p[0], Some(&p[1]))
        .relu()
        .linear(&p[2], Some(&p[3]))
        .relu();
    head(kind, p, &h)
}

#[cfg(test)]
fn head(kind: NetKind, p: &[Tensor], h: &Tensor) -> Tensor {
    match kind {
        NetKind::Plain => h.linear(&p[4], Some(&p[5])),
        NetKind::Dueling => {
            let v = h.linear(&p[4], Some(&p[6]));
            let a = h.linear(&p[5], Some(&p[7]));
            // Q = V + A - mean(A)  (paper Eq. 3)
            let mean_a = a.mean_dim(-1, true, Kind::Float);
            v + a - mean_a
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn rng() -> rand_chacha::ChaCha8Rng {
        rand_chacha::ChaCha8Rng::seed_from_u64(7)
    }

    #[test]
    fn plain_head_shapes() {
        let net = QNet::new(NetKind::Plain, STATE_LEN, &mut rng());
        assert_eq!(
            NetKind::Plain.n_params(STATE_LEN),
            28 * 64 + 64 + 64 * 128 + 128 + 128 * 5 + 5
        );
        let shapes: Vec<Vec<i64>> = net.params().iter().map(|p| p.size()).collect();
        assert_eq!(
            shapes,
            vec![
                vec![64, 28],
                vec![64],
                vec![128, 64],
                vec![128],
                vec![5, 128],
                vec![5]
            ]
        );
        let q = net.forward(&Tensor::zeros([7, 28], (Kind::Float, tch::Device::Cpu)));
        assert_eq!(q.size(), vec![7, 5]);
    }

    #[test]
    fn dueling_q_is_v_plus_a_minus_mean_a() {
        let net = QNet::new(NetKind::Dueling, STATE_LEN, &mut rng());
        let x = Tensor::randn([9, 28], (Kind::Float, tch::Device::Cpu));
        let q = net.forward(&x);
        assert_eq!(q.size(), vec![9, 5]);
        // Recompute V and A by hand from the host copy of the weights.
        let w = net.to_vec();
        let mut xs = vec![0.0f32; 9 * 28];
        x.copy_data(&mut xs, 9 * 28);
        let mut qs = vec![0.0f32; 45];
        q.copy_data(&mut qs, 45);
        let (w1, rest) = w.split_at(64 * 28);
        let (b1, rest) = rest.split_at(64);
        let (w2, rest) = rest.split_at(128 * 64);
        let (b2, rest) = rest.split_at(128);
        let (wv, rest) = rest.split_at(128);
        let (wa, rest) = rest.split_at(5 * 128);
        let (bv, ba) = rest.split_at(1);
        for row in 0..9 {
            let x = &xs[row * 28..row * 28 + 28];
            let h1: Vec<f32> = (0..64)
                .map(|o| (b1[o] + (0..28).map(|i| w1[o * 28 + i] * x[i]).sum::<f32>()).max(0.0))
                .collect();
            let h2: Vec<f32> = (0..128)
                .map(|o| (b2[o] + (0..64).map(|i| w2[o * 64 + i] * h1[i]).sum::<f32>()).max(0.0))
                .collect();
            let v = bv[0] + (0..128).map(|i| wv[i] * h2[i]).sum::<f32>();
            let a: Vec<f32> = (0..5)
                .map(|o| ba[o] + (0..128).map(|i| wa[o * 128 + i] * h2[i]).sum::<f32>())
                .collect();
            let mean_a = a.iter().sum::<f32>() / 5.0;
            for j in 0..5 {
                let expected = v + a[j] - mean_a;
                let got = qs[row * 5 + j];
                assert!(
                    (got - expected).abs() < 1e-4,
                    "row {row} action {j}: {got} vs {expected}"
                );
            }
            // The advantages that Q carries sum to zero around V.
            let q_mean = qs[row * 5..row * 5 + 5].iter().sum::<f32>() / 5.0;
            assert!((q_mean - v).abs() < 1e-4, "mean Q {q_mean} vs V {v}");
        }
    }

    #[test]
    fn leaves_share_the_flat_storage() {
        let mut net = QNet::new(NetKind::Dueling, STATE_LEN, &mut rng());
        let before = net.params()[7].copy();
        tch::no_grad(|| {
            let _ = net.flat_mut().g_add_scalar_(1.0);
        });
        let diff = (&net.params()[7] - before)
            .mean(Kind::Float)
            .double_value(&[]);
        assert!(
            (diff - 1.0).abs() < 1e-6,
            "leaf did not see the flat update: {diff}"
        );
    }

    /// The hand-written backward pass equals libtorch's autograd, for both heads.
    #[test]
    fn backward_matches_autograd() {
        for kind in [NetKind::Plain, NetKind::Dueling] {
            let net = QNet::new(kind, STATE_LEN, &mut rng());
            let x = Tensor::randn([13, 28], (Kind::Float, tch::Device::Cpu));
            let dq = Tensor::randn([13, 5], (Kind::Float, tch::Device::Cpu));
            let (q, cache) = net.forward_cached(&x);
            let grad = FlatGrad::new(kind, STATE_LEN);
            net.backward(&x, &cache, &dq, &grad);

            let leaves: Vec<Tensor> = net
                .params()
                .iter()
                .map(|p| p.detach().copy().set_requires_grad(true))
                .collect();
            let q_ref = forward_with(kind, &leaves, &x);
            let mut frozen = QNet::from_flat(kind, STATE_LEN, &net.to_vec());
            frozen.freeze();
            let diff = (frozen.forward(&x) - q_ref.detach())
                .abs()
                .max()
                .double_value(&[]);
            assert!(diff < 1e-4, "{kind:?} frozen forward differs by {diff}");
            let diff = (&q - q_ref.detach()).abs().max().double_value(&[]);
            assert!(diff < 1e-5, "{kind:?} forward differs by {diff}");
            let loss = (q_ref * &dq).sum(Kind::Float);
            let grads = Tensor::run_backward(&[&loss], &leaves, false, false);
            let reference = Tensor::cat(&grads.iter().map(|g| g.view(-1)).collect::<Vec<_>>(), 0);
            let err = (grad.flat() - &reference).abs().max().double_value(&[]);
            let scale = reference.abs().max().double_value(&[]);
            assert!(
                err <= 1e-5 * scale.max(1.0),
                "{kind:?}: gradient off by {err} (scale {scale})"
            );
        }
    }

    #[test]
    fn init_bounds_follow_fan_in() {
        let net = QNet::new(NetKind::Dueling, STATE_LEN, &mut rng());
        for (p, (name, shape)) in net.params().iter().zip(NetKind::Dueling.layout(STATE_LEN)) {
            let fan_in = match name {
                "w1" | "b1" => 28,
                "w2" | "b2" => 64,
                _ => 128,
            };
            let max = p.abs().max().double_value(&[]);
            assert!(max <= 1.0 / (fan_in as f64).sqrt(), "{name}: {max}");
            // The largest of many uniform draws comes close to the bound.
            if shape.iter().product::<usize>() >= 20 {
                assert!(
                    max > 0.5 / (fan_in as f64).sqrt(),
                    "{name}: {max} too small"
                );
            }
        }
    }
}
