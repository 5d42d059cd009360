//! Writes what the Cortex-M7 firmware embeds (see ../README.md):
//! - `model.tb3q`: the model, copied from `--model PATH` (an exported policy) or, without it,
//!   written by policy-core's writer from fixed seeded weights;
//! - `frames.tb3v`: a bus session (goals, odometry, LIDAR segments, with incomplete and mixed
//!   scans, a pose from another scan, a malformed frame and a gap long enough for the safety stop)
//!   and every frame the host controller sent in answer, from the same replay code the firmware
//!   runs;
//! - `states.tb3s`: the raw inputs of each scan the controller used, where its state history
//!   starts over, and the action policy-core chose for it.
//!
//! The robot drives a random walk of at most 3 cm per axis and period (with one jump of 1 m at
//! scan 70, as at an episode reset), so a model on the state with motion sees range changes.
//!
//! Usage: `firmware-demo-m7-gen --out DIR [--model PATH]`.

use std::error::Error;
use std::path::PathBuf;
use std::process::ExitCode;

use firmware_demo_m7::memcan::BusFrame;
use firmware_demo_m7::replay::replay;
use firmware_demo_m7::vectors::{FrameRecord, StateRecord, frames_header, states_header};
use policy_core::can::{Frame, Goal, LidarSegment, Odometry, WheelCommandFrame};
use policy_core::net::{FloatHead, HIDDEN1, HIDDEN2};
use policy_core::splitmix::SplitMix64;
use policy_core::writer::{ModelMeta, write_model};
use policy_core::{
    ActionTable, FloatNetwork, HeadKind, LidarLimits, Model, N_ACTIONS, N_RAYS, Normalisation,
    Pose, STATE_LEN, StateHistory, assemble_state,
};

/// Scans in the session. Default 96: enough for every action and fault kind, small enough that
/// the replay takes well under a second in QEMU.
const SCANS: u32 = 96;
/// Seed of the weights and of the session.
const SEED: u64 = 0x7B3_0006;
/// Control period (s), docs/SPEC.md section 1.
const PERIOD_US: u32 = 200_000;

/// SplitMix64 (policy-core's, fixed by its golden test: the vectors must not change with a crate).
type Rng = SplitMix64;

/// PyTorch's default `nn.Linear` init, U(-1/sqrt(in), 1/sqrt(in)), for weights and biases.
fn seeded_network(rng: &mut Rng) -> FloatNetwork {
    let mut net = FloatNetwork::zeroed(HeadKind::Dueling);
    let mut fill = |v: &mut [f32], fan_in: usize| {
        let b = 1.0 / (fan_in as f32).sqrt();
        v.iter_mut().for_each(|x| *x = rng.uniform(-b, b));
    };
    net.w1.iter_mut().for_each(|r| fill(r, STATE_LEN));
    fill(&mut net.b1, STATE_LEN);
    net.w2.iter_mut().for_each(|r| fill(r, HIDDEN1));
    fill(&mut net.b2, HIDDEN1);
    if let FloatHead::Dueling { wv, bv, wa, ba } = &mut net.head {
        fill(wv, HIDDEN2);
        fill(core::slice::from_mut(bv), HIDDEN2);
        wa.iter_mut().for_each(|r| fill(r, HIDDEN2));
        fill(ba, HIDDEN2);
    }
    net
}

fn random_ranges(rng: &mut Rng) -> [f32; N_RAYS] {
    core::array::from_fn(|_| match rng.next_u64() % 16 {
        0 => f32::INFINITY, // no return: 0 on the bus
        1 => rng.uniform(0.0, 0.12),
        2 => rng.uniform(3.5, 6.0),
        _ => rng.uniform(0.12, 3.5),
    })
}

fn random_states(rng: &mut Rng, n: usize) -> Vec<[f32; STATE_LEN]> {
    (0..n)
        .map(|_| {
            let pose = Pose {
                x: rng.uniform(-2.3, 2.3),
                y: rng.uniform(-2.3, 2.3),
                yaw: rng.uniform(-3.2, 3.2),
            };
            let goal = (rng.uniform(-2.3, 2.3), rng.uniform(-2.3, 2.3));
            assemble_state(&random_ranges(rng), pose, goal, &LidarLimits::LDS01)
        })
        .collect()
}

fn frame(t_us: u32, f: &Frame) -> Result<FrameRecord, Box<dyn Error>> {
    let frame = BusFrame::from_raw(f.id().into(), false, false, &f.encode())
        .ok_or("frame does not fit a classic CAN frame")?;
    Ok(FrameRecord { t_us, frame })
}

/// The bus session and, per scan the controller should use, its decoded inputs.
fn session(rng: &mut Rng) -> Result<(Vec<FrameRecord>, Vec<StateRecord>), Box<dyn Error>> {
    let mut rx = Vec::new();
    let mut used = Vec::new();
    let mut t = 1_000u32;
    let mut goal = Goal::from_xy(0.6, 0.0, 0)?;
    let mut pose = Pose::default();
    // The controller's history starts over at the first scan it uses, after the incomplete scans
    // 20 and 30 (a gap in the sequence), after the stop for scan 40's pose and after the safety
    // stop that follows scan 60.
    let mut fresh = true;
    for scan in 0..SCANS {
        let seq = scan as u8;
        if scan % 12 == 0 {
            goal = Goal::from_xy(
                rng.uniform(-2.3, 2.3),
                rng.uniform(-2.3, 2.3),
                (scan / 12) as u8,
            )?;
            rx.push(frame(t, &Frame::Goal(goal))?);
        }
        let jump = if scan == 70 { 1.0 } else { 0.0 };
        let step = |v: f32, d: f32| {
            let v = v + d;
            if v.abs() > 2.3 { v - 2.0 * d } else { v }
        };
        pose = Pose {
            x: step(pose.x, rng.uniform(-0.03, 0.03) + jump),
            y: step(pose.y, rng.uniform(-0.03, 0.03)),
            yaw: rng.uniform(-3.2, 3.2),
        };
        // Scan 40 comes with the pose of another scan: a stop, not a policy action.
        let odo_seq = if scan == 40 { seq.wrapping_add(1) } else { seq };
        let odometry = Odometry::from_pose(pose, odo_seq)?;
        rx.push(frame(t + 500, &Frame::Odometry(odometry))?);
        let segments = LidarSegment::split_scan(seq, &random_ranges(rng));
        for (k, s) in segments.iter().enumerate() {
            let t_seg = t + 1_000 + 1_000 * k as u32;
            match (scan, k) {
                (20, 5) => continue, // incomplete scan
                (30, 3) => {
                    // mixed sequence numbers
                    let mut other = *s;
                    other.seq = seq.wrapping_add(7);
                    rx.push(frame(t_seg, &Frame::LidarSegment(other))?);
                    continue;
                }
                (50, 2) => {
                    // malformed: short frame
                    let f = Frame::LidarSegment(*s);
                    let bytes = f.encode();
                    let bad = BusFrame::from_raw(f.id().into(), false, false, &bytes[..5])
                        .ok_or("short frame")?;
                    rx.push(FrameRecord {
                        t_us: t_seg,
                        frame: bad,
                    });
                }
                _ => {}
            }
            rx.push(frame(t_seg, &Frame::LidarSegment(*s))?);
        }
        if !matches!(scan, 20 | 30 | 40) {
            let mut ranges = [0.0f32; N_RAYS];
            for s in &segments {
                for (k, r) in s.ranges_m().iter().enumerate() {
                    ranges[s.first_ray() + k] = *r;
                }
            }
            used.push(StateRecord {
                ranges,
                pose: odometry.pose(),
                goal: goal.xy(),
                action: 0,
                fresh,
            });
            fresh = false;
        }
        if matches!(scan, 20 | 30 | 40 | 60) {
            fresh = true;
        }
        // Scan 60 is followed by a silence of 4 periods: the safety stop fires.
        t += if scan == 60 { 5 * PERIOD_US } else { PERIOD_US };
    }
    Ok((rx, used))
}

/// The command line: `--out DIR [--model PATH]`.
struct Args {
    /// Where the three files go (created if missing).
    out: PathBuf,
    /// The exported model to embed; without it, the writer's seeded weights.
    model: Option<PathBuf>,
}

impl Args {
    fn parse() -> Result<Self, Box<dyn Error>> {
        let mut args = std::env::args().skip(1);
        let (mut out, mut model) = (None, None);
        while let Some(a) = args.next() {
            match a.as_str() {
                "--out" => out = args.next().map(PathBuf::from),
                "--model" => model = args.next().map(PathBuf::from),
                _ => {
                    return Err(
                        format!("unknown argument {a}; usage: --out DIR [--model PATH]").into(),
                    );
                }
            }
        }
        let out = out.ok_or("--out DIR is required")?;
        Ok(Self { out, model })
    }
}

/// The model file: `path`'s bytes, or without it the writer's from seeded weights and
/// calibration states drawn from `rng`.
fn model_file(path: Option<&PathBuf>, rng: &mut Rng) -> Result<Vec<u8>, Box<dyn Error>> {
    Ok(match path {
        Some(p) => std::fs::read(p)?,
        None => {
            let net = seeded_network(rng);
            let calibration = random_states(rng, 2000);
            let meta = ModelMeta {
                actions: ActionTable::PAPER,
                control_period: 0.2,
                provenance: "firmware-demo-m7-gen seeded weights (splitmix64 0x7B30006)",
            };
            write_model(&net, &Normalisation::default(), &calibration, &meta)
                .map_err(|e| format!("writer: {e}"))?
        }
    })
}

/// Independent of the loop: policy-core's own choice for every scan the controller used, into
/// each record's `action`.
fn label_actions(model: Model<'_>, used: &mut [StateRecord]) -> Result<(), Box<dyn Error>> {
    let mut history = StateHistory::new(model.layout());
    for s in used {
        if s.fresh {
            history.reset();
        }
        let state = assemble_state(&s.ranges, s.pose, s.goal, &LidarLimits::LDS01);
        s.action = model
            .infer(history.push(&state, s.pose))
            .map_err(|e| format!("model: {e}"))?
            .action as u8;
        history.record_command(usize::from(s.action));
    }
    Ok(())
}

/// The wheel commands among the frames the host controller sent, checked against the actions
/// of `used`: an error unless the policy's commands are exactly those actions, in order.
/// Returns (stops: commands without a policy action, the histogram of the actions).
fn check_commands(
    tx: &[FrameRecord],
    used: &[StateRecord],
) -> Result<(usize, [usize; N_ACTIONS]), Box<dyn Error>> {
    let commands: Vec<WheelCommandFrame> = tx
        .iter()
        .filter_map(|r| {
            use embedded_can::Frame as _;
            match Frame::decode(r.frame.raw_id() as u16, r.frame.data()) {
                Ok(Frame::WheelCommand(c)) => Some(c),
                _ => None,
            }
        })
        .collect();
    let acted: Vec<u8> = commands
        .iter()
        .map(|c| c.action)
        .filter(|&a| usize::from(a) < N_ACTIONS)
        .collect();
    let expected: Vec<u8> = used.iter().map(|s| s.action).collect();
    if acted != expected {
        return Err(format!(
            "the host controller's actions differ from policy-core's: {acted:?} vs {expected:?}"
        )
        .into());
    }
    let stops = commands
        .iter()
        .filter(|c| usize::from(c.action) >= N_ACTIONS)
        .count();
    let mut histogram = [0usize; N_ACTIONS];
    expected
        .iter()
        .for_each(|&a| histogram[usize::from(a)] += 1);
    Ok((stops, histogram))
}

fn run() -> Result<(), Box<dyn Error>> {
    let Args {
        out,
        model: model_path,
    } = Args::parse()?;
    std::fs::create_dir_all(&out)?;
    let mut rng = Rng::new(SEED);

    let model_bytes = model_file(model_path.as_ref(), &mut rng)?;
    let model = Model::from_bytes(&model_bytes).map_err(|e| format!("model: {e}"))?;

    let (rx, mut used) = session(&mut rng)?;
    // The host run of the same replay the firmware does.
    let mut tx = Vec::new();
    let stats = replay(model, rx.iter().copied(), |f| tx.push(f));
    label_actions(model, &mut used)?;
    let (stops, histogram) = check_commands(&tx, &used)?;

    let mut frames = frames_header(rx.len().try_into()?, tx.len().try_into()?).to_vec();
    rx.iter().chain(&tx).for_each(|r| frames.extend(r.encode()));
    let mut states = states_header(used.len().try_into()?).to_vec();
    used.iter().for_each(|s| states.extend(s.encode()));
    std::fs::write(out.join("model.tb3q"), &model_bytes)?;
    std::fs::write(out.join("frames.tb3v"), &frames)?;
    std::fs::write(out.join("states.tb3s"), &states)?;
    println!(
        "m7 vectors: model {} ({} bytes, {}), {} frames in, {} out ({} replies, {} stops), \
         {} states, actions {histogram:?}",
        model_path
            .as_ref()
            .map_or("seeded".into(), |p| p.display().to_string()),
        model_bytes.len(),
        model.provenance(),
        stats.received,
        stats.sent,
        stats.replies,
        stops,
        used.len(),
    );
    Ok(())
}

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("firmware-demo-m7-gen: {e}");
            ExitCode::FAILURE
        }
    }
}
