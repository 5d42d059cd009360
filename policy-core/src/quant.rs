//! The int8 arithmetic of the on-robot network: int8 weights with one f32 scale per output channel,
//! i32 accumulators, int8 activations with one calibrated f32 scale per layer.
//!
//! # Number formats
//! - Weights: `w = scale[o] * q`, `q` in [-127, 127] (symmetric, per output channel `o`).
//! - Network input (the normalised state): `x = s_in * q`, `q` in [-127, 127] (symmetric).
//! - Hidden activations (after ReLU): `h = s_h * (q + 128)`, `q` in [-128, 127]: the zero point
//!   is -128, so the 256 codes cover [0, 255 s_h] and ReLU is the clamp at code -128.
//! - Biases: i32 in accumulator units (`scale[o] * s_in`), with the input's zero point folded in by
//!   the quantiser (`bias = round(b / (scale[o] s_in)) + 128 * sum_i q[o][i]` for hidden inputs),
//!   so every layer is the same kernel: `acc[o] = bias[o] + sum_i q[o][i] * x[i]` ([`dot_i8`]).
//! - Requantisation between layers: `q_out = clamp(round(acc * scale[o] * s_in / s_out), 0, 255) - 128`,
//!   in f32 (the Cortex-M7 has a single-precision FPU); the head's outputs are dequantised,
//!   `acc * scale[o] * s_in`.
//!
//! Rounding is half away from zero everywhere (`libm::roundf`, `f32::round` on the host).
//! The bounds checked when a model is loaded ([`BIAS_LIMIT`], [`SCALE_PRODUCT_MAX`]) make every
//! accumulator fit an i32 and every f32 stay finite, so no input can overflow.

/// Zero point of the hidden (post-ReLU) activations: code -128 is 0.0.
pub const HIDDEN_ZERO_POINT: i32 = -128;
/// Largest magnitude of an input activation or weight code (symmetric range).
pub const Q_MAX: i32 = 127;
/// Largest magnitude of a bias in a model file: with at most 128 products of magnitude at most
/// 2^14 (two i8 codes) added, an accumulator stays below 2^31.
pub const BIAS_LIMIT: i32 = 1 << 30;
/// Largest `weight scale * input activation scale` in a model file: keeps every dequantised value
/// (at most 2^31 times this) and their sums finite in f32.
pub const SCALE_PRODUCT_MAX: f32 = 1e20;

/// Portable int8 dot product: `sum_i weights[i] * x[i]` in i32, `weights` being two's-complement
/// i8 bytes as stored in the model file. A Cortex-M DSP (SMLAD) kernel must match it bit for bit.
pub fn dot_i8<const N: usize>(weights: &[u8; N], x: &[i8; N]) -> i32 {
    // 2^16 products of magnitude at most 2^14 cannot overflow an i32.
    const { assert!(N <= 1 << 16) };
    weights
        .iter()
        .zip(x)
        .map(|(&w, &x)| i32::from(w as i8) * i32::from(x))
        .sum()
}

/// Rounds half away from zero; NaN becomes 0.
fn round(v: f32) -> f32 {
    let r = libm::roundf(v);
    if r.is_nan() { 0.0 } else { r }
}

/// Quantises one normalised input value: `clamp(round(x / s_in), -127, 127)`, given `1 / s_in`.
/// NaN becomes 0, infinities saturate.
pub fn quantise_input(x: f32, inv_scale: f32) -> i8 {
    round(x * inv_scale).clamp(-(Q_MAX as f32), Q_MAX as f32) as i8
}

/// ReLU and requantisation of one accumulator to a hidden activation code:
/// `clamp(round(acc * multiplier), 0, 255) - 128`, `multiplier = scale[o] * s_in / s_out`.
pub fn requantise_relu(acc: i32, multiplier: f32) -> i8 {
    let code = round(acc as f32 * multiplier).clamp(0.0, 255.0) as i32;
    (code + HIDDEN_ZERO_POINT) as i8
}

/// One validated int8 dense layer borrowed from a model file: sizes in the type, so nothing is
/// indexed at run time with a length read from the file.
#[derive(Clone, Copy, Debug)]
pub(crate) struct QuantLayer<'a, const IN: usize, const OUT: usize> {
    /// Weight codes, `(OUT, IN)`, i8 bytes.
    pub weights: &'a [[u8; IN]; OUT],
    /// Per-output-channel weight scales, f32 little-endian.
    pub scales: &'a [[u8; 4]; OUT],
    /// Biases in accumulator units, i32 little-endian.
    pub bias: &'a [[u8; 4]; OUT],
}

impl<const IN: usize, const OUT: usize> QuantLayer<'_, IN, OUT> {
    /// Weight scale of output channel `o`.
    pub fn scale(&self, o: usize) -> f32 {
        self.scales.get(o).map_or(0.0, |b| f32::from_le_bytes(*b))
    }

    /// `bias + W x` in i32.
    pub fn accumulate(&self, x: &[i8; IN]) -> [i32; OUT] {
        core::array::from_fn(|o| {
            dot_i8(&self.weights[o], x).saturating_add(i32::from_le_bytes(self.bias[o]))
        })
    }

    /// Layer output through ReLU, requantised from input scale `s_in` to output scale `s_out`.
    pub fn forward_relu(&self, x: &[i8; IN], s_in: f32, s_out: f32) -> [i8; OUT] {
        let ratio = s_in / s_out;
        let acc = self.accumulate(x);
        core::array::from_fn(|o| requantise_relu(acc[o], self.scale(o) * ratio))
    }

    /// Layer output dequantised to f32 (no activation): the head.
    pub fn forward_linear(&self, x: &[i8; IN], s_in: f32) -> [f32; OUT] {
        let acc = self.accumulate(x);
        core::array::from_fn(|o| acc[o] as f32 * (self.scale(o) * s_in))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dot_reads_bytes_as_twos_complement() {
        let w = [0x01, 0xFF, 0x80, 0x7F];
        let x = [3, 5, -1, 2];
        assert_eq!(dot_i8(&w, &x), 3 - 5 + 128 + 254);
        let w = [0x80u8; 128];
        let x = [-128i8; 128];
        assert_eq!(dot_i8(&w, &x), 128 * 128 * 128);
    }

    #[test]
    fn input_quantisation_rounds_and_saturates() {
        assert_eq!(quantise_input(0.5, 10.0), 5);
        assert_eq!(quantise_input(0.25, 10.0), 3); // 2.5 -> 3, half away from zero
        assert_eq!(quantise_input(-0.25, 10.0), -3);
        assert_eq!(quantise_input(100.0, 10.0), 127);
        assert_eq!(quantise_input(-100.0, 10.0), -127);
        assert_eq!(quantise_input(f32::NAN, 10.0), 0);
        assert_eq!(quantise_input(f32::NEG_INFINITY, 10.0), -127);
    }

    #[test]
    fn requantisation_is_relu_with_zero_point() {
        assert_eq!(requantise_relu(-1000, 0.1), -128);
        assert_eq!(requantise_relu(0, 0.1), -128);
        assert_eq!(requantise_relu(15, 0.1), -128 + 2); // 1.5 -> 2
        assert_eq!(requantise_relu(2550, 0.1), 127);
        assert_eq!(requantise_relu(i32::MAX, 1.0), 127);
        assert_eq!(requantise_relu(100, f32::NAN), -128);
    }

    #[test]
    fn layer_uses_bias_scales_and_folded_zero_point() {
        // h = s_h (q + 128): with codes -128 (0.0) and -127 (1 * s_h) and weights [2, -1],
        // the quantiser folds 128 * (2 - 1) into the bias.
        let weights = [[2u8, (-1i8) as u8]];
        let scales = [0.5f32.to_le_bytes()];
        let bias = [(10i32 + 128).to_le_bytes()];
        let layer = QuantLayer::<2, 1> {
            weights: &weights,
            scales: &scales,
            bias: &bias,
        };
        let x = [-127i8, -128];
        // acc = 138 + 2 * -127 + -1 * -128 = 12 = 10 + 2 * 1 + -1 * 0.
        assert_eq!(layer.accumulate(&x), [12]);
        assert_eq!(layer.forward_linear(&x, 0.25), [12.0 * 0.5 * 0.25]);
        // To an output scale of 0.5: 1.5 / 0.5 = 3 -> code 3 - 128.
        assert_eq!(layer.forward_relu(&x, 0.25, 0.5), [-125]);
    }
}
