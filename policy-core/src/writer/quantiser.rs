//! The quantiser that turns a trained [`FloatNetwork`] into integer codes, scales and
//! multipliers: the [`QuantisedNetwork`] that [`super::encode`] writes. The number formats are
//! those of [`crate::quant`]. Numbers only: the file and its writer ([`super`]) are not used here
//! (the writer uses this module, not the other way round).
//!
//! Data-driven, layer by layer, on the calibration states; the float function raw state -> Q is
//! kept, only how it is rounded is chosen (Nagel et al. 2019; Frantar et al. 2023):
//! 1. **Input re-centring**: every normalised input that the calibration never drives negative
//!    is mapped from `[0, m]` to `[-m, m]` (`m` the largest input magnitude) by the stored
//!    normalisation, so it uses all the symmetric input codes instead of half; the first layer's
//!    weights and biases absorb the change. So the file's normalisation is not the caller's; a
//!    state whose re-centred input is negative at run time saturates at the bottom code.
//! 2. **Cross-layer equalisation**: each hidden unit is scaled (ReLU commutes with a positive
//!    scale, the next layer's column divides it back out) so that every unit's calibration maximum
//!    is the layer's largest, and each uses all 4096 codes of the layer's single activation scale.
//! 3. **Activation scales**: the largest magnitude each layer's input reaches over the
//!    calibration states, over 4095, so no calibration state saturates.
//! 4. **Sequential fitting**: each layer in turn is fitted to the outputs the integer network
//!    actually computes for the layers before it (bit-exact with [`crate::quant`]): a ridge
//!    least-squares refit of its weights and bias onto the float pre-activations (a
//!    generalised bias correction), per-output-channel weight scales `max_i |w[o][i]| / code_max`
//!    (raised where needed so the bias fits), then GPTQ rounding: weights are rounded one input at
//!    a time and each rounding error is compensated on the inputs not yet rounded and on the bias,
//!    using the calibration inputs' second moments.
//! 5. **Requantisation multipliers** `m = round(2^32 scale s_in / s_out)`, clamped to `[1, 2^31)`.
//!
//! Weight widths per layer come from [`QuantConfig`] (default: 12-bit codes in the first layer and
//! the head, int8 in the middle). On the trained PER-D2MQN model this gives 99.4-99.6% int8/f32
//! action agreement on held-out states of its scenario; all-int8 weights give 95-96%, and format
//! version 1 (8-bit activations too) 94.5% (docs/PERFORMANCE.md). About 0.3 s for 10,000
//! calibration states.

use std::fmt;
use std::vec::Vec;

use crate::model::HEAD_ROWS;
use crate::net::{FloatHead, FloatNetwork, HeadKind, Normalisation};
use crate::quant::{
    BIAS_LIMIT, HIDDEN_CODE_MAX, INPUT_CODE_MAX, WeightWidth, pack_layer, pair_stride,
    quantise_input, requantise,
};
use crate::state::STATE_LEN;

/// One quantised dense layer (see [`crate::quant`] for the meaning of each number).
#[derive(Clone, Debug, PartialEq)]
pub struct QuantisedLayer {
    /// Number of outputs.
    pub outputs: usize,
    /// Number of inputs.
    pub inputs: usize,
    /// How the weight codes are stored.
    pub width: WeightWidth,
    /// Weight codes, row-major `(outputs, inputs)`.
    pub weights: Vec<i16>,
    /// Biases in accumulator units.
    pub bias: Vec<i32>,
    /// The word after each row's weights: the requantisation multiplier `m` (hidden layers, i32
    /// LE) or the head's dequantisation scale (f32 LE).
    pub post: Vec<[u8; 4]>,
}

impl QuantisedLayer {
    /// The layer in the packed row-pair layout of [`crate::quant`] ([`pack_layer`]), written
    /// from what the struct holds as it is: missing values (a short `weights`, `bias` or `post`)
    /// are left out, so a malformed layer gives a blob of the wrong length for the reader to
    /// refuse.
    pub fn pack(&self) -> Vec<u8> {
        let mut blob =
            Vec::with_capacity(self.outputs.div_ceil(2) * pair_stride(self.inputs, self.width));
        pack_layer(
            (self.inputs, self.outputs),
            self.width,
            |o, i| self.weights.get(o * self.inputs + i).map(|&q| i32::from(q)),
            |o| self.bias.get(o).copied(),
            |o| self.post.get(o).copied(),
            |bytes| blob.extend_from_slice(bytes),
        );
        blob
    }
}

/// A quantised network with its input normalisation, ready to be written; `N` is the length of
/// the state it takes (28 by default: the paper's).
#[derive(Clone, Debug, PartialEq)]
pub struct QuantisedNetwork<const N: usize = STATE_LEN> {
    /// Input normalisation.
    pub normalisation: Normalisation<N>,
    /// `s_in`, the step of the input codes.
    pub input_scale: f32,
    /// Which head the network has.
    pub head_kind: HeadKind,
    /// First hidden layer.
    pub hidden1: QuantisedLayer,
    /// Second hidden layer.
    pub hidden2: QuantisedLayer,
    /// The head: 6 rows (dueling: value, then the advantages; plain: the Q values, then a row of
    /// zeros).
    pub head: QuantisedLayer,
}

/// Why a network could not be quantised.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum QuantiseError {
    /// No calibration states were given.
    CalibrationEmpty,
    /// A weight or bias of the network is not finite.
    NonFiniteWeights,
    /// The normalisation has a non-finite scale or offset.
    NonFiniteNormalisation,
    /// A calibration state gives a non-finite activation.
    NonFiniteCalibration,
}

impl fmt::Display for QuantiseError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::CalibrationEmpty => "no calibration states",
            Self::NonFiniteWeights => "the network has non-finite weights",
            Self::NonFiniteNormalisation => "the normalisation is not finite",
            Self::NonFiniteCalibration => "a calibration state gives a non-finite activation",
        })
    }
}

impl std::error::Error for QuantiseError {}

/// How [`quantise_with`] stores each layer's weights.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct QuantConfig {
    /// Weight width of `hidden1`, `hidden2` and the head. Default `[I16, I8, I16]`: on the trained
    /// PER-D2MQN model int8 rounding of the first layer alone costs 4 points of action agreement
    /// and of the head 0.3-0.5 (docs/PERFORMANCE.md), while int8 in the 64x128 middle layer
    /// (76% of the weights) keeps the model file under the Cortex-M7's 16 KiB budget.
    pub widths: [WeightWidth; 3],
}

impl Default for QuantConfig {
    fn default() -> Self {
        Self {
            widths: [WeightWidth::I16, WeightWidth::I8, WeightWidth::I16],
        }
    }
}

/// Largest bias the quantiser writes.
const BIAS_WRITE_LIMIT: f32 = BIAS_LIMIT as f32;

/// Ridge term of the per-layer least-squares fits, relative to the mean input energy: keeps the
/// fit near the float weights in directions the calibration states do not explore.
const DAMPING: f64 = 0.01;

/// Largest factor cross-layer equalisation scales a hidden unit by.
const MAX_EQUALISATION: f64 = 1e4;

/// `max / levels`, or 1.0 where that is not a normal f32 (a layer the calibration never drove).
fn activation_scale(max: f32, levels: i32) -> f32 {
    let s = max / levels as f32;
    if s.is_normal() { s } else { 1.0 }
}

/// A dense layer in f64, weights row-major `(outputs, inputs)`: the quantiser's working copy.
#[derive(Clone, Debug)]
struct Dense {
    outputs: usize,
    inputs: usize,
    w: Vec<f64>,
    b: Vec<f64>,
}

impl Dense {
    fn new<const IN: usize, const OUT: usize>(w: &[[f32; IN]; OUT], b: &[f32; OUT]) -> Self {
        Self {
            outputs: OUT,
            inputs: IN,
            w: w.iter().flatten().map(|&v| f64::from(v)).collect(),
            b: b.iter().map(|&v| f64::from(v)).collect(),
        }
    }

    /// Stacks the rows of `layers` (the head's value and advantage rows share their input).
    fn stack(layers: &[Dense]) -> Self {
        Self {
            outputs: layers.iter().map(|l| l.outputs).sum(),
            inputs: layers[0].inputs,
            w: layers.iter().flat_map(|l| l.w.iter().copied()).collect(),
            b: layers.iter().flat_map(|l| l.b.iter().copied()).collect(),
        }
    }

    /// `w x + b` for every row of `x` (`n x inputs`, row-major), optionally through ReLU.
    fn apply(&self, x: &[f64], relu: bool) -> Vec<f64> {
        let mut out = Vec::with_capacity(x.len() / self.inputs * self.outputs);
        for xs in x.chunks_exact(self.inputs) {
            for (row, b) in self.w.chunks_exact(self.inputs).zip(&self.b) {
                let v = b + row.iter().zip(xs).map(|(w, x)| w * x).sum::<f64>();
                out.push(if relu { v.max(0.0) } else { v });
            }
        }
        out
    }
}

/// The float network's layers, as the quantiser transforms them (every transformation keeps the
/// function of raw state -> Q exactly, up to float rounding).
struct Layers {
    hidden1: Dense,
    hidden2: Dense,
    /// Dueling: value then advantage rows; plain: the Q rows.
    head: Dense,
    dueling: bool,
}

impl Layers {
    fn new<const N: usize>(net: &FloatNetwork<N>) -> Self {
        let (head, dueling) = match &net.head {
            FloatHead::Dueling { wv, bv, wa, ba } => (
                Dense::stack(&[Dense::new(&[*wv], &[*bv]), Dense::new(wa, ba)]),
                true,
            ),
            FloatHead::Plain { wq, bq } => (Dense::new(wq, bq), false),
        };
        Self {
            hidden1: Dense::new(&net.w1, &net.b1),
            hidden2: Dense::new(&net.w2, &net.b2),
            head,
            dueling,
        }
    }
}

/// Re-centres the network input so the symmetric input codes are all used: every input that is
/// never negative over the calibration states is mapped from `[0, m]` to `[-m, m]` (`x' = 2 x - m`,
/// `m` the largest input magnitude, which sets `s_in` as before), doubling its resolution; the
/// first layer absorbs the change (`w' = w / 2`, `b' = b + sum w m / 2`). Inputs that go negative
/// keep their normalisation. Returns the normalisation the file stores.
fn recentre_inputs<const N: usize>(
    layers: &mut Layers,
    norm: &Normalisation<N>,
    calibration: &[[f32; N]],
) -> Normalisation<N> {
    let mut min = [f32::INFINITY; N];
    let mut m = 0.0f32;
    for state in calibration {
        for (i, x) in norm.apply(state).iter().enumerate() {
            min[i] = min[i].min(*x);
            m = m.max(x.abs());
        }
    }
    let mut out = *norm;
    if !m.is_normal() {
        return out;
    }
    let l1 = &mut layers.hidden1;
    for (i, &lowest) in min.iter().enumerate() {
        if lowest < 0.0 {
            continue;
        }
        out.scale[i] = 2.0 * norm.scale[i];
        out.offset[i] = 2.0 * norm.offset[i] - m;
        if !(out.scale[i].is_finite() && out.offset[i].is_finite()) {
            out.scale[i] = norm.scale[i];
            out.offset[i] = norm.offset[i];
            continue;
        }
        // x' = 2 x + c exactly as stored: x = (x' - c) / 2.
        let c = f64::from(out.offset[i]) - 2.0 * f64::from(norm.offset[i]);
        for o in 0..l1.outputs {
            let w = &mut l1.w[o * l1.inputs + i];
            l1.b[o] -= *w * c / 2.0;
            *w /= 2.0;
        }
    }
    out
}

/// Cross-layer equalisation (Nagel et al. 2019): ReLU commutes with a positive scale, so hidden
/// unit `k` of `first` can be multiplied by `c_k` (its row and bias) and divided back out of
/// column `k` of `next`. `c_k = top / max_k` brings every unit's calibration maximum up to the
/// largest one's, so that each unit uses all 4096 codes of the layer's single activation scale
/// (the first layer's per-output-channel weight scales follow the rows; the next layer's weights
/// are quantised after, by [`quantise_dense`]).
fn equalise(first: &mut Dense, next: &mut Dense, x: &[f64]) {
    let h = first.apply(x, true);
    let mut max = vec![0.0f64; first.outputs];
    for row in h.chunks_exact(first.outputs) {
        for (m, v) in max.iter_mut().zip(row) {
            *m = m.max(*v);
        }
    }
    let top = max.iter().fold(0.0f64, |a, &b| a.max(b));
    for (k, &m) in max.iter().enumerate() {
        if !(m > 0.0 && top > 0.0) {
            continue;
        }
        // Capped: a unit that barely turns on is not worth overflowing its row for.
        let c = (top / m).min(MAX_EQUALISATION);
        for w in &mut first.w[k * first.inputs..(k + 1) * first.inputs] {
            *w *= c;
        }
        first.b[k] *= c;
        for o in 0..next.outputs {
            next.w[o * next.inputs + k] /= c;
        }
    }
}

/// Lower Cholesky factor of the symmetric positive definite `a` (`n x n`), or `None`.
fn cholesky(a: &[f64], n: usize) -> Option<Vec<f64>> {
    let mut l = vec![0.0; n * n];
    for j in 0..n {
        let mut d = a[j * n + j];
        for k in 0..j {
            d -= l[j * n + k] * l[j * n + k];
        }
        if d.is_nan() || d <= 0.0 {
            return None;
        }
        let d = d.sqrt();
        l[j * n + j] = d;
        for i in j + 1..n {
            let mut s = a[i * n + j];
            for k in 0..j {
                s -= l[i * n + k] * l[j * n + k];
            }
            l[i * n + j] = s / d;
        }
    }
    Some(l)
}

/// Inverse of the symmetric positive definite `a`, from its Cholesky factor.
fn inverse_spd(a: &[f64], n: usize) -> Option<Vec<f64>> {
    let l = cholesky(a, n)?;
    // L^-1 by forward substitution, then A^-1 = L^-T L^-1.
    let mut li = vec![0.0; n * n];
    for c in 0..n {
        for i in c..n {
            let mut s = if i == c { 1.0 } else { 0.0 };
            for k in c..i {
                s -= l[i * n + k] * li[k * n + c];
            }
            li[i * n + c] = s / l[i * n + i];
        }
    }
    let mut inv = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..=i {
            let s: f64 = (i..n).map(|k| li[k * n + i] * li[k * n + j]).sum();
            inv[i * n + j] = s;
            inv[j * n + i] = s;
        }
    }
    Some(inv)
}

/// What the fits of one layer need from its calibration inputs: the damped second moments of the
/// int8 inputs `H` (inverted), their cross moments with the float inputs `C`, the rounding order
/// and the GPTQ factor (see [`quantise_dense`]).
struct Factors {
    hinv: Option<Vec<f64>>,
    c: Vec<f64>,
    order: Vec<usize>,
    u: Option<Vec<f64>>,
}

impl Factors {
    /// From `xf`, `xq` (`samples x inputs`).
    fn new(xf: &[f64], xq: &[f64], inputs: usize) -> Self {
        let n = inputs + 1;
        let mut h = vec![0.0; n * n];
        let mut c = vec![0.0; n * n]; // sum xf_aug xq_aug^T
        let aug = |x: &[f64], i: usize| if i < inputs { x[i] } else { 1.0 };
        for (f, q) in xf.chunks_exact(inputs).zip(xq.chunks_exact(inputs)) {
            for i in 0..n {
                let (fi, qi) = (aug(f, i), aug(q, i));
                if fi == 0.0 && qi == 0.0 {
                    continue;
                }
                for j in 0..n {
                    let qj = aug(q, j);
                    h[i * n + j] += qi * qj;
                    c[i * n + j] += fi * qj;
                }
            }
        }
        let samples = (xq.len() / inputs).max(1) as f64;
        for v in h.iter_mut().chain(c.iter_mut()) {
            *v /= samples;
        }
        let mean_diag = (0..n).map(|i| h[i * n + i]).sum::<f64>() / n as f64;
        let lambda = DAMPING * if mean_diag > 0.0 { mean_diag } else { 1.0 };
        let mut hd = h.clone();
        for i in 0..n {
            hd[i * n + i] += lambda;
            c[i * n + i] += lambda;
        }
        let hinv = inverse_spd(&hd, n);
        // Rounding order: most energetic input first, the bias last.
        let mut order: Vec<usize> = (0..inputs).collect();
        order.sort_by(|&a, &b| h[b * n + b].total_cmp(&h[a * n + a]));
        order.push(inputs);
        // Upper Cholesky factor U of the inverse Hessian in that order (H^-1 = U^T U).
        let u = hinv.as_ref().and_then(|hinv| {
            let p: Vec<f64> = (0..n * n)
                .map(|k| hinv[order[k / n] * n + order[k % n]])
                .collect();
            cholesky(&p, n)
        });
        Self { hinv, c, order, u }
    }
}

/// One layer's quantised weights before the post words: codes, per-row weight scales and biases.
struct Fitted {
    codes: Vec<i16>,
    scales: Vec<f32>,
    bias: Vec<i32>,
}

/// Quantises one layer against calibration data (the sequential, data-driven quantiser).
///
/// `xf`: the layer's float inputs on the calibration states; `xq`: the same inputs as the integer
/// network computes them (already-quantised earlier layers), both `n x inputs`. The target is the
/// float layer's pre-activation `w xf + b`:
/// 1. least squares: the float weights and bias that best map `xq` onto that target (ridge towards
///    the float weights), which corrects the error the earlier layers' quantisation left in `xq`
///    (bias correction is its constant column);
/// 2. per-output-channel scales `max |w| / code_max`;
/// 3. error-compensating rounding (GPTQ, Frantar et al. 2023): the weights are rounded one input
///    at a time, most energetic input first, and each rounding error is compensated on the inputs
///    not yet rounded and finally on the bias, so that the row's output error over the
///    calibration inputs is kept small, rather than each weight's error.
fn quantise_dense(layer: &Dense, xf: &[f64], xq: &[f64], s_in: f32, width: WeightWidth) -> Fitted {
    let (inputs, outputs) = (layer.inputs, layer.outputs);
    let n = inputs + 1; // the constant input of the bias last
    let f = Factors::new(xf, xq, inputs);
    let code_max = width.code_max();
    let mut fitted = Fitted {
        codes: Vec::with_capacity(outputs * inputs),
        scales: Vec::with_capacity(outputs),
        bias: Vec::with_capacity(outputs),
    };
    for o in 0..outputs {
        let (hinv, c, order, u) = (&f.hinv, &f.c, &f.order, &f.u);
        let mut row: Vec<f64> = layer.w[o * inputs..(o + 1) * inputs].to_vec();
        row.push(layer.b[o]);
        // 1. least squares: row' = row (C + l I) (H + l I)^-1.
        if let Some(hinv) = hinv {
            let m: Vec<f64> = (0..n)
                .map(|j| (0..n).map(|i| row[i] * c[i * n + j]).sum())
                .collect();
            row = (0..n)
                .map(|j| (0..n).map(|i| m[i] * hinv[i * n + j]).sum())
                .collect();
        }
        // 2. the channel's scale.
        let max = row[..inputs].iter().fold(0.0f64, |m, v| m.max(v.abs())) as f32;
        let mut scale =
            (max / code_max as f32).max(row[inputs].abs() as f32 / (s_in * BIAS_WRITE_LIMIT));
        if !scale.is_normal() {
            scale = 1.0; // an all-zero row with a zero bias: any scale will do
        }
        // 3. error-compensating rounding.
        let (codes, bias) = round_row(&row, f64::from(scale), code_max, order, u.as_deref());
        let bias_code = (bias as f32 / (scale * s_in))
            .round()
            .clamp(-BIAS_WRITE_LIMIT, BIAS_WRITE_LIMIT) as i32;
        fitted.codes.extend_from_slice(&codes);
        fitted.scales.push(scale);
        fitted.bias.push(bias_code);
    }
    fitted
}

/// GPTQ rounding of `row` (weights, then the bias; the least-squares target) on the grid
/// `step`: the weights are rounded in `order`, each rounding error being spread over the weights
/// not yet rounded and the bias through `u`, the upper Cholesky factor of the inverse (damped)
/// input Hessian in that order (`None`: plain rounding). Returns the codes and the bias.
fn round_row(
    row: &[f64],
    step: f64,
    code_max: i32,
    order: &[usize],
    u: Option<&[f64]>,
) -> (Vec<i16>, f64) {
    let n = row.len();
    let inputs = n - 1;
    let qmax = f64::from(code_max);
    let mut codes = vec![0i16; inputs];
    let mut w: Vec<f64> = order.iter().map(|&i| row[i]).collect();
    for j in 0..inputs {
        let q = (w[j] / step).round().clamp(-qmax, qmax);
        codes[order[j]] = q as i16;
        if let Some(u) = u {
            let e = (w[j] - q * step) / u[j * n + j];
            for k in j + 1..n {
                w[k] -= e * u[k * n + j];
            }
        }
    }
    (codes, w[inputs])
}

/// A hidden layer from its fit: requantisation multipliers `round(2^32 scale s_in / s_out)`,
/// clamped to `[1, 2^31)` (a multiplier of 0.5 or more would need weight steps coarser than half
/// an output step, which equalised layers do not have).
fn hidden_layer(
    fitted: Fitted,
    inputs: usize,
    width: WeightWidth,
    s_in: f32,
    s_out: f32,
) -> QuantisedLayer {
    let post = fitted
        .scales
        .iter()
        .map(|&scale| {
            let m = (f64::from(scale) * f64::from(s_in) / f64::from(s_out) * 2f64.powi(32)).round();
            (m.clamp(1.0, f64::from(i32::MAX)) as i32).to_le_bytes()
        })
        .collect();
    QuantisedLayer {
        outputs: fitted.scales.len(),
        inputs,
        width,
        weights: fitted.codes,
        bias: fitted.bias,
        post,
    }
}

/// The integer network's hidden codes after `layer` on input codes `x` (`n x inputs`), as
/// [`crate::quant`] computes them.
fn run_relu(layer: &QuantisedLayer, x: &[i16]) -> Vec<i16> {
    let mut out = Vec::with_capacity(x.len() / layer.inputs * layer.outputs);
    for xs in x.chunks_exact(layer.inputs) {
        for (o, row) in layer.weights.chunks_exact(layer.inputs).enumerate() {
            let acc = row.iter().zip(xs).fold(layer.bias[o], |acc, (&w, &x)| {
                acc.wrapping_add(i32::from(w) * i32::from(x))
            });
            out.push(requantise(acc, i32::from_le_bytes(layer.post[o])));
        }
    }
    out
}

/// Quantises `net` with the default [`QuantConfig`]; see [`quantise_with`].
pub fn quantise<const N: usize>(
    net: &FloatNetwork<N>,
    norm: &Normalisation<N>,
    calibration: &[[f32; N]],
) -> Result<QuantisedNetwork<N>, QuantiseError> {
    quantise_with(net, norm, calibration, &QuantConfig::default())
}

/// Quantises `net` with activation scales calibrated on `calibration` (raw states; `norm` is
/// applied to them as the runtime will). See the module documentation for the method.
pub fn quantise_with<const N: usize>(
    net: &FloatNetwork<N>,
    norm: &Normalisation<N>,
    calibration: &[[f32; N]],
    config: &QuantConfig,
) -> Result<QuantisedNetwork<N>, QuantiseError> {
    if calibration.is_empty() {
        return Err(QuantiseError::CalibrationEmpty);
    }
    if !net.is_finite() {
        return Err(QuantiseError::NonFiniteWeights);
    }
    if !norm.is_finite() {
        return Err(QuantiseError::NonFiniteNormalisation);
    }
    for state in calibration {
        let a = net.activations(norm, state);
        let mut all = a.input.iter().chain(&a.hidden1).chain(&a.hidden2);
        if !all.all(|v| v.is_finite()) {
            return Err(QuantiseError::NonFiniteCalibration);
        }
    }
    let mut layers = Layers::new(net);
    let normalisation = recentre_inputs(&mut layers, norm, calibration);
    // Float activations of the (transformed) network.
    let inputs: Vec<f32> = calibration
        .iter()
        .flat_map(|s| normalisation.apply(s))
        .collect();
    let x0: Vec<f64> = inputs.iter().map(|&v| f64::from(v)).collect();
    equalise(&mut layers.hidden1, &mut layers.hidden2, &x0);
    let h1 = layers.hidden1.apply(&x0, true);
    equalise(&mut layers.hidden2, &mut layers.head, &h1);
    let h1 = layers.hidden1.apply(&x0, true);
    let h2 = layers.hidden2.apply(&h1, true);
    let max = |v: &[f64]| v.iter().fold(0.0f64, |m, x| m.max(x.abs())) as f32;
    let s = [
        activation_scale(max(&x0), INPUT_CODE_MAX),
        activation_scale(max(&h1), HIDDEN_CODE_MAX),
        activation_scale(max(&h2), HIDDEN_CODE_MAX),
    ];
    let [w1, w2, w3] = config.widths;
    // Layer by layer, each fitted to the integer outputs of the layers before it.
    let inv_s0 = 1.0 / s[0];
    let c0: Vec<i16> = inputs.iter().map(|&x| quantise_input(x, inv_s0)).collect();
    let values = |codes: &[i16], s: f32| -> Vec<f64> {
        codes.iter().map(|&q| f64::from(s) * f64::from(q)).collect()
    };
    let fit1 = quantise_dense(&layers.hidden1, &x0, &values(&c0, s[0]), s[0], w1);
    let hidden1 = hidden_layer(fit1, N, w1, s[0], s[1]);
    let c1 = run_relu(&hidden1, &c0);
    let fit2 = quantise_dense(&layers.hidden2, &h1, &values(&c1, s[1]), s[1], w2);
    let hidden2 = hidden_layer(fit2, hidden1.outputs, w2, s[1], s[2]);
    let c2 = run_relu(&hidden2, &c1);
    let fit3 = quantise_dense(&layers.head, &h2, &values(&c2, s[2]), s[2], w3);
    let mut head = QuantisedLayer {
        outputs: fit3.scales.len(),
        inputs: hidden2.outputs,
        width: w3,
        post: fit3
            .scales
            .iter()
            .map(|&w| (w * s[2]).to_le_bytes())
            .collect(),
        weights: fit3.codes,
        bias: fit3.bias,
    };
    // A plain head's 5 rows are padded to the packed layout's 6 with zeros (and scale 1).
    while head.outputs < HEAD_ROWS {
        head.outputs += 1;
        head.weights.extend(std::iter::repeat_n(0, head.inputs));
        head.bias.push(0);
        head.post.push(1.0f32.to_le_bytes());
    }
    Ok(QuantisedNetwork {
        normalisation,
        input_scale: s[0],
        head_kind: if layers.dueling {
            HeadKind::Dueling
        } else {
            HeadKind::Plain
        },
        hidden1,
        hidden2,
        head,
    })
}

#[cfg(test)]
mod tests {
    //! The numeric routines on cases small enough to work by hand; the working is in the comments
    //! (exact fractions: every value below is a dyadic rational or checked with a tolerance).
    use super::*;

    fn close(a: &[f64], b: &[f64], tol: f64) -> bool {
        a.len() == b.len()
            && a.iter()
                .zip(b)
                .all(|(x, y)| (x - y).abs() <= tol * y.abs().max(1.0))
    }

    fn matmul(a: &[f64], b: &[f64], n: usize) -> Vec<f64> {
        (0..n * n)
            .map(|k| (0..n).map(|j| a[k / n * n + j] * b[j * n + k % n]).sum())
            .collect()
    }

    const IDENTITY3: [f64; 9] = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];

    #[test]
    fn cholesky_factors_a_known_spd_matrix_exactly() {
        // l00 = sqrt(4) = 2; l10 = 12 / 2 = 6; l20 = -16 / 2 = -8;
        // l11 = sqrt(37 - 36) = 1; l21 = (-43 - (-8)(6)) / 1 = 5; l22 = sqrt(98 - 64 - 25) = 3.
        let a = [4.0, 12.0, -16.0, 12.0, 37.0, -43.0, -16.0, -43.0, 98.0];
        let l = cholesky(&a, 3).unwrap();
        assert_eq!(l, [2.0, 0.0, 0.0, 6.0, 1.0, 0.0, -8.0, 5.0, 3.0]);
    }

    #[test]
    fn cholesky_refuses_matrices_that_are_not_positive_definite() {
        // Eigenvalues 3 and -1: d = 1 - 2^2 = -3 at the second pivot.
        assert_eq!(cholesky(&[1.0, 2.0, 2.0, 1.0], 2), None);
        // Semi-definite (eigenvalue 0): the second pivot is exactly 0.
        assert_eq!(cholesky(&[1.0, 1.0, 1.0, 1.0], 2), None);
        assert_eq!(cholesky(&[0.0], 1), None);
        assert_eq!(cholesky(&[-1.0], 1), None);
        assert_eq!(cholesky(&[f64::NAN], 1), None);
        assert_eq!(inverse_spd(&[1.0, 2.0, 2.0, 1.0], 2), None);
    }

    #[test]
    fn inverse_spd_inverts_small_matrices() {
        // [[4, 2], [2, 3]]: det 8, inverse [[3, -2], [-2, 4]] / 8.
        let inv = inverse_spd(&[4.0, 2.0, 2.0, 3.0], 2).unwrap();
        assert!(close(&inv, &[0.375, -0.25, -0.25, 0.5], 1e-15), "{inv:?}");
        // The 3x3 above: L^-1 = [[1/2, 0, 0], [-3, 1, 0], [19/3, -5/3, 1/3]] (row 2 solves
        // 3c = 1, b + 5c = 0, 2a + 6b - 8c = 0), A^-1 = L^-T L^-1 =
        // [[1777/36, -122/9, 19/9], [-122/9, 34/9, -5/9], [19/9, -5/9, 1/9]].
        let a = [4.0, 12.0, -16.0, 12.0, 37.0, -43.0, -16.0, -43.0, 98.0];
        let inv = inverse_spd(&a, 3).unwrap();
        let want = [
            1777.0 / 36.0,
            -122.0 / 9.0,
            19.0 / 9.0,
            -122.0 / 9.0,
            34.0 / 9.0,
            -5.0 / 9.0,
            19.0 / 9.0,
            -5.0 / 9.0,
            1.0 / 9.0,
        ];
        assert!(close(&inv, &want, 1e-12), "{inv:?}");
        assert!(close(&matmul(&a, &inv, 3), &IDENTITY3, 1e-12));
        assert!(close(&matmul(&inv, &a, 3), &IDENTITY3, 1e-12));
    }

    /// The inverse Hessian of the rounding tests, in rounding order (weight 0, weight 1, bias):
    /// `L L^T` for `L = [[2, 0, 0], [1, 1, 0], [1/2, 1, 1]]`, so its factor is exact.
    const HINV: [f64; 9] = [4.0, 2.0, 1.0, 2.0, 2.0, 1.5, 1.0, 1.5, 2.25];
    const HINV_FACTOR: [f64; 9] = [2.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.5, 1.0, 1.0];

    #[test]
    fn gptq_rounding_compensates_each_error_on_the_inputs_not_yet_rounded() {
        let u = cholesky(&HINV, 3).unwrap();
        assert_eq!(u, HINV_FACTOR);
        // Step 1, row [9/4, 9/16 | bias 1/2]:
        // input 0: 9/4 -> code 2, error 1/4, e = 1/4 / u00 = 1/8; input 1 -= e u10 = 1/8 ->
        //   7/16; bias -= e u20 = 1/16 -> 7/16;
        // input 1: 7/16 -> code 0 (plain rounding of 9/16 would give 1), e = 7/16 / u11 = 7/16;
        //   bias -= e u21 = 7/16 -> 0.
        let row = [2.25, 0.5625, 0.5];
        assert_eq!(
            round_row(&row, 1.0, 127, &[0, 1, 2], Some(&u)),
            (vec![2, 0], 0.0)
        );
        // Without a factor: plain rounding, bias as it was.
        assert_eq!(
            round_row(&row, 1.0, 127, &[0, 1, 2], None),
            (vec![2, 1], 0.5)
        );
        // The point of it: the output error over the calibration inputs, (w - w_q)^T H (w - w_q)
        // with H = HINV^-1 = [[9/16, -3/4, 1/4], [-3/4, 2, -1], [1/4, -1, 1]], is 53/256 for
        // the compensated rounding (error [1/4, 9/16, 1/2]) and 149/256 for plain rounding
        // ([1/4, -7/16, 0]).
        let h = inverse_spd(&HINV, 3).unwrap();
        let energy = |d: [f64; 3]| -> f64 { (0..9).map(|k| d[k / 3] * h[k] * d[k % 3]).sum() };
        assert!((energy([0.25, 0.5625, 0.5]) - 53.0 / 256.0).abs() < 1e-12);
        assert!((energy([0.25, -0.4375, 0.0]) - 149.0 / 256.0).abs() < 1e-12);
    }

    #[test]
    fn gptq_rounding_follows_the_order_and_compensates_clamped_codes() {
        let u = cholesky(&HINV, 3).unwrap();
        // Input 1 first: the same arithmetic as above, the codes written back by input index.
        assert_eq!(
            round_row(&[0.5625, 2.25, 0.5], 1.0, 127, &[1, 0, 2], Some(&u)),
            (vec![0, 2], 0.0)
        );
        // Step 1/4: input 0 is 9 steps exactly, no error to pass on; input 1 is 9/4 steps ->
        // code 2, error 9/16 - 2/4 = 1/16 (in weight units), bias 1/2 - 1/16 = 7/16.
        assert_eq!(
            round_row(&[2.25, 0.5625, 0.5], 0.25, 127, &[0, 1, 2], Some(&u)),
            (vec![9, 2], 0.4375)
        );
        // code_max 1: input 0 clamps to 1, error 5/4, e = 5/8; input 1: 9/16 - 5/8 = -1/16,
        // bias 1/2 - 5/16 = 3/16; input 1 -> code 0, e = -1/16, bias 3/16 + 1/16 = 1/4.
        assert_eq!(
            round_row(&[2.25, 0.5625, 0.5], 1.0, 1, &[0, 1, 2], Some(&u)),
            (vec![1, 0], 0.25)
        );
    }

    /// `next(relu(first x))` for every row of `x`.
    fn two_layers(first: &Dense, next: &Dense, x: &[f64]) -> Vec<f64> {
        next.apply(&first.apply(x, true), false)
    }

    fn unit_maxima(first: &Dense, x: &[f64]) -> Vec<f64> {
        let h = first.apply(x, true);
        (0..first.outputs)
            .map(|k| {
                h.iter()
                    .skip(k)
                    .step_by(first.outputs)
                    .fold(0.0, |m: f64, &v| m.max(v))
            })
            .collect()
    }

    #[test]
    fn equalisation_keeps_the_function_and_lifts_every_unit_to_the_largest_maximum() {
        // 2 inputs -> 3 ReLU units -> 2 outputs. On the calibration rows (1, 2) and (3, 1) the
        // units reach 1, 3 (max 3); 4, 2 (max 4); -7, -6 (never on: left as it is). So unit 0 is
        // scaled by c = 4/3 (row and bias), column 0 of `next` divided by it; unit 1 by 1.
        let mut first = Dense {
            outputs: 3,
            inputs: 2,
            w: vec![1.0, 0.0, 0.0, 2.0, 1.0, 1.0],
            b: vec![0.0, 0.0, -10.0],
        };
        let mut next = Dense {
            outputs: 2,
            inputs: 3,
            w: vec![1.0, 2.0, 3.0, -1.0, 0.5, 4.0],
            b: vec![0.25, -0.5],
        };
        let x = [1.0, 2.0, 3.0, 1.0];
        // Other inputs too, one of which turns unit 2 on: ReLU commutes with any positive scale.
        let probe = [1.0, 2.0, 3.0, 1.0, -1.0, 5.0, 10.0, 10.0, 0.5, -2.0];
        let before = two_layers(&first, &next, &probe);
        assert_eq!(unit_maxima(&first, &x), [3.0, 4.0, 0.0]);
        equalise(&mut first, &mut next, &x);
        assert!(close(&unit_maxima(&first, &x), &[4.0, 4.0, 0.0], 1e-15));
        assert!(close(
            &first.w,
            &[4.0 / 3.0, 0.0, 0.0, 2.0, 1.0, 1.0],
            1e-15
        ));
        assert_eq!(first.b, [0.0, 0.0, -10.0]);
        assert!(close(&next.w, &[0.75, 2.0, 3.0, -0.75, 0.5, 4.0], 1e-15));
        assert_eq!(next.b, [0.25, -0.5]);
        assert!(close(&two_layers(&first, &next, &probe), &before, 1e-14));
    }

    #[test]
    fn equalisation_caps_the_scale_of_a_unit_that_barely_turns_on() {
        // Maxima 1e-6 and 1: unit 0 would need 1e6, gets MAX_EQUALISATION (1e4).
        let mut first = Dense {
            outputs: 2,
            inputs: 1,
            w: vec![1e-6, 1.0],
            b: vec![0.0, 0.0],
        };
        let mut next = Dense {
            outputs: 1,
            inputs: 2,
            w: vec![1.0, 1.0],
            b: vec![0.0],
        };
        equalise(&mut first, &mut next, &[1.0]);
        assert!(close(&first.w, &[1e-6 * MAX_EQUALISATION, 1.0], 1e-15));
        assert!(close(&next.w, &[1.0 / MAX_EQUALISATION, 1.0], 1e-15));
    }

    #[test]
    fn activation_scale_is_max_over_levels_or_one() {
        assert_eq!(activation_scale(8.0, 4), 2.0);
        assert_eq!(activation_scale(4095.0, 4095), 1.0);
        assert_eq!(activation_scale(2.0, 4095), 2.0 / 4095.0);
        // A layer the calibration never drove, or a maximum that is not a usable step.
        assert_eq!(activation_scale(0.0, 4095), 1.0);
        assert_eq!(activation_scale(1e-40, 4095), 1.0); // subnormal step
        assert_eq!(activation_scale(f32::INFINITY, 4095), 1.0);
        assert_eq!(activation_scale(f32::NAN, 4095), 1.0);
    }

    fn empty() -> Dense {
        Dense {
            outputs: 0,
            inputs: 0,
            w: Vec::new(),
            b: Vec::new(),
        }
    }

    #[test]
    fn recentring_maps_non_negative_inputs_to_the_symmetric_range_and_keeps_the_function() {
        // Normalised input 0 = s0 / 2 + 1/2 is 0 and 2 on the calibration (never negative),
        // input 1 = s1 is -1 and 1. m = 2 (the largest magnitude), so input 0 becomes
        // 2 x0 - 2 = s0 - 1 (scale 1, offset -1) in [-2, 2]; input 1 is kept. The first layer
        // takes x0 = (x0' + 2) / 2: column 0 halved, b += w[o][0] (c = -2, b -= w c / 2).
        let norm = Normalisation {
            scale: [0.5, 1.0],
            offset: [0.5, 0.0],
        };
        let calibration = [[-1.0, -1.0], [3.0, 1.0]];
        let mut layers = Layers {
            hidden1: Dense {
                outputs: 2,
                inputs: 2,
                w: vec![1.0, 3.0, -2.0, 0.5],
                b: vec![0.5, 1.0],
            },
            hidden2: empty(),
            head: empty(),
            dueling: false,
        };
        let before = layers.hidden1.clone();
        let stored = recentre_inputs(&mut layers, &norm, &calibration);
        assert_eq!(stored.scale, [1.0, 1.0]);
        assert_eq!(stored.offset, [-1.0, 0.0]);
        assert_eq!(layers.hidden1.w, [0.5, 3.0, -1.0, 0.5]);
        assert_eq!(layers.hidden1.b, [1.5, -1.0]);
        // Same pre-activations on raw states in and out of the calibration: (1, 0.5) gives
        // x = (1, 0.5), 1 + 1.5 + 0.5 = 3 before; x' = (0, 0.5), 0 + 1.5 + 1.5 = 3 after.
        for s in [[1.0, 0.5], [-1.0, -1.0], [7.0, -3.0]] {
            let x = |n: &Normalisation<2>| n.apply(&s).map(f64::from);
            let want = before.apply(&x(&norm), false);
            assert!(close(
                &layers.hidden1.apply(&x(&stored), false),
                &want,
                1e-15
            ));
        }
        assert_eq!(before.apply(&[1.0, 0.5], false)[0], 3.0);
    }

    #[test]
    fn recentring_leaves_an_all_zero_calibration_and_overflowing_scales_alone() {
        let layer = Dense {
            outputs: 1,
            inputs: 2,
            w: vec![1.0, 2.0],
            b: vec![0.5],
        };
        let mut layers = Layers {
            hidden1: layer.clone(),
            hidden2: empty(),
            head: empty(),
            dueling: false,
        };
        let norm = Normalisation::<2>::IDENTITY;
        // m = 0: nothing to scale to.
        assert_eq!(recentre_inputs(&mut layers, &norm, &[[0.0, 0.0]]), norm);
        assert_eq!((&layers.hidden1.w, &layers.hidden1.b), (&layer.w, &layer.b));
        // 2 * f32::MAX overflows: that input keeps its normalisation (input 1 does not).
        let norm = Normalisation {
            scale: [f32::MAX, 1.0],
            offset: [0.0, 0.0],
        };
        let stored = recentre_inputs(&mut layers, &norm, &[[0.0, 1.0]]);
        assert_eq!(stored.scale, [f32::MAX, 2.0]);
        assert_eq!(stored.offset, [0.0, -1.0]);
        assert_eq!(layers.hidden1.w, [1.0, 1.0]);
        assert_eq!(layers.hidden1.b, [1.5]);
    }
}
