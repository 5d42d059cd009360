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

/// `W x` for a whole layer, `out[o] = dot_i8(&weights[o], x)`: the kernel every layer runs.
/// On ARMv7E-M (Cortex-M4/M7; `cfg(policy_core_dsp)`, see build.rs) it is `dsp::matvec_i8_map`,
/// two `SMLAD`s per four weights, unless feature `portable-kernel` is on; elsewhere
/// [`matvec_i8_portable_map`]. Both give the same bits (the firmware checks it on the Cortex-M7).
pub fn matvec_i8<const IN: usize, const OUT: usize>(
    weights: &[[u8; IN]; OUT],
    x: &[i8; IN],
) -> [i32; OUT] {
    matvec_i8_map(weights, x, |_, acc| acc)
}

/// [`matvec_i8`] with each output passed through `f(o, acc)` as it is computed (in order
/// `o = 0, 1, ..`): layers fuse bias and requantisation into the kernel's loop this way.
pub fn matvec_i8_map<const IN: usize, const OUT: usize, T>(
    weights: &[[u8; IN]; OUT],
    x: &[i8; IN],
    f: impl FnMut(usize, i32) -> T,
) -> [T; OUT] {
    #[cfg(all(policy_core_dsp, not(feature = "portable-kernel")))]
    {
        dsp::matvec_i8_map(weights, x, f)
    }
    #[cfg(not(all(policy_core_dsp, not(feature = "portable-kernel"))))]
    {
        matvec_i8_portable_map(weights, x, f)
    }
}

/// The reference [`matvec_i8`]: [`dot_i8`] row by row.
pub fn matvec_i8_portable<const IN: usize, const OUT: usize>(
    weights: &[[u8; IN]; OUT],
    x: &[i8; IN],
) -> [i32; OUT] {
    matvec_i8_portable_map(weights, x, |_, acc| acc)
}

/// The reference [`matvec_i8_map`].
pub fn matvec_i8_portable_map<const IN: usize, const OUT: usize, T>(
    weights: &[[u8; IN]; OUT],
    x: &[i8; IN],
    mut f: impl FnMut(usize, i32) -> T,
) -> [T; OUT] {
    core::array::from_fn(|o| f(o, dot_i8(&weights[o], x)))
}

/// The SMLAD kernel (Arm DSP extension: Cortex-M4, M7).
///
/// `SMLAD acc, a, b` adds the products of the two signed 16-bit halves of `a` and `b` to `acc`
/// (`acc + a.lo*b.lo + a.hi*b.hi`). A word of four weight bytes `[w0 w1 w2 w3]` unpacks in two
/// instructions: `SXTB16 w` gives the halves `[w0, w2]`, `SXTB16 w, ROR #8` gives `[w1, w3]`. So
/// the input is unpacked once per layer into `Unpacked` words `[x0, x2]`, `[x1, x3]` per group of
/// four, and each group of four weights costs one load, two `SXTB16` and two `SMLAD`. Two rows run
/// together so that each `LDM` of four input words serves 16 multiply-adds: 21 instructions per 16
/// (1.31 per multiply-add, against about 3 for the plain loop).
///
/// Weight rows are read with `LDR`, which the Cortex-M7 allows unaligned (model files place
/// tensors at any byte offset; `LDRD`/`LDM` would fault there). Products of two int8 codes are at
/// most 2^14 in magnitude, so with at most [`dsp::MAX_INPUTS`] inputs no `SMLAD` overflows and the
/// sum is exactly [`dot_i8`]'s.
#[cfg(policy_core_dsp)]
// The one place with `unsafe` in the crate: the kernel is inline assembly (`SMLAD` and `SXTB16`
// have no stable intrinsics). Each block states what it reads and writes.
#[allow(unsafe_code)]
pub mod dsp {
    use core::mem::MaybeUninit;

    /// Largest layer input the kernel takes (the network's widest layer input is 128); wider
    /// layers use the portable kernel.
    pub const MAX_INPUTS: usize = 128;

    /// An input vector unpacked for `SMLAD`: for each group of four inputs `x0..x3`, the word
    /// `[x0, x2]` then `[x1, x3]`, each half sign-extended to 16 bits, low half first; only the
    /// first `IN / 4 * 2` words are written. Word-aligned (the kernel loads it with `LDM`).
    struct Unpacked {
        words: [MaybeUninit<u32>; MAX_INPUTS / 2],
    }

    impl Unpacked {
        /// Unpacks the first `IN - IN % 4` inputs: per group, `LDR`, `SXTB16`, `SXTB16 ROR 8`,
        /// `STRD`. `None` if `IN` is over [`MAX_INPUTS`].
        fn new<const IN: usize>(x: &[i8; IN]) -> Option<Self> {
            if IN > MAX_INPUTS {
                return None;
            }
            let mut words = [MaybeUninit::<u32>::uninit(); MAX_INPUTS / 2];
            // SAFETY: reads the first IN / 4 * 4 bytes of `x` with `LDR` (unaligned is allowed on
            // the M7), writes the first IN / 4 * 2 <= MAX_INPUTS / 2 words of `words` (aligned)
            // with `STRD`; no stack, no flags.
            unsafe {
                core::arch::asm!(
                    ".rept {n4}",
                    "ldr {w}, [{px}], #4",
                    "sxtb16 {even}, {w}",
                    "sxtb16 {w}, {w}, ror #8",
                    "strd {even}, {w}, [{out}], #8",
                    ".endr",
                    n4 = const IN / 4,
                    px = inout(reg) x.as_ptr() => _,
                    out = inout(reg) words.as_mut_ptr() => _,
                    w = out(reg) _,
                    even = out(reg) _,
                    options(nostack, preserves_flags),
                );
            }
            Some(Self { words })
        }

        fn as_ptr(&self) -> *const u32 {
            self.words.as_ptr().cast()
        }
    }

    /// `W x` with `SMLAD`; bit-identical to [`super::matvec_i8_portable`].
    pub fn matvec_i8<const IN: usize, const OUT: usize>(
        weights: &[[u8; IN]; OUT],
        x: &[i8; IN],
    ) -> [i32; OUT] {
        matvec_i8_map(weights, x, |_, acc| acc)
    }

    /// [`super::matvec_i8_map`] with `SMLAD`; bit-identical to
    /// [`super::matvec_i8_portable_map`].
    pub fn matvec_i8_map<const IN: usize, const OUT: usize, T>(
        weights: &[[u8; IN]; OUT],
        x: &[i8; IN],
        mut f: impl FnMut(usize, i32) -> T,
    ) -> [T; OUT] {
        let Some(unpacked) = Unpacked::new(x) else {
            return super::matvec_i8_portable_map(weights, x, f);
        };
        let body = IN - IN % 4;
        // The last IN % 4 inputs of every row, portably (none in this network's layers).
        let tail = |row: &[u8; IN]| -> i32 {
            let w: &[u8] = row.get(body..).unwrap_or(&[]);
            let x: &[i8] = x.get(body..).unwrap_or(&[]);
            w.iter()
                .zip(x)
                .map(|(&w, &x)| i32::from(w as i8) * i32::from(x))
                .sum()
        };
        // All row pairs in one assembly loop, then the odd last row (the heads: 1 and 5 rows).
        let mut acc = [MaybeUninit::<i32>::uninit(); OUT];
        let pairs = OUT / 2;
        if pairs > 0 {
            rows_pairs::<IN>(
                weights.as_ptr().cast(),
                pairs,
                &unpacked,
                acc.as_mut_ptr().cast(),
            );
        }
        if OUT % 2 == 1
            && let (Some(row), Some(slot)) = (weights.last(), acc.last_mut())
        {
            slot.write(row_single::<IN>(row, &unpacked));
        }
        core::array::from_fn(|o| {
            // SAFETY: `rows_pairs` wrote acc[0 .. 2 * pairs], and an odd OUT's last entry was
            // written just above: every entry is initialised.
            let a = unsafe { acc[o].assume_init() };
            f(o, a + weights.get(o).map_or(0, tail))
        })
    }

    /// For each of `pairs` row pairs starting at `rows` (rows of IN bytes, contiguous), writes
    /// the two rows' dot products with `x` (first `IN - IN % 4` inputs) to `out[2p]`,
    /// `out[2p + 1]`. Per pair: the repetitions below plus 6 instructions of loop.
    fn rows_pairs<const IN: usize>(rows: *const u8, pairs: usize, x: &Unpacked, out: *mut i32) {
        // SAFETY: the caller passes `rows` = a `[[u8; IN]; OUT]` with `pairs = OUT / 2 >= 1`,
        // so the 2 * pairs rows read are in it; `out` = an OUT-entry i32 buffer, of which the
        // first 2 * pairs are written (`STRD`, aligned). The rows are read with `LDR` (unaligned
        // is allowed on the M7; `LDRD`/`LDM` would fault, and model files place tensors at any
        // byte offset); the first `IN / 4 * 2` words of `x`, all written by `Unpacked::new`,
        // with `LDM` (aligned), `px` moving back to the start of `x` after each pair. Only
        // register operands and `out` are written; no stack. (SMLAD sets the Q flag on
        // overflow, which the bounds in the module docs rule out; the block is still not
        // `preserves_flags`.)
        unsafe {
            core::arch::asm!(
                "2:",
                "movs {a0}, #0",
                "movs {a1}, #0",
                // 8 inputs x 2 rows per repetition: 21 instructions, 16 multiply-adds.
                ".rept {n8}",
                "ldm {px}!, {{r0, r1, r2, r3}}",
                "ldr {w}, [{pw}, #{in0}]",
                "sxtb16 {t}, {w}",
                "smlad {a1}, {t}, r0, {a1}",
                "sxtb16 {w}, {w}, ror #8",
                "smlad {a1}, {w}, r1, {a1}",
                "ldr {w}, [{pw}, #{in4}]",
                "sxtb16 {t}, {w}",
                "smlad {a1}, {t}, r2, {a1}",
                "sxtb16 {w}, {w}, ror #8",
                "smlad {a1}, {w}, r3, {a1}",
                "ldr {w}, [{pw}, #4]",
                "sxtb16 {t}, {w}",
                "smlad {a0}, {t}, r2, {a0}",
                "sxtb16 {w}, {w}, ror #8",
                "smlad {a0}, {w}, r3, {a0}",
                "ldr {w}, [{pw}], #8",
                "sxtb16 {t}, {w}",
                "smlad {a0}, {t}, r0, {a0}",
                "sxtb16 {w}, {w}, ror #8",
                "smlad {a0}, {w}, r1, {a0}",
                ".endr",
                // The remaining group of 4 inputs, if any.
                ".rept {n4}",
                "ldm {px}!, {{r0, r1}}",
                "ldr {w}, [{pw}, #{in0}]",
                "sxtb16 {t}, {w}",
                "smlad {a1}, {t}, r0, {a1}",
                "sxtb16 {w}, {w}, ror #8",
                "smlad {a1}, {w}, r1, {a1}",
                "ldr {w}, [{pw}], #4",
                "sxtb16 {t}, {w}",
                "smlad {a0}, {t}, r0, {a0}",
                "sxtb16 {w}, {w}, ror #8",
                "smlad {a0}, {w}, r1, {a0}",
                ".endr",
                "strd {a0}, {a1}, [{out}], #8",
                // Next pair: past row 1 (and the tail bytes), back to the first input word.
                "add {pw}, {pw}, #{next}",
                "sub {px}, {px}, #{xbytes}",
                "subs {n}, {n}, #1",
                "bne 2b",
                n8 = const IN / 8,
                n4 = const (IN % 8) / 4,
                in0 = const IN,
                in4 = const IN + 4,
                next = const 2 * IN - IN / 4 * 4,
                xbytes = const IN / 4 * 8,
                px = inout(reg) x.as_ptr() => _,
                pw = inout(reg) rows => _,
                out = inout(reg) out => _,
                n = inout(reg) pairs => _,
                a0 = out(reg) _,
                a1 = out(reg) _,
                w = out(reg) _,
                t = out(reg) _,
                out("r0") _,
                out("r1") _,
                out("r2") _,
                out("r3") _,
                options(nostack),
            );
        }
    }

    /// `row . x` over the first `IN - IN % 4` inputs: 11 instructions per 8 multiply-adds.
    fn row_single<const IN: usize>(row: &[u8; IN], x: &Unpacked) -> i32 {
        let mut a0 = 0i32;
        // SAFETY: as in `rows_pairs`, for one row; writes only its registers.
        unsafe {
            core::arch::asm!(
                ".rept {n8}",
                "ldm {px}!, {{r0, r1, r2, r3}}",
                "ldr {w}, [{pw}, #4]",
                "sxtb16 {t}, {w}",
                "smlad {a0}, {t}, r2, {a0}",
                "sxtb16 {w}, {w}, ror #8",
                "smlad {a0}, {w}, r3, {a0}",
                "ldr {w}, [{pw}], #8",
                "sxtb16 {t}, {w}",
                "smlad {a0}, {t}, r0, {a0}",
                "sxtb16 {w}, {w}, ror #8",
                "smlad {a0}, {w}, r1, {a0}",
                ".endr",
                ".rept {n4}",
                "ldm {px}!, {{r0, r1}}",
                "ldr {w}, [{pw}], #4",
                "sxtb16 {t}, {w}",
                "smlad {a0}, {t}, r0, {a0}",
                "sxtb16 {w}, {w}, ror #8",
                "smlad {a0}, {w}, r1, {a0}",
                ".endr",
                n8 = const IN / 8,
                n4 = const (IN % 8) / 4,
                px = inout(reg) x.as_ptr() => _,
                pw = inout(reg) row.as_ptr() => _,
                a0 = inout(reg) a0,
                w = out(reg) _,
                t = out(reg) _,
                out("r0") _,
                out("r1") _,
                out("r2") _,
                out("r3") _,
                options(nostack, readonly),
            );
        }
        a0
    }
}

/// `t = trunc(2 v)` in i32 (saturating; NaN gives 0). Doubling is exact, and for `v >= 0`,
/// `round(v) = floor(v + 1/2) = floor((floor(2 v) + 1) / 2) = t - floor(t / 2)`; negative values
/// mirror it. So rounding half away from zero costs one float add and one conversion, not
/// `roundf`'s bit manipulation, and matches `libm::roundf` wherever the result is below 2^30 in
/// magnitude (the callers clamp to 8 bits; tests compare the two).
fn doubled_trunc(v: f32) -> i32 {
    (v * 2.0) as i32
}

/// Quantises one normalised input value: `clamp(round(x / s_in), -127, 127)`, given `1 / s_in`.
/// NaN becomes 0, infinities saturate.
pub fn quantise_input(x: f32, inv_scale: f32) -> i8 {
    let t = doubled_trunc(x * inv_scale).clamp(-1024, 1024);
    // `/ 2` rounds toward zero, so adding the sign first rounds the half away from zero.
    ((t + ((t >> 31) | 1)) / 2).clamp(-Q_MAX, Q_MAX) as i8
}

/// ReLU and requantisation of one accumulator to a hidden activation code:
/// `clamp(round(acc * multiplier), 0, 255) - 128`, `multiplier = scale[o] * s_in / s_out`.
pub fn requantise_relu(acc: i32, multiplier: f32) -> i8 {
    let t = doubled_trunc(acc as f32 * multiplier);
    // `t - (t >> 1)` is `round` for t >= 0; anything negative clamps to 0 either way.
    ((t - (t >> 1)).clamp(0, 255) + HIDDEN_ZERO_POINT) as i8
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

    /// Bias of output channel `o` (accumulator units).
    fn bias(&self, o: usize) -> i32 {
        self.bias.get(o).map_or(0, |b| i32::from_le_bytes(*b))
    }

    /// `bias + W x` in i32 (for tests; the forward passes fuse it into the kernel's output pass).
    /// Cannot overflow for a validated layer (|bias| <= [`BIAS_LIMIT`], |W x| <= 2^21); wraps if
    /// it did, as the forward passes do.
    #[cfg(test)]
    pub fn accumulate(&self, x: &[i8; IN]) -> [i32; OUT] {
        matvec_i8_map(self.weights, x, |o, wx| wx.wrapping_add(self.bias(o)))
    }

    /// Layer output through ReLU, requantised from input scale `s_in` to output scale `s_out`.
    pub fn forward_relu(&self, x: &[i8; IN], s_in: f32, s_out: f32) -> [i8; OUT] {
        let ratio = s_in / s_out;
        matvec_i8_map(self.weights, x, |o, wx| {
            requantise_relu(wx.wrapping_add(self.bias(o)), self.scale(o) * ratio)
        })
    }

    /// Layer output dequantised to f32 (no activation): the head.
    pub fn forward_linear(&self, x: &[i8; IN], s_in: f32) -> [f32; OUT] {
        matvec_i8_map(self.weights, x, |o, wx| {
            wx.wrapping_add(self.bias(o)) as f32 * (self.scale(o) * s_in)
        })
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

    /// The formulas as first written (libm's `roundf`), which the fast paths must match.
    fn round_reference(v: f32) -> f32 {
        let r = libm::roundf(v);
        if r.is_nan() { 0.0 } else { r }
    }

    #[test]
    fn fast_rounding_matches_roundf_around_every_half_integer() {
        // Every f32 within 64 ulps of each k + 1/2 and k for |k| <= 300 (the clamps' range and
        // past it), plus special values: the places where a rounding shortcut goes wrong.
        let mut checked = 0;
        for k in -300..=300 {
            for centre in [k as f32 + 0.5, k as f32] {
                let bits = centre.to_bits();
                for d in 0..=64u32 {
                    for b in [bits.wrapping_add(d), bits.wrapping_sub(d)] {
                        let v = f32::from_bits(b);
                        let want_in = round_reference(v).clamp(-127.0, 127.0) as i8;
                        assert_eq!(quantise_input(v, 1.0), want_in, "input {v:e}");
                        let want_h = (round_reference(v).clamp(0.0, 255.0) as i32 - 128) as i8;
                        assert_eq!(requantise_relu(1, v), want_h, "hidden {v:e}");
                        checked += 1;
                    }
                }
            }
        }
        for v in [
            0.0,
            -0.0,
            0.49999997,
            -0.49999997,
            0.5,
            -0.5,
            1e-45,
            -1e-45,
            254.49998,
            254.5,
            1e30,
            -1e30,
            f32::MAX,
            f32::MIN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::NAN,
            2_147_483_600.0,
            -2_147_483_600.0,
        ] {
            let want = round_reference(v).clamp(-127.0, 127.0) as i8;
            assert_eq!(quantise_input(v, 1.0), want, "{v:e}");
            let want = (round_reference(v).clamp(0.0, 255.0) as i32 - 128) as i8;
            assert_eq!(requantise_relu(1, v), want, "{v:e}");
        }
        assert!(checked > 150_000);
    }

    #[test]
    fn fast_rounding_matches_roundf_on_random_values() {
        // xorshift over all bit patterns: every exponent, both signs, NaNs included.
        let mut x = 0x1234_5678u32;
        for _ in 0..1_000_000 {
            x ^= x << 13;
            x ^= x >> 17;
            x ^= x << 5;
            let v = f32::from_bits(x);
            assert_eq!(
                quantise_input(v, 1.0),
                round_reference(v).clamp(-127.0, 127.0) as i8,
                "{v:e}"
            );
            assert_eq!(
                requantise_relu(1, v),
                (round_reference(v).clamp(0.0, 255.0) as i32 - 128) as i8,
                "{v:e}"
            );
            // Products as `Model::infer` forms them.
            let acc = x as i32 >> (x % 24);
            let m = f32::from_bits(0x3000_0000 | (x & 0x0FFF_FFFF));
            assert_eq!(
                requantise_relu(acc, m),
                (round_reference(acc as f32 * m).clamp(0.0, 255.0) as i32 - 128) as i8
            );
        }
    }

    #[test]
    fn matvec_matches_dot_row_by_row() {
        let w: [[u8; 5]; 3] = [[1, 0xFF, 0x80, 0x7F, 2], [0x80; 5], [0; 5]];
        let x = [3i8, -128, -1, 127, 5];
        let want: [i32; 3] = core::array::from_fn(|o| dot_i8(&w[o], &x));
        assert_eq!(matvec_i8(&w, &x), want);
        assert_eq!(matvec_i8_portable(&w, &x), want);
        assert_eq!(want[1], -128 * (3 - 128 - 1 + 127 + 5));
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
