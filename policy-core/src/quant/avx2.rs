//! The AVX2 kernel (x86_64) for [`PackedLayer`]s: the same bits as
//! [`PackedLayer::accumulate_portable`] and [`PackedLayer::forward_relu_portable`], for the host's
//! evaluation, calibration and Python front, which run the integer network millions of times.
//!
//! `VPMADDWD` is `SMLAD` eight times over: it multiplies sixteen signed 16-bit pairs and adds
//! adjacent products into eight i32 lanes. Each 32 bytes of 12-bit weights (two groups of four
//! inputs, both rows of a pair) meet the activations of those two groups, each group's four codes
//! written twice (once per row) into a spread copy of the input made once per layer; 16 bytes of
//! int8 weights are first sign-extended to the same sixteen i16 (`VPMOVSXBW`), against a spread
//! copy in the stored `[w0 w2 w1 w3]` order. A group of four left over (`IN % 8 == 4`) takes one
//! 128-bit `PMADDWD`. Four row pairs are reduced together (`PHADDD`) into eight row sums; hidden
//! layers requantise them eight at a time (`VPMULDQ` of even and odd lanes, `+ 2^31`, the high
//! words, clamp to `[0, 4095]`, pack to i16), the head stores them.
//!
//! Bit-identical by construction, not by luck: every product of two i16 is exact in i32 and the
//! portable kernel's sums wrap, so both compute the same sum modulo 2^32 in whatever order; the
//! requantisation is the same 64-bit arithmetic as [`requantise`]. `tests/kernels.rs` checks it on
//! random layers, both widths and shapes whose sizes leave every remainder.
//!
//! Chosen at run time: with the `std` feature by `is_x86_feature_detected!("avx2")` (a cached
//! CPUID test), without it only when the crate is compiled with `target_feature = "avx2"`.
//! Unaligned loads throughout: any blob and input address works.
// One of the crate's two places with `unsafe` (the other is `dsp`; see lib.rs): the intrinsics'
// loads and stores take raw pointers, and calling a `#[target_feature(enable = "avx2")]` function
// needs the caller to vouch for the CPU. Every pointer comes from a slice or array of exactly the
// size read or written; each `unsafe` block says which.
#![allow(unsafe_code)]

use core::arch::x86_64::{
    __m128i, __m256i, _mm_add_epi32, _mm_cvtepi8_epi16, _mm_cvtsi128_si32, _mm_extract_epi32,
    _mm_hadd_epi32, _mm_loadl_epi64, _mm_loadu_si128, _mm_madd_epi16, _mm_set1_epi64x,
    _mm_setzero_si128, _mm_shuffle_epi8, _mm_storeu_si128, _mm_unpacklo_epi32, _mm_unpacklo_epi64,
    _mm256_add_epi32, _mm256_add_epi64, _mm256_blend_epi32, _mm256_castsi256_si128,
    _mm256_cvtepi8_epi16, _mm256_extracti128_si256, _mm256_loadu_si256, _mm256_madd_epi16,
    _mm256_max_epi32, _mm256_min_epi32, _mm256_mul_epi32, _mm256_packs_epi32,
    _mm256_permute4x64_epi64, _mm256_set_m128i, _mm256_set1_epi32, _mm256_set1_epi64x,
    _mm256_setzero_si256, _mm256_srli_epi64, _mm256_storeu_si256,
};

use super::{Codes, HIDDEN_CODE_MAX, I8_ORDER, PackedLayer, WeightWidth, pair_stride, requantise};

/// Whether this CPU runs the kernel: AVX2 detected at run time (feature `std`), or compiled in
/// (`-C target-feature=+avx2`, the only way to know without `std`).
pub fn available() -> bool {
    #[cfg(feature = "std")]
    {
        std::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(feature = "std"))]
    {
        cfg!(target_feature = "avx2")
    }
}

/// [`PackedLayer::accumulate_portable`] on AVX2; `None` if the CPU has no AVX2.
pub fn accumulate<const IN: usize, const OUT: usize>(
    layer: &PackedLayer<'_, IN, OUT>,
    x: &Codes<IN>,
) -> Option<[i32; OUT]> {
    if !available() {
        return None;
    }
    let mut out = [0; OUT];
    // SAFETY: the CPU has AVX2 (checked above).
    unsafe { accumulate_into(layer, x, &mut out) };
    Some(out)
}

/// [`PackedLayer::forward_relu_portable`] on AVX2; `None` if the CPU has no AVX2.
pub fn forward_relu<const IN: usize, const OUT: usize>(
    layer: &PackedLayer<'_, IN, OUT>,
    x: &Codes<IN>,
) -> Option<Codes<OUT>> {
    if !available() {
        return None;
    }
    let mut out = Codes([0; OUT]);
    // SAFETY: the CPU has AVX2 (checked above).
    unsafe { relu_into(layer, x, &mut out) };
    Some(out)
}

/// The three layers of a two-hidden-layer network (ReLU, ReLU, accumulate) on AVX2: the
/// accumulators of the last layer, or `None` if the CPU has no AVX2.
pub fn network<const A: usize, const B: usize, const C: usize, const D: usize>(
    layers: (
        &PackedLayer<'_, A, B>,
        &PackedLayer<'_, B, C>,
        &PackedLayer<'_, C, D>,
    ),
    x: &Codes<A>,
) -> Option<[i32; D]> {
    if !available() {
        return None;
    }
    // SAFETY: the CPU has AVX2 (checked above).
    Some(unsafe { network_avx2(layers, x) })
}

/// [`network`], the CPU known to have AVX2: one function, so the three layers inline into it.
#[target_feature(enable = "avx2")]
fn network_avx2<const A: usize, const B: usize, const C: usize, const D: usize>(
    (l1, l2, l3): (
        &PackedLayer<'_, A, B>,
        &PackedLayer<'_, B, C>,
        &PackedLayer<'_, C, D>,
    ),
    x: &Codes<A>,
) -> [i32; D] {
    let mut h1 = Codes([0; B]);
    relu_into(l1, x, &mut h1);
    let mut h2 = Codes([0; C]);
    relu_into(l2, &h1, &mut h2);
    let mut out = [0; D];
    accumulate_into(l3, &h2, &mut out);
    out
}

/// `bias + W x` for every output of `layer` into `out`, on the kernel of its width.
#[target_feature(enable = "avx2")]
#[inline]
fn accumulate_into<const IN: usize, const OUT: usize>(
    layer: &PackedLayer<'_, IN, OUT>,
    x: &Codes<IN>,
    out: &mut [i32; OUT],
) {
    match layer.width() {
        WeightWidth::I8 => {
            accumulate_layer::<IN, OUT, false>(layer.blob(), &spread::<IN, false>(x), out)
        }
        WeightWidth::I16 => {
            accumulate_layer::<IN, OUT, true>(layer.blob(), &spread::<IN, true>(x), out)
        }
    }
}

/// The requantised codes of every output of a ReLU `layer` into `out`, on the kernel of its
/// width.
#[target_feature(enable = "avx2")]
#[inline]
fn relu_into<const IN: usize, const OUT: usize>(
    layer: &PackedLayer<'_, IN, OUT>,
    x: &Codes<IN>,
    out: &mut Codes<OUT>,
) {
    match layer.width() {
        WeightWidth::I8 => relu_layer::<IN, OUT, false>(layer.blob(), &spread::<IN, false>(x), out),
        WeightWidth::I16 => relu_layer::<IN, OUT, true>(layer.blob(), &spread::<IN, true>(x), out),
    }
}

/// The width of a kernel instance: 12-bit codes as i16 (`WIDE`) or int8.
const fn width_of(wide: bool) -> WeightWidth {
    if wide {
        WeightWidth::I16
    } else {
        WeightWidth::I8
    }
}

/// A layer's input as the kernel reads it: for each group of four inputs its codes twice (one
/// copy per row of a pair), in the order the weights are stored (`[x0 x1 x2 x3]` for 12-bit
/// weights, `[x0 x2 x1 x3]` for int8), so `2 IN` codes: `IN` pairs, a shape stable Rust can write.
struct Spread<const IN: usize>([[i16; 2]; IN]);

impl<const IN: usize> Spread<IN> {
    fn codes(&self) -> &[i16] {
        self.0.as_flattened()
    }
}

/// The `PSHUFB` control that turns one group's four codes (8 bytes) into the eight of [`Spread`]
/// (the same 8 bytes in both halves of the register), in the order of `WIDE`'s weights.
const fn spread_control(wide: bool) -> i64 {
    let order = if wide { [0, 1, 2, 3] } else { I8_ORDER };
    let mut bytes = [0u8; 8];
    let mut j = 0;
    while j < 4 {
        bytes[2 * j] = 2 * order[j] as u8;
        bytes[2 * j + 1] = 2 * order[j] as u8 + 1;
        j += 1;
    }
    i64::from_le_bytes(bytes)
}

/// The [`Spread`] of `x` for weights of width `WIDE`: one 8-byte load, one `PSHUFB`, one 16-byte
/// store per group of four inputs.
#[target_feature(enable = "avx2")]
#[inline]
fn spread<const IN: usize, const WIDE: bool>(x: &Codes<IN>) -> Spread<IN> {
    let control = _mm_set1_epi64x(const { spread_control(WIDE) });
    let mut spread = Spread([[0; 2]; IN]);
    for (dst, xs) in spread
        .0
        .as_flattened_mut()
        .chunks_exact_mut(8)
        .zip(x.0.chunks_exact(4))
    {
        // SAFETY: `xs` is 4 i16 (one 8-byte load), `dst` 8 i16 (one 16-byte store); unaligned.
        unsafe {
            let codes = _mm_loadl_epi64(xs.as_ptr().cast());
            _mm_storeu_si128(dst.as_mut_ptr().cast(), _mm_shuffle_epi8(codes, control));
        }
    }
    spread
}

/// The sums of one row pair (`pair`: its [`pair_stride`] bytes) as `[r0, r0, r1, r1]` (each row
/// the sum of two lanes), the biases included.
#[target_feature(enable = "avx2")]
#[inline]
fn pair_sums<const IN: usize, const WIDE: bool>(pair: &[u8], x: &[i16]) -> __m128i {
    let Some((bias, rest)) = pair.split_first_chunk::<8>() else {
        return _mm_setzero_si128();
    };
    let weights = rest
        .get(..2 * IN * width_of(WIDE).bytes() as usize)
        .unwrap_or(&[]);
    let mut acc = _mm256_setzero_si256();
    let mut tail = _mm_setzero_si128();
    let xs = x.chunks_exact(16);
    let x_tail = xs.remainder();
    if WIDE {
        let ws = weights.chunks_exact(32);
        let w_tail = ws.remainder();
        for (w, x) in ws.zip(xs) {
            // SAFETY: `w` is 32 bytes, `x` 16 i16 (32 bytes); unaligned loads.
            let (w, x) = unsafe {
                (
                    _mm256_loadu_si256(w.as_ptr().cast()),
                    _mm256_loadu_si256(x.as_ptr().cast()),
                )
            };
            acc = _mm256_add_epi32(acc, _mm256_madd_epi16(w, x));
        }
        if w_tail.len() == 16 && x_tail.len() == 8 {
            // SAFETY: `w_tail` is 16 bytes, `x_tail` 8 i16 (16 bytes).
            let (w, x) = unsafe {
                (
                    _mm_loadu_si128(w_tail.as_ptr().cast()),
                    _mm_loadu_si128(x_tail.as_ptr().cast()),
                )
            };
            tail = _mm_madd_epi16(w, x);
        }
    } else {
        let ws = weights.chunks_exact(16);
        let w_tail = ws.remainder();
        for (w, x) in ws.zip(xs) {
            // SAFETY: `w` is 16 bytes, `x` 16 i16 (32 bytes); unaligned loads.
            let (w, x) = unsafe {
                (
                    _mm_loadu_si128(w.as_ptr().cast()),
                    _mm256_loadu_si256(x.as_ptr().cast()),
                )
            };
            acc = _mm256_add_epi32(acc, _mm256_madd_epi16(_mm256_cvtepi8_epi16(w), x));
        }
        if w_tail.len() == 8 && x_tail.len() == 8 {
            // SAFETY: `w_tail` is 8 bytes (one 64-bit load), `x_tail` 8 i16 (16 bytes).
            let (w, x) = unsafe {
                (
                    _mm_loadl_epi64(w_tail.as_ptr().cast()),
                    _mm_loadu_si128(x_tail.as_ptr().cast()),
                )
            };
            tail = _mm_madd_epi16(_mm_cvtepi8_epi16(w), x);
        }
    }
    // SAFETY: `bias` is 8 bytes; one 64-bit load.
    let bias = unsafe { _mm_loadl_epi64(bias.as_ptr().cast()) };
    // [b0 b1 0 0] -> [b0 0 b1 0]: one bias per row.
    let bias = _mm_unpacklo_epi32(bias, _mm_setzero_si128());
    let halves = _mm_add_epi32(
        _mm256_castsi256_si128(acc),
        _mm256_extracti128_si256::<1>(acc),
    );
    _mm_add_epi32(_mm_add_epi32(halves, tail), bias)
}

/// The eight row sums of four row pairs (`block`: their `4 * pair_stride` bytes), in row order.
#[target_feature(enable = "avx2")]
#[inline]
fn block_sums<const IN: usize, const WIDE: bool>(block: &[u8], x: &[i16]) -> __m256i {
    let mut pairs = block.chunks_exact(pair_stride(IN, width_of(WIDE)));
    let mut next = || pair_sums::<IN, WIDE>(pairs.next().unwrap_or(&[]), x);
    let (a, b, c, d) = (next(), next(), next(), next());
    // [a0+a1, a2+a3, b0+b1, b2+b3]: rows 0-3, then rows 4-7.
    _mm256_set_m128i(_mm_hadd_epi32(c, d), _mm_hadd_epi32(a, b))
}

/// The two row sums of one row pair.
#[target_feature(enable = "avx2")]
#[inline]
fn two_sums<const IN: usize, const WIDE: bool>(pair: &[u8], x: &[i16]) -> [i32; 2] {
    let s = _mm_hadd_epi32(pair_sums::<IN, WIDE>(pair, x), _mm_setzero_si128());
    [_mm_cvtsi128_si32(s), _mm_extract_epi32::<1>(s)]
}

/// `bias + W x` for every output of a packed `blob` into `out`.
#[target_feature(enable = "avx2")]
#[inline]
fn accumulate_layer<const IN: usize, const OUT: usize, const WIDE: bool>(
    blob: &[u8],
    x: &Spread<IN>,
    out: &mut [i32; OUT],
) {
    let (stride, x) = (pair_stride(IN, width_of(WIDE)), x.codes());
    let blocks = blob.chunks_exact(4 * stride);
    let rest = blocks.remainder();
    let mut outs = out.chunks_exact_mut(8);
    for (block, dst) in blocks.zip(&mut outs) {
        let sums = block_sums::<IN, WIDE>(block, x);
        // SAFETY: `dst` is 8 i32 (32 bytes); unaligned store.
        unsafe { _mm256_storeu_si256(dst.as_mut_ptr().cast(), sums) };
    }
    for (pair, dst) in rest
        .chunks_exact(stride)
        .zip(outs.into_remainder().chunks_exact_mut(2))
    {
        dst.copy_from_slice(&two_sums::<IN, WIDE>(pair, x));
    }
}

/// The requantisation multipliers of the eight rows of `block` (each pair's last 8 bytes).
#[target_feature(enable = "avx2")]
#[inline]
fn block_multipliers(block: &[u8], stride: usize) -> __m256i {
    let mut pairs = block.chunks_exact(stride);
    let mut next = || match pairs.next().and_then(<[u8]>::last_chunk::<8>) {
        // SAFETY: `post` is 8 bytes; one 64-bit load.
        Some(post) => unsafe { _mm_loadl_epi64(post.as_ptr().cast()) },
        None => _mm_setzero_si128(),
    };
    let (a, b, c, d) = (next(), next(), next(), next());
    // [a0 a1 b0 b1], [c0 c1 d0 d1] (64-bit unpack of the low halves).
    _mm256_set_m128i(_mm_unpacklo_epi64(c, d), _mm_unpacklo_epi64(a, b))
}

/// [`requantise`] of eight accumulators with their multipliers, packed into eight i16.
#[target_feature(enable = "avx2")]
#[inline]
fn requantise8(acc: __m256i, m: __m256i) -> __m128i {
    let half = _mm256_set1_epi64x(1 << 31);
    // Signed 32 x 32 -> 64 products of the even lanes, then of the odd ones (shifted down).
    let even = _mm256_add_epi64(_mm256_mul_epi32(acc, m), half);
    let odd = _mm256_add_epi64(
        _mm256_mul_epi32(_mm256_srli_epi64::<32>(acc), _mm256_srli_epi64::<32>(m)),
        half,
    );
    // The high words, `(acc * m + 2^31) >> 32`: they fit in i32 (|acc * m| <= 2^62), so the low
    // 32 bits of the arithmetic shift are the whole value. Even lanes shifted down, odd in place.
    let q = _mm256_blend_epi32::<0b1010_1010>(_mm256_srli_epi64::<32>(even), odd);
    let q = _mm256_min_epi32(
        _mm256_max_epi32(q, _mm256_setzero_si256()),
        _mm256_set1_epi32(HIDDEN_CODE_MAX),
    );
    // Saturating packs are exact on [0, 4095]; per 128-bit lane [q0-3 q0-3 | q4-7 q4-7].
    let packed = _mm256_packs_epi32(q, q);
    _mm256_castsi256_si128(_mm256_permute4x64_epi64::<0b1000>(packed))
}

/// The requantised codes of every output of a packed ReLU `blob` into `out`.
#[target_feature(enable = "avx2")]
#[inline]
fn relu_layer<const IN: usize, const OUT: usize, const WIDE: bool>(
    blob: &[u8],
    x: &Spread<IN>,
    out: &mut Codes<OUT>,
) {
    let (stride, x) = (pair_stride(IN, width_of(WIDE)), x.codes());
    let blocks = blob.chunks_exact(4 * stride);
    let rest = blocks.remainder();
    let mut outs = out.0.chunks_exact_mut(8);
    for (block, dst) in blocks.zip(&mut outs) {
        let codes = requantise8(
            block_sums::<IN, WIDE>(block, x),
            block_multipliers(block, stride),
        );
        // SAFETY: `dst` is 8 i16 (16 bytes); unaligned store.
        unsafe { _mm_storeu_si128(dst.as_mut_ptr().cast(), codes) };
    }
    for (pair, dst) in rest
        .chunks_exact(stride)
        .zip(outs.into_remainder().chunks_exact_mut(2))
    {
        let sums = two_sums::<IN, WIDE>(pair, x);
        let post = pair.last_chunk::<8>().copied().unwrap_or([0; 8]);
        for ((d, acc), m) in dst.iter_mut().zip(sums).zip(post.chunks_exact(4)) {
            *d = requantise(acc, i32::from_le_bytes([m[0], m[1], m[2], m[3]]));
        }
    }
}
