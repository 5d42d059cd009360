//! The firmware: boots on the Cortex-M7, replays the host-made vectors through `firmware-demo`'s
//! control loop and through single inferences, measures its stack, and exits over semihosting
//! with 0 only if every frame and every action matches the host's (see README.md for the codes).
#![no_std]
#![no_main]
#![deny(missing_docs)]
// Two things need `unsafe` here and nowhere else: the semihosting call that ends QEMU with an
// exit code, and reading the painted stack (memory below the stack pointer, outside any object).
#![deny(unsafe_code)]

use core::fmt::Write as _;

use cortex_m_rt::entry;
use cortex_m_semihosting::hio;
use firmware_demo_m7::full_inference;
use firmware_demo_m7::replay::replay;
use firmware_demo_m7::vectors::{FrameRecord, Frames, StateRecord, VectorError, parse_states};
use policy_core::{Model, StateHistory};

/// A value at a 4-byte-aligned address.
#[repr(C, align(4))]
struct Aligned<T: ?Sized>(T);

/// Bytes of the model file.
const MODEL_LEN: usize = include_bytes!(concat!(env!("OUT_DIR"), "/model.tb3q")).len();
/// The model file, 4-byte aligned: the writer puts every packed layer at a file offset that is a
/// multiple of 4, so the layers are aligned in flash and the SMLAD kernel (`LDRD`, `LDM`) runs.
static MODEL_ALIGNED: Aligned<[u8; MODEL_LEN]> =
    Aligned(*include_bytes!(concat!(env!("OUT_DIR"), "/model.tb3q")));
/// The model under test, written on the host (tools/qemu/run-m7.sh runs `gen/`).
static MODEL: &[u8] = &MODEL_ALIGNED.0;
/// Bus frames in and the frames the host controller sent out.
static FRAMES: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/frames.tb3v"));
/// Raw inputs of single inferences and the host's actions.
static STATES: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/states.tb3s"));

/// Exit codes (README.md).
mod code {
    pub const OK: u32 = 0;
    pub const VECTORS_MALFORMED: u32 = 1;
    pub const MODEL_REFUSED: u32 = 2;
    pub const FRAME_MISMATCH: u32 = 3;
    pub const ACTION_MISMATCH: u32 = 4;
    pub const KERNEL_MISMATCH: u32 = 5;
    pub const MODEL_NOT_ON_SMLAD: u32 = 6;
    pub const OVER_BUDGET: u32 = 7;
    pub const PANIC: u32 = 101;
}

/// Ends the QEMU session with `code` as its exit status: semihosting SYS_EXIT_EXTENDED (0x20) with
/// the block `[ADP_Stopped_ApplicationExit (0x20026), code]`. (Plain SYS_EXIT, 0x18, can only say
/// success or failure on 32-bit Arm.)
#[allow(unsafe_code)]
fn exit(code: u32) -> ! {
    const SYS_EXIT_EXTENDED: usize = 0x20;
    const ADP_STOPPED_APPLICATION_EXIT: usize = 0x20026;
    let block = [ADP_STOPPED_APPLICATION_EXIT, code as usize];
    // SAFETY: the semihosting call reads the two words of `block`, which lives across the call;
    // under a debugger that resumes, the loop below keeps us from returning.
    unsafe {
        cortex_m_semihosting::syscall(SYS_EXIT_EXTENDED, &block);
    }
    loop {
        cortex_m::asm::bkpt();
    }
}

/// Semihosting console.
struct Console(Option<hio::HostStream>);

impl Console {
    fn line(&mut self, args: core::fmt::Arguments<'_>) {
        if let Some(out) = &mut self.0 {
            let _ = out.write_fmt(args);
            let _ = out.write_str("\n");
        }
    }
}

macro_rules! say {
    ($c:expr, $($t:tt)*) => { $c.line(format_args!($($t)*)) };
}

#[panic_handler]
fn panic(info: &core::panic::PanicInfo<'_>) -> ! {
    if let Ok(mut out) = hio::hstdout() {
        let _ = writeln!(out, "m7: panic: {info}");
    }
    exit(code::PANIC)
}

/// The stack as cortex-m-rt's linker script lays it out, painted with [`PAINT`] before `main`
/// (feature `paint-stack`).
mod stack {
    /// cortex-m-rt's `STACK_PAINT_VALUE`.
    pub const PAINT: u32 = cortex_m_rt::STACK_PAINT_VALUE;

    #[allow(unsafe_code)]
    unsafe extern "C" {
        static _stack_start: u32;
        static _stack_end: u32;
    }

    /// Lowest address of the stack region.
    pub fn bottom() -> usize {
        (&raw const _stack_end) as usize
    }

    /// Highest address (the initial stack pointer).
    pub fn top() -> usize {
        (&raw const _stack_start) as usize
    }

    /// Lowest address written since the region from `bottom()` to `limit` was last painted.
    #[allow(unsafe_code)]
    pub fn lowest_touched(limit: usize) -> usize {
        let mut addr = bottom();
        while addr < limit {
            // SAFETY: `addr` is word-aligned and inside the stack region, which is RAM; nothing
            // else owns the part below the stack pointer that this reads.
            if unsafe { core::ptr::read_volatile(addr as *const u32) } != PAINT {
                return addr;
            }
            addr += 4;
        }
        limit
    }

    /// Paints the stack again from `bottom()` up to 256 bytes below the current stack pointer
    /// (the margin keeps clear of this frame); returns the stack pointer it started from.
    #[inline(always)]
    #[allow(unsafe_code)]
    pub fn repaint() -> usize {
        let sp = cortex_m::register::msp::read() as usize;
        let mut addr = bottom();
        while addr + 256 < sp {
            // SAFETY: as in `lowest_touched`: unused stack memory below the stack pointer.
            unsafe { core::ptr::write_volatile(addr as *mut u32, PAINT) };
            addr += 4;
        }
        sp
    }
}

/// Checks every state vector: `full_inference` on the Cortex-M7 must pick the host's action.
/// Never inlined: tools/qemu/measure-m7.sh counts the instructions of each `full_inference` call
/// made from here (until execution is back in this function).
#[inline(never)]
fn check_states(
    console: &mut Console,
    model: &Model<'_>,
    states: impl Iterator<Item = StateRecord>,
) -> (u32, u32) {
    let (mut n, mut mismatches) = (0u32, 0u32);
    let mut history = StateHistory::new(model.layout());
    for s in states {
        if s.fresh {
            history.reset();
        }
        let out = full_inference(model, &mut history, &s.ranges, s.pose, s.goal);
        // The command sent, for the layout that holds the last commands: the host's, so that one
        // mismatch does not shift every later state (a few instructions, outside the count).
        history.record_command(usize::from(s.action));
        n += 1;
        match out {
            Ok(out) if out.action == usize::from(s.action) => {}
            Ok(out) => {
                mismatches += 1;
                say!(
                    console,
                    "m7: state {n}: action {} (host {}), q {:?}",
                    out.action,
                    s.action,
                    out.q
                );
            }
            Err(e) => {
                mismatches += 1;
                say!(console, "m7: state {n}: {e}");
            }
        }
    }
    (n, mismatches)
}

/// The SMLAD kernels (`dsp::accumulate`, `dsp::forward_relu`) against the portable reference
/// (`PackedLayer::accumulate_portable`, `forward_relu_portable`), on this core: both weight widths,
/// the network's shapes (28->64, 64->128, 128->6) and small ones (4, 8, 12 inputs; 2, 4 outputs),
/// random bytes and extreme values, blobs in a 4-byte-aligned buffer; a blob at every misaligned
/// start must be refused (`None`).
mod kernel_check {
    use policy_core::quant::{Codes, PackedLayer, WeightWidth, dsp, pack_layer};

    use super::Console;

    /// xorshift32.
    struct Rng(u32);

    impl Rng {
        fn next(&mut self) -> u32 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 17;
            self.0 ^= self.0 << 5;
            self.0
        }
    }

    /// Bytes of the largest blob (64 -> 128, 12-bit codes) plus 3 for the misaligned starts.
    const BUF: usize = PackedLayer::<64, 128>::blob_len(WeightWidth::I16) + 3;

    /// The blob buffer, 4-byte aligned like the embedded model.
    #[repr(C, align(4))]
    struct Buf([u8; BUF]);

    /// Failures printed in full; the rest are only counted.
    const PRINTED: u32 = 8;

    /// Weight, activation, bias and multiplier patterns of the extreme cases.
    #[derive(Clone, Copy, Debug)]
    enum W {
        Max,
        NegMax,
        Alternating,
        /// The raw extremes a validated file never has: -128 (int8), i16::MIN and i16::MAX.
        Raw,
    }
    #[derive(Clone, Copy, Debug)]
    enum X {
        Max,
        NegMax,
        Alternating,
        I16Max,
        I16Min,
        I16Alternating,
    }

    impl W {
        /// Code of output `o`, input `i`.
        fn code(self, width: WeightWidth, o: usize, i: usize) -> i32 {
            let max = width.code_max();
            let (raw_min, raw_max) = match width {
                WeightWidth::I8 => (-128, 127),
                WeightWidth::I16 => (i32::from(i16::MIN), i32::from(i16::MAX)),
            };
            let even = (o + i).is_multiple_of(2);
            match self {
                Self::Max => max,
                Self::NegMax => -max,
                Self::Alternating if even => max,
                Self::Alternating => -max,
                Self::Raw if (o + i).is_multiple_of(3) => raw_min,
                Self::Raw => raw_max,
            }
        }
    }

    impl X {
        /// Activation code of input `i`.
        fn code(self, i: usize) -> i16 {
            let even = i.is_multiple_of(2);
            match self {
                Self::Max => 4095,
                Self::NegMax => -4095,
                Self::Alternating if even => 4095,
                Self::Alternating => -4095,
                Self::I16Max => i16::MAX,
                Self::I16Min => i16::MIN,
                Self::I16Alternating if even => i16::MIN,
                Self::I16Alternating => i16::MAX,
            }
        }
    }

    struct Ctx<'c> {
        console: &'c mut Console,
        rng: Rng,
        buf: Buf,
        cases: u32,
        failures: u32,
    }

    impl Ctx<'_> {
        fn fail(&mut self, args: core::fmt::Arguments<'_>) {
            self.failures += 1;
            if self.failures <= PRINTED {
                self.console.line(format_args!("m7: kernel: FAIL {args}"));
            }
        }
    }

    /// Writes an `out x inp` layer into `blob` with policy-core's packer (`quant::pack_layer`,
    /// the one the model writer uses): `w(o, i)` codes, `bias(o)`, `post(o)`. Bytes past the
    /// end of `blob` are dropped (the callers size it with `blob_len`).
    fn pack(
        blob: &mut [u8],
        width: WeightWidth,
        (inp, out): (usize, usize),
        w: impl Fn(usize, usize) -> i32,
        bias: impl Fn(usize) -> i32,
        post: impl Fn(usize) -> i32,
    ) {
        let mut at = 0;
        pack_layer(
            (inp, out),
            width,
            |o, i| Some(w(o, i)),
            |o| Some(bias(o)),
            |o| Some(post(o).to_le_bytes()),
            |bytes| {
                if let Some(dst) = blob.get_mut(at..at + bytes.len()) {
                    dst.copy_from_slice(bytes);
                }
                at += bytes.len();
            },
        );
    }

    /// Both kernels against the portable reference on the blob at `buf[..len]`: one case.
    fn compare<const IN: usize, const OUT: usize>(
        ctx: &mut Ctx<'_>,
        width: WeightWidth,
        x: &Codes<IN>,
        what: core::fmt::Arguments<'_>,
    ) {
        ctx.cases += 1;
        let len = PackedLayer::<IN, OUT>::blob_len(width);
        let Some(layer) = PackedLayer::<IN, OUT>::new(width, &ctx.buf.0[..len]) else {
            return ctx.fail(format_args!("{IN}->{OUT} {width:?}: blob refused"));
        };
        let acc = layer.accumulate_portable(x);
        let h = layer.forward_relu_portable(x);
        let dsp_acc = dsp::accumulate(&layer, x);
        let dsp_h = dsp::forward_relu(&layer, x);
        if dsp_acc != Some(acc) || dsp_h != Some(h) {
            let first = (0..OUT)
                .find(|&o| dsp_acc.is_none_or(|a| a[o] != acc[o]))
                .unwrap_or(0);
            return ctx.fail(format_args!(
                "{IN}->{OUT} {width:?} {what}: output {first}: SMLAD acc {:?} relu {:?}, portable acc {} relu {}",
                dsp_acc.map(|a| a[first]),
                dsp_h.map(|c| c.0[first]),
                acc[first],
                h.0[first]
            ));
        }
        // The dispatchers the network calls, and whether they say they run on SMLAD.
        let dsp_expected = !cfg!(feature = "portable-kernel");
        if layer.accumulate(x) != acc
            || layer.forward_relu(x) != h
            || layer.uses_dsp_kernel() != dsp_expected
        {
            ctx.fail(format_args!(
                "{IN}->{OUT} {width:?} {what}: dispatcher differs (uses_dsp_kernel {})",
                layer.uses_dsp_kernel()
            ));
        }
    }

    /// Every case of one shape, both widths.
    fn shape<const IN: usize, const OUT: usize>(ctx: &mut Ctx<'_>) {
        for width in [WeightWidth::I8, WeightWidth::I16] {
            let len = PackedLayer::<IN, OUT>::blob_len(width);
            let max = width.code_max();
            // Random bytes (any code, bias and multiplier) and random i16 activations; then codes,
            // biases, multipliers in a validated file's ranges and activations of +-4095.
            for round in 0..6 {
                let in_range = round >= 3;
                if in_range {
                    let seed: [u32; 3] = core::array::from_fn(|_| ctx.rng.next());
                    // Values hashed from the seeds and the indices, so the closures stay `Fn`.
                    let mix = |a: usize, b: usize, k: u32| {
                        let mut z = seed[k as usize]
                            ^ (a as u32).wrapping_mul(0x9E37_79B9)
                            ^ (b as u32).wrapping_mul(0x85EB_CA6B);
                        z ^= z >> 15;
                        z = z.wrapping_mul(0x2C1B_3C6D);
                        z ^ (z >> 12)
                    };
                    let span = |v: u32, m: i32| (v % (2 * m as u32 + 1)) as i32 - m;
                    pack(
                        &mut ctx.buf.0[..len],
                        width,
                        (IN, OUT),
                        |o, i| span(mix(o, i, 0), max),
                        |o| span(mix(o, 0, 1), 1 << 30),
                        |o| (mix(o, 0, 2) >> 1).max(1) as i32,
                    );
                } else {
                    for b in &mut ctx.buf.0[..len] {
                        *b = ctx.rng.next() as u8;
                    }
                }
                let hidden = round == 5;
                let x = Codes(core::array::from_fn(|_| {
                    let r = ctx.rng.next();
                    match (in_range, hidden) {
                        (false, _) => r as i16,
                        (true, false) => ((r % 8191) as i32 - 4095) as i16,
                        (true, true) => (r % 4096) as i16,
                    }
                }));
                compare::<IN, OUT>(ctx, width, &x, format_args!("random round {round}"));
            }
            // Extremes.
            for wp in [W::Max, W::NegMax, W::Alternating, W::Raw] {
                for bias in [1 << 30, -(1 << 30)] {
                    for m in [1, i32::MAX] {
                        pack(
                            &mut ctx.buf.0[..len],
                            width,
                            (IN, OUT),
                            |o, i| wp.code(width, o, i),
                            |o| if o % 2 == 0 { bias } else { -bias },
                            |o| if o % 4 < 2 { m } else { (1 << 30) + 1 },
                        );
                        for xp in [
                            X::Max,
                            X::NegMax,
                            X::Alternating,
                            X::I16Max,
                            X::I16Min,
                            X::I16Alternating,
                        ] {
                            let x = Codes(core::array::from_fn(|i| xp.code(i)));
                            compare::<IN, OUT>(
                                ctx,
                                width,
                                &x,
                                format_args!("weights {wp:?} bias {bias} m {m} x {xp:?}"),
                            );
                        }
                    }
                }
            }
            // Misaligned blobs: the SMLAD entry points refuse them, the dispatchers fall back.
            for offset in 1..4 {
                ctx.cases += 1;
                let x = Codes([7i16; IN]);
                let Some(layer) =
                    PackedLayer::<IN, OUT>::new(width, &ctx.buf.0[offset..offset + len])
                else {
                    ctx.fail(format_args!("{IN}->{OUT} {width:?}: blob refused"));
                    continue;
                };
                if dsp::accumulate(&layer, &x).is_some()
                    || dsp::forward_relu(&layer, &x).is_some()
                    || layer.uses_dsp_kernel()
                    || layer.accumulate(&x) != layer.accumulate_portable(&x)
                    || layer.forward_relu(&x) != layer.forward_relu_portable(&x)
                {
                    ctx.fail(format_args!(
                        "{IN}->{OUT} {width:?}: blob at offset {offset} not refused"
                    ));
                }
            }
        }
    }

    /// (cases run, cases where the kernels differ); the first failures are printed.
    pub fn run(console: &mut Console) -> (u32, u32) {
        let mut ctx = Ctx {
            console,
            rng: Rng(0x7B30_0006),
            buf: Buf([0; BUF]),
            cases: 0,
            failures: 0,
        };
        shape::<28, 64>(&mut ctx);
        shape::<36, 64>(&mut ctx);
        shape::<64, 128>(&mut ctx);
        shape::<128, 6>(&mut ctx);
        shape::<4, 2>(&mut ctx);
        shape::<4, 4>(&mut ctx);
        shape::<8, 2>(&mut ctx);
        shape::<8, 4>(&mut ctx);
        shape::<12, 2>(&mut ctx);
        shape::<12, 4>(&mut ctx);
        (ctx.cases, ctx.failures)
    }
}

/// The firmware's figures, printed once as the line `m7: figures: ` and one JSON object (its
/// keys: the fields' names), which tools/qemu/measure-m7.sh reads: the model's flash and RAM
/// against its layout's budget (docs/SPEC.md section 20; the instructions are counted outside,
/// by the script's TCG plugin), the stack high-water marks and the kernel self-test.
struct Figures {
    /// The model's state layout (`StateLayout::name`).
    layout: &'static str,
    /// Bytes of the model file (flash).
    model_bytes: usize,
    /// Bytes of the `Model` struct.
    model_struct_bytes: usize,
    /// The kernel the network runs on: `SMLAD` or `portable`.
    network_kernel: &'static str,
    /// States checked by single inferences.
    inferences: u32,
    /// Bytes of stack used over the whole run.
    stack_peak: usize,
    /// Bytes of stack used up to the end of the replay.
    stack_peak_replay: usize,
    /// Bytes of stack below `main` for `check_states` + `full_inference`.
    stack_inference: usize,
    /// Bytes of the stack region.
    stack_region: usize,
    /// RAM for inference: `stack_inference` + `model_struct_bytes`.
    inference_ram: usize,
    /// The layout's budget.
    budget: policy_core::model::M7Budget,
    /// Whether `model_bytes` and `inference_ram` are within the budget.
    within_flash_and_ram: bool,
    /// Cases of the SMLAD-vs-portable kernel check.
    kernel_cases: u32,
    /// Cases where the two kernels differ.
    kernel_failures: u32,
}

impl core::fmt::Display for Figures {
    /// One JSON object. The two strings are names from a fixed set (`paper`, `SMLAD`, ...),
    /// nothing to escape.
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(
            f,
            concat!(
                r#"{{"layout":"{}","model_bytes":{},"model_struct_bytes":{},"#,
                r#""network_kernel":"{}","inferences":{},"stack_peak":{},"#,
                r#""stack_peak_replay":{},"stack_inference":{},"stack_region":{},"#,
                r#""inference_ram":{},"budget_flash":{},"budget_ram":{},"#,
                r#""budget_instructions":{},"within_flash_and_ram":{},"#,
                r#""kernel_cases":{},"kernel_failures":{}}}"#,
            ),
            self.layout,
            self.model_bytes,
            self.model_struct_bytes,
            self.network_kernel,
            self.inferences,
            self.stack_peak,
            self.stack_peak_replay,
            self.stack_inference,
            self.stack_region,
            self.inference_ram,
            self.budget.flash,
            self.budget.ram,
            self.budget.instructions,
            self.within_flash_and_ram,
            self.kernel_cases,
            self.kernel_failures,
        )
    }
}

/// The vectors, every record checked (so that the replay can skip none): the bus frames and the
/// states. Exits with `VECTORS_MALFORMED` on any error.
// Out of line, as `model` and `check_replay`: main's frame, which stays on the stack under the
// inferences, then holds none of their locals.
#[inline(never)]
fn vectors(
    console: &mut Console,
) -> (
    Frames<'static>,
    impl Iterator<Item = Result<StateRecord, VectorError>> + 'static,
) {
    let (frames, states) = match (Frames::parse(FRAMES), parse_states(STATES)) {
        (Ok(f), Ok(s)) => (f, s),
        (Err(e), _) | (_, Err(e)) => {
            say!(console, "m7: {e}");
            exit(code::VECTORS_MALFORMED)
        }
    };
    let mut states_ok = states;
    if !(frames.rx().chain(frames.tx()).all(|r| r.is_ok()) && states_ok.all(|r| r.is_ok())) {
        say!(console, "m7: a vector record is malformed");
        exit(code::VECTORS_MALFORMED)
    }
    let Ok(states) = parse_states(STATES) else {
        exit(code::VECTORS_MALFORMED)
    };
    (frames, states)
}

/// The embedded model, printed; exits with `MODEL_REFUSED` if it does not load, and with
/// `MODEL_NOT_ON_SMLAD` unless the default build runs every layer on SMLAD (an aligned model)
/// and `portable-kernel` none.
#[inline(never)]
fn model(console: &mut Console) -> Model<'static> {
    let model = match Model::from_bytes(MODEL) {
        Ok(m) => m,
        Err(e) => {
            say!(console, "m7: model refused: {e}");
            exit(code::MODEL_REFUSED)
        }
    };
    say!(
        console,
        "m7: model {} bytes at {:#010x}, {}, {} state; Model struct {} bytes; network on the {} kernel",
        MODEL.len(),
        MODEL.as_ptr() as usize,
        model.provenance(),
        model.layout(),
        core::mem::size_of::<Model<'static>>(),
        if model.uses_dsp_kernel() {
            "SMLAD"
        } else {
            "portable"
        }
    );
    if model.uses_dsp_kernel() == cfg!(feature = "portable-kernel") {
        say!(
            console,
            "m7: model.uses_dsp_kernel() is {}, expected {} (model at {:#010x}; feature portable-kernel {})",
            model.uses_dsp_kernel(),
            !cfg!(feature = "portable-kernel"),
            MODEL.as_ptr() as usize,
            if cfg!(feature = "portable-kernel") {
                "on"
            } else {
                "off"
            }
        );
        exit(code::MODEL_NOT_ON_SMLAD)
    }
    model
}

/// What the replay of the control loop found.
struct ReplayCheck {
    /// Frames sent.
    sent: u32,
    /// Sent frames that differ from the host's.
    mismatches: u32,
    /// Frames the host sent and the firmware did not.
    missing: u32,
}

/// The control loop: every frame the firmware sends must be the host's, byte for byte.
#[inline(never)]
fn check_replay(console: &mut Console, model: Model<'static>, frames: &Frames<'_>) -> ReplayCheck {
    let mut expected = frames.tx().filter_map(Result::ok);
    let (mut frame_mismatches, mut actions, mut sent) = (0u32, 0u32, 0u32);
    let stats = replay(
        model,
        frames.rx().filter_map(Result::ok),
        |got: FrameRecord| {
            sent += 1;
            if got.frame.raw_id() == u32::from(policy_core::can::id::WHEEL_COMMAND) {
                actions += 1;
            }
            if expected.next() != Some(got) {
                frame_mismatches += 1;
            }
        },
    );
    let missing = expected.count() as u32;
    say!(
        console,
        "m7: replay: {} frames in, {} out ({} wheel commands), {} differ from the host's, {} missing",
        stats.received,
        sent,
        actions,
        frame_mismatches,
        missing
    );
    ReplayCheck {
        sent,
        mismatches: frame_mismatches,
        missing,
    }
}

#[entry]
fn main() -> ! {
    let mut console = Console(hio::hstdout().ok());
    let (frames, states) = vectors(&mut console);
    let model = model(&mut console);

    // 1. The control loop.
    let bus = check_replay(&mut console, model, &frames);

    // 2. Single inferences (the instruction counter's subject), stack painted just before (the
    //    peak so far is read first: repainting erases it).
    let peak_replay = stack::top() - stack::lowest_touched(stack::top());
    let sp = stack::repaint();
    let (n, action_mismatches) = check_states(&mut console, &model, states.filter_map(Result::ok));
    let inference_stack = sp - stack::lowest_touched(sp);
    say!(
        console,
        "m7: states: {n} inferences, {action_mismatches} actions differ from the host's"
    );

    let peak = peak_replay.max(stack::top() - stack::lowest_touched(stack::top()));
    say!(
        console,
        "m7: stack: peak {peak} bytes over the whole run ({peak_replay} up to the end of the replay), {inference_stack} bytes below main for check_states + full_inference (region {} bytes)",
        stack::top() - stack::bottom()
    );

    // The model's flash and RAM against its layout's budget (docs/SPEC.md section 20).
    let budget = policy_core::model::M7Budget::of(model.layout());
    let model_struct = core::mem::size_of::<Model<'static>>();
    let ram = inference_stack + model_struct;
    let over_budget = MODEL.len() > budget.flash || ram > budget.ram;

    // 3. The SMLAD kernel against the portable one (after the stack figures: its buffers are big).
    let network_kernel = if cfg!(feature = "portable-kernel") {
        "portable"
    } else {
        "SMLAD"
    };
    let (kernel_cases, kernel_failures) = kernel_check::run(&mut console);
    say!(
        console,
        "m7: kernel: SMLAD vs portable on {kernel_cases} cases, {kernel_failures} differ (network runs the {network_kernel} kernel)"
    );
    let figures = Figures {
        layout: model.layout().name(),
        model_bytes: MODEL.len(),
        model_struct_bytes: model_struct,
        network_kernel,
        inferences: n,
        stack_peak: peak,
        stack_peak_replay: peak_replay,
        stack_inference: inference_stack,
        stack_region: stack::top() - stack::bottom(),
        inference_ram: ram,
        budget,
        within_flash_and_ram: !over_budget,
        kernel_cases,
        kernel_failures,
    };
    say!(console, "m7: figures: {figures}");

    let code = if kernel_failures > 0 || kernel_cases == 0 {
        code::KERNEL_MISMATCH
    } else if over_budget {
        code::OVER_BUDGET
    } else if bus.mismatches + bus.missing > 0 || bus.sent == 0 {
        code::FRAME_MISMATCH
    } else if action_mismatches > 0 || n == 0 {
        code::ACTION_MISMATCH
    } else {
        code::OK
    };
    say!(console, "m7: exit {code}");
    exit(code)
}
