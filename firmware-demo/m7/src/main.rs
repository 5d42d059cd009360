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
use firmware_demo_m7::vectors::{FrameRecord, Frames, StateRecord, parse_states};
use policy_core::Model;

/// The model under test, written on the host (tools/qemu/run-m7.sh runs `gen/`).
static MODEL: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/model.tb3q"));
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
    for s in states {
        let out = full_inference(model, &s.ranges, s.pose, s.goal);
        n += 1;
        if out.action != usize::from(s.action) {
            mismatches += 1;
            say!(
                console,
                "m7: state {n}: action {} (host {}), q {:?}",
                out.action,
                s.action,
                out.q
            );
        }
    }
    (n, mismatches)
}

/// The SMLAD kernel against the portable reference, on this core: random and extreme weights and
/// inputs (-128 * -128 sums, +-127 * -128), every layer shape of the network and odd ones (tails
/// of 1..3 inputs, odd row counts), weights at every byte alignment.
mod kernel_check {
    use policy_core::quant::{dsp, matvec_i8_portable};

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

    /// Bytes for the largest case (128 x 64) plus 3 for the misaligned starts.
    const BUF: usize = 128 * 64 + 3;

    fn case<const IN: usize, const OUT: usize>(rng: &mut Rng, buf: &mut [u8; BUF]) -> (u32, u32) {
        let (mut cases, mut failures) = (0, 0);
        for round in 0..12u32 {
            let offset = (round % 4) as usize;
            let (w_fill, x_fill): (u8, i8) = match round {
                0 => (0x80, -128), // -128 * -128 everywhere: the largest sums
                1 => (0x7F, -128),
                2 => (0x80, 127),
                _ => (0, 0),
            };
            for b in buf.iter_mut() {
                *b = if round < 3 { w_fill } else { rng.next() as u8 };
            }
            let x: [i8; IN] =
                core::array::from_fn(|_| if round < 3 { x_fill } else { rng.next() as i8 });
            let Some(bytes) = buf.get(offset..offset + IN * OUT) else {
                return (cases, failures + 1);
            };
            let (rows, _) = bytes.as_chunks::<IN>();
            let Ok(weights) = <&[[u8; IN]; OUT]>::try_from(rows) else {
                return (cases, failures + 1);
            };
            cases += 1;
            if dsp::matvec_i8(weights, &x) != matvec_i8_portable(weights, &x) {
                failures += 1;
            }
        }
        (cases, failures)
    }

    /// (cases run, cases where the kernels differ).
    pub fn run() -> (u32, u32) {
        let mut rng = Rng(0x7B30_0006);
        let mut buf = [0u8; BUF];
        let results = [
            case::<28, 64>(&mut rng, &mut buf),
            case::<64, 128>(&mut rng, &mut buf),
            case::<128, 1>(&mut rng, &mut buf),
            case::<128, 5>(&mut rng, &mut buf),
            case::<128, 64>(&mut rng, &mut buf),
            case::<1, 1>(&mut rng, &mut buf),
            case::<3, 2>(&mut rng, &mut buf),
            case::<4, 3>(&mut rng, &mut buf),
            case::<8, 2>(&mut rng, &mut buf),
            case::<12, 1>(&mut rng, &mut buf),
            case::<30, 3>(&mut rng, &mut buf),
            case::<127, 5>(&mut rng, &mut buf),
        ];
        results
            .iter()
            .fold((0, 0), |(c, f), (c2, f2)| (c + c2, f + f2))
    }
}

#[entry]
fn main() -> ! {
    let mut console = Console(hio::hstdout().ok());
    let (frames, states) = match (Frames::parse(FRAMES), parse_states(STATES)) {
        (Ok(f), Ok(s)) => (f, s),
        (Err(e), _) | (_, Err(e)) => {
            say!(console, "m7: {e}");
            exit(code::VECTORS_MALFORMED)
        }
    };
    // Every record is checked before the replay, so that the replay can skip none.
    let mut states_ok = states;
    if !(frames.rx().chain(frames.tx()).all(|r| r.is_ok()) && states_ok.all(|r| r.is_ok())) {
        say!(console, "m7: a vector record is malformed");
        exit(code::VECTORS_MALFORMED)
    }
    let Ok(states) = parse_states(STATES) else {
        exit(code::VECTORS_MALFORMED)
    };
    let model = match Model::from_bytes(MODEL) {
        Ok(m) => m,
        Err(e) => {
            say!(console, "m7: model refused: {e}");
            exit(code::MODEL_REFUSED)
        }
    };
    say!(
        console,
        "m7: model {} bytes, {}; Model struct {} bytes",
        MODEL.len(),
        model.provenance(),
        core::mem::size_of::<Model<'static>>()
    );

    // 1. The control loop: every frame the firmware sends must be the host's, byte for byte.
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

    // 3. The SMLAD kernel against the portable one (after the stack figures: its buffers are big).
    let (kernel_cases, kernel_failures) = kernel_check::run();
    say!(
        console,
        "m7: kernel: SMLAD vs portable on {kernel_cases} cases, {kernel_failures} differ (network runs the {} kernel)",
        if cfg!(feature = "portable-kernel") {
            "portable"
        } else {
            "SMLAD"
        }
    );

    let code = if kernel_failures > 0 || kernel_cases == 0 {
        code::KERNEL_MISMATCH
    } else if frame_mismatches + missing > 0 || sent == 0 {
        code::FRAME_MISMATCH
    } else if action_mismatches > 0 || n == 0 {
        code::ACTION_MISMATCH
    } else {
        code::OK
    };
    say!(console, "m7: exit {code}");
    exit(code)
}
