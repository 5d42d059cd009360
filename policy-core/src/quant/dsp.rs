//! The `SMLAD` kernels (Arm DSP extension: Cortex-M4, M7) for [`PackedLayer`]s.
//!
//! `SMLAD acc, a, b` adds the products of the two signed 16-bit halves of `a` and `b` to `acc`.
//! Activations are i16 pairs in memory already; 12-bit weights too (one `SMLAD` per two
//! multiply-adds); an int8 weight word `[w0 w2 w1 w3]` unpacks to the pairs `[w0 w1]`, `[w2 w3]`
//! with `SXTB16` and `SXTB16 ROR #8`. Two rows run together, so each activation word serves both,
//! and each row pair ends with the fused requantisation (`SMMULR`, `USAT #12`, `PKHBT`, one
//! store). int8 weights: per 8 inputs and 2 rows (16 multiply-adds) 19 instructions (one `LDM`
//! of four activation words, two `LDRD` of weight words, 8 `SXTB16`, 8 `SMLAD`), 11 more per row
//! pair. 12-bit weights: per 4 inputs and 2 rows 6 instructions (`LDRD`, `LDM`, 4 `SMLAD`), 10
//! more per row pair. (The int8 loop uses 13 registers, all that inline assembly gets in Thumb.)
//!
//! Both read the blob and the activations with `LDRD`/`LDM`, which need 4-byte alignment: the
//! entry points return `None` or `false` for a blob that is not aligned in memory (the callers
//! in [`super`] fall back to the portable kernel; [`PackedLayer::uses_dsp_kernel`] says which
//! runs).
// One of the crate's two places with `unsafe` (the other is `avx2`; see lib.rs): the kernel is
// inline assembly (`SMLAD`, `SXTB16`, `SMMULR`, `USAT` have no stable intrinsics). Each block
// states what it reads and writes.
#![allow(unsafe_code)]

use core::mem::MaybeUninit;

use super::{Codes, PackedLayer, WeightWidth};

/// Four int8 weight words of two rows (one `LDRD`: row 0's word, row 1's) against the
/// activation words `$xa` (`[x0 x1]`) and `$xb` (`[x2 x3]`): 9 instructions, 8 multiply-adds.
#[rustfmt::skip] // one instruction per line
macro_rules! int8_group {
    ($xa:literal, $xb:literal) => {
        concat!(
            "ldrd {w0}, {w1}, [{pw}], #8\n",
            "sxtb16 {t}, {w0}\n",
            "smlad {a0}, {t}, ", $xa, ", {a0}\n",
            "sxtb16 {w0}, {w0}, ror #8\n",
            "smlad {a0}, {w0}, ", $xb, ", {a0}\n",
            "sxtb16 {t}, {w1}\n",
            "smlad {a1}, {t}, ", $xa, ", {a1}\n",
            "sxtb16 {w1}, {w1}, ror #8\n",
            "smlad {a1}, {w1}, ", $xb, ", {a1}",
        )
    };
}

/// The end of a row pair, the post words in `$m0`, `$m1`: requantise both accumulators
/// (`SMMULR`, `USAT #12`), pack them into one word and store it (`relu`), or store both
/// accumulators.
#[rustfmt::skip]
macro_rules! pair_epilogue {
    ($m0:literal, $m1:literal) => {
        concat!(
            ".if {relu}\n",
            "smmulr {a0}, {a0}, ", $m0, "\n",
            "smmulr {a1}, {a1}, ", $m1, "\n",
            "usat {a0}, #12, {a0}\n",
            "usat {a1}, #12, {a1}\n",
            "pkhbt {a0}, {a0}, {a1}, lsl #16\n",
            "str {a0}, [{out}], #4\n",
            ".else\n",
            "strd {a0}, {a1}, [{out}], #8\n",
            ".endif",
        )
    };
}

/// Runs the kernel over all `OUT / 2` row pairs of `layer`, writing to `out`: with `RELU`,
/// `OUT` requantised i16 codes (hidden layers); without, the `OUT` raw i32 accumulators (the
/// head). A const parameter, not an argument: the epilogue is chosen at assembly time
/// (`.if`), which needs a constant. `None` if the blob is not 4-byte aligned.
///
/// # Safety
/// `out` must be valid for writes of `OUT` elements of the epilogue's type, 4-byte aligned.
// Not inlined: the unrolled blocks are up to 1.3 KB, more than LLVM's estimate of an asm
// block's size, so code inlined around them could end up out of reach of its literal pools.
#[inline(never)]
unsafe fn run<const IN: usize, const OUT: usize, const RELU: bool>(
    layer: &PackedLayer<'_, IN, OUT>,
    x: &Codes<IN>,
    out: *mut u8,
) -> Option<()> {
    let blob = layer.blob();
    // `PackedLayer::new` checked the blob's length for this shape and width, IN % 4 == 0 and
    // an even OUT >= 0; only the alignment remains.
    if !layer.is_word_aligned() {
        return None;
    }
    if OUT == 0 {
        return Some(());
    }
    let pairs = OUT / 2;
    match layer.width() {
        // SAFETY: `blob` holds `pairs` row pairs of this width (`PackedLayer::new`), aligned
        // (checked above); OUT > 0, so pairs >= 1; `out` as this function's caller guarantees.
        WeightWidth::I8 => unsafe { pairs_i8::<IN, RELU>(blob, x, out, pairs) },
        // SAFETY: as for I8.
        WeightWidth::I16 => unsafe { pairs_i16::<IN, RELU>(blob, x, out, pairs) },
    }
    Some(())
}

/// The int8-weight loop of [`run`]: all `pairs` row pairs of `blob` against `x`, into `out`.
///
/// # Safety
/// `blob` holds exactly `pairs` >= 1 row pairs of `pair_stride(IN, I8)` bytes, 4-byte aligned;
/// `out` is valid for writes of `2 * pairs` elements of the epilogue's type, 4-byte aligned.
// Always inlined into `run`, so that an inference's instruction count does not change.
#[inline(always)]
unsafe fn pairs_i8<const IN: usize, const RELU: bool>(
    blob: &[u8],
    x: &Codes<IN>,
    out: *mut u8,
    pairs: usize,
) {
    // SAFETY: `blob` holds exactly `pairs` row pairs of `pair_stride(IN, I8)` = 16 + 2 IN
    // bytes, 4-byte aligned: per pair the block reads 8 bytes of bias, IN / 4 groups of
    // 8 weight bytes and 8 bytes of post words with post-indexed `LDRD`s, in order, so
    // `pw` never passes the blob's end. `x` is IN i16 (IN * 2 bytes, 4-byte aligned by
    // `Codes`), read in order by IN / 8 16-byte `LDM`s and IN % 8 / 4 8-byte ones, and
    // `px` rewound by IN * 2 bytes after each pair (r0-r3 hold the activation words).
    // `out` is written with one 4-byte `STR` (relu) or 8-byte `STRD` per pair: 2 * pairs i16
    // or i32, what the caller provides. No stack. (SMLAD sets the Q flag on
    // overflow: not `preserves_flags`.)
    unsafe {
        core::arch::asm!(
            "2:",
            "ldrd {a0}, {a1}, [{pw}], #8",
            // 8 inputs x 2 rows per repetition: 19 instructions, 16 multiply-adds.
            ".rept {octets}",
            "ldm {px}!, {{r0, r1, r2, r3}}",
            int8_group!("r0", "r1"),
            int8_group!("r2", "r3"),
            ".endr",
            // The last group of 4 inputs, if IN % 8 == 4.
            ".rept {quads}",
            "ldm {px}!, {{r0, r1}}",
            int8_group!("r0", "r1"),
            ".endr",
            "ldrd {w0}, {w1}, [{pw}], #8",
            pair_epilogue!("{w0}", "{w1}"),
            "sub {px}, {px}, #{xbytes}",
            "subs {n}, {n}, #1",
            "bne 2b",
            octets = const IN / 8,
            quads = const IN % 8 / 4,
            xbytes = const IN * 2,
            relu = const RELU as u32,
            px = inout(reg) x.0.as_ptr() => _,
            pw = inout(reg) blob.as_ptr() => _,
            out = inout(reg) out => _,
            n = inout(reg) pairs => _,
            a0 = out(reg) _,
            a1 = out(reg) _,
            w0 = out(reg) _,
            w1 = out(reg) _,
            t = out(reg) _,
            out("r0") _,
            out("r1") _,
            out("r2") _,
            out("r3") _,
            options(nostack),
        );
    }
}

/// The 12-bit-weight loop of [`run`]: as [`pairs_i8`], with row pairs of `pair_stride(IN, I16)`
/// bytes.
///
/// # Safety
/// As for [`pairs_i8`], with `pair_stride(IN, I16)`.
#[inline(always)]
unsafe fn pairs_i16<const IN: usize, const RELU: bool>(
    blob: &[u8],
    x: &Codes<IN>,
    out: *mut u8,
    pairs: usize,
) {
    // SAFETY: as in `pairs_i8`, with pairs of 16 + 4 IN bytes: per group one 16-byte `LDM`
    // of both rows' four i16 codes; the post words are read into r0, r1.
    unsafe {
        core::arch::asm!(
            "2:",
            "ldrd {a0}, {a1}, [{pw}], #8",
            ".set .Lpolicy_core_xoff, 0",
            ".rept {groups}",
            "ldrd {x0}, {x1}, [{px}, #.Lpolicy_core_xoff]",
            ".set .Lpolicy_core_xoff, .Lpolicy_core_xoff + 8",
            "ldm {pw}!, {{r0, r1, r2, r3}}",
            "smlad {a0}, r0, {x0}, {a0}",
            "smlad {a0}, r1, {x1}, {a0}",
            "smlad {a1}, r2, {x0}, {a1}",
            "smlad {a1}, r3, {x1}, {a1}",
            ".endr",
            "ldrd r0, r1, [{pw}], #8",
            pair_epilogue!("r0", "r1"),
            "subs {n}, {n}, #1",
            "bne 2b",
            groups = const IN / 4,
            relu = const RELU as u32,
            px = in(reg) x.0.as_ptr(),
            pw = inout(reg) blob.as_ptr() => _,
            out = inout(reg) out => _,
            n = inout(reg) pairs => _,
            a0 = out(reg) _,
            a1 = out(reg) _,
            x0 = out(reg) _,
            x1 = out(reg) _,
            out("r0") _,
            out("r1") _,
            out("r2") _,
            out("r3") _,
            options(nostack),
        );
    }
}

/// The three layers of a two-hidden-layer network, ReLU, ReLU, accumulate, into `out`; the
/// hidden codes live in uninitialised buffers here, so nothing is zeroed or copied (about
/// 200 instructions per inference on the M7). `false` (and `out` left as it was) if any
/// blob is not 4-byte aligned.
pub fn network_into<const A: usize, const B: usize, const C: usize, const D: usize>(
    layers: (
        &PackedLayer<'_, A, B>,
        &PackedLayer<'_, B, C>,
        &PackedLayer<'_, C, D>,
    ),
    x: &Codes<A>,
    out: &mut [i32; D],
) -> bool {
    let (l1, l2, l3) = layers;
    if !(l1.is_word_aligned() && l2.is_word_aligned() && l3.is_word_aligned()) {
        return false;
    }
    let mut h1 = MaybeUninit::<Codes<B>>::uninit();
    let mut h2 = MaybeUninit::<Codes<C>>::uninit();
    // SAFETY: each buffer has room for its layer's outputs, 4-byte aligned (`Codes`); the
    // blobs are aligned (checked above), so every `run` returns Some and writes all of its
    // outputs: h1 and h2 are initialised before they are read.
    unsafe {
        run::<A, B, true>(l1, x, h1.as_mut_ptr().cast());
        run::<B, C, true>(l2, h1.assume_init_ref(), h2.as_mut_ptr().cast());
        run::<C, D, false>(l3, h2.assume_init_ref(), out.as_mut_ptr().cast());
    }
    true
}

/// [`PackedLayer::accumulate_portable`] on `SMLAD`; `None` if the blob is not 4-byte
/// aligned.
pub fn accumulate<const IN: usize, const OUT: usize>(
    layer: &PackedLayer<'_, IN, OUT>,
    x: &Codes<IN>,
) -> Option<[i32; OUT]> {
    let mut out = [0; OUT];
    // SAFETY: `out` has room for OUT i32, 4-byte aligned.
    unsafe { run::<IN, OUT, false>(layer, x, out.as_mut_ptr().cast()) }?;
    Some(out)
}

/// [`PackedLayer::forward_relu_portable`] on `SMLAD`; `None` if the blob is not 4-byte
/// aligned.
pub fn forward_relu<const IN: usize, const OUT: usize>(
    layer: &PackedLayer<'_, IN, OUT>,
    x: &Codes<IN>,
) -> Option<Codes<OUT>> {
    let mut out = Codes([0; OUT]);
    // SAFETY: `out` has room for OUT i16, 4-byte aligned (`Codes`).
    unsafe { run::<IN, OUT, true>(layer, x, out.0.as_mut_ptr().cast()) }?;
    Some(out)
}
