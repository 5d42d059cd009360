//! Shared fixtures of policy-core's tests and benchmark: a seeded generator, two kinds of network
//! weights, random states and a scripted rollout in a small world with analytic LIDAR ranges.
#![allow(dead_code)]
// each test binary uses a different part
// The weight builders index several arrays by the same unit number.
#![allow(clippy::needless_range_loop)]

use core::f32::consts::{FRAC_PI_8, PI, TAU};

use policy_core::net::{FloatHead, FloatNetwork, HIDDEN1, HIDDEN2, HeadKind, Normalisation};
use policy_core::state::{IDX_GOAL_BEARING, IDX_GOAL_DISTANCE, IDX_MIN_RANGE, wrap_angle};
use policy_core::{ActionTable, LidarLimits, N_ACTIONS, N_RAYS, Pose, STATE_LEN, assemble_state};

/// The fixtures' generator: policy-core's SplitMix64 (`new`, `next_u64`, `uniform`, `below`).
pub use policy_core::splitmix::SplitMix64 as Rng;

/// Fills `w` and `b` like PyTorch's `nn.Linear` default: U(-1/sqrt(fan_in), 1/sqrt(fan_in)).
fn torch_init<const IN: usize, const OUT: usize>(
    rng: &mut Rng,
    w: &mut [[f32; IN]; OUT],
    b: &mut [f32; OUT],
) {
    let bound = 1.0 / (IN as f32).sqrt();
    for row in w.iter_mut() {
        for v in row.iter_mut() {
            *v = rng.uniform(-bound, bound);
        }
    }
    for v in b.iter_mut() {
        *v = rng.uniform(-bound, bound);
    }
}

/// A freshly initialised network, as `nn.Linear`'s default initialisation leaves it.
pub fn torch_default<const N: usize>(rng: &mut Rng, kind: HeadKind) -> FloatNetwork<N> {
    let mut net = FloatNetwork::zeroed(kind);
    torch_init(rng, &mut net.w1, &mut net.b1);
    torch_init(rng, &mut net.w2, &mut net.b2);
    match &mut net.head {
        FloatHead::Dueling { wv, bv, wa, ba } => {
            let mut w = [*wv];
            let mut b = [*bv];
            torch_init(rng, &mut w, &mut b);
            *wv = w[0];
            *bv = b[0];
            torch_init(rng, wa, ba);
        }
        FloatHead::Plain { wq, bq } => torch_init(rng, wq, bq),
    }
    net
}

/// The ROBOTIS yaw reward of action `k` at goal bearing `theta` (docs/SPEC.md section 3).
pub fn yaw_reward(k: usize, theta: f32) -> f32 {
    let phi = (k as f32 - 2.0) * FRAC_PI_8;
    1.0 - 2.0 * wrap_angle(theta - phi).abs() / PI
}

/// Centres of the bearing tuning curves, in normalised bearing (theta / pi): -1, -7/8, ..., 1.
/// Every kink of the yaw reward (at phi_k and phi_k +- pi) falls on one.
const KNOTS: usize = 17;
fn knot(j: usize) -> f32 {
    -1.0 + j as f32 / 8.0
}
/// Half-width of a tuning curve (normalised bearing): two knot spacings, so neighbours overlap
/// and every bearing is covered by two curves that sum to 2.
const HALF_WIDTH: f32 = 0.25;

/// Ray groups of the obstacle features: front, front-left, left, front-right, right (ray 0 ahead,
/// counter-clockwise) and how much each one penalises each action.
const SECTORS: [([usize; 3], [f32; N_ACTIONS]); 5] = [
    ([23, 0, 1], [0.2, 0.6, 1.0, 0.6, 0.2]),
    ([2, 3, 4], [0.0, 0.0, 0.3, 0.8, 1.0]),
    ([5, 6, 7], [0.0, 0.0, 0.0, 0.3, 0.6]),
    ([20, 21, 22], [1.0, 0.8, 0.3, 0.0, 0.0]),
    ([17, 18, 19], [0.6, 0.3, 0.0, 0.0, 0.0]),
];

/// Weights that behave like a trained policy, built as a network would represent it:
/// - layer 1: ramps `relu(+-(theta_n - c_j))` at 17 knots, the closeness of 5 ray sectors
///   `relu(1 - 4/3 sum r_n)` (active under 0.88 m), the goal distance; 23 units left random;
/// - layer 2: bearing tuning curves `hat_j = relu(1 - 4 ramp+_j - 4 ramp-_j)` (half-width
///   two knot spacings), copies of the sector and distance features; 106 units random;
/// - head: A_k = 5 r_yaw(k, theta_g) smoothed over the tuning curves (docs/SPEC.md section 3) minus
///   8x the closeness of the sectors action k turns into; V falls with goal distance.
///
/// Every other weight keeps PyTorch-default noise, so Q values are dense functions of all inputs.
pub fn trained_looking(rng: &mut Rng, kind: HeadKind) -> FloatNetwork {
    let mut net = torch_default(rng, kind);
    // Layer 1.
    let ramp = |j: usize, sign: usize| 2 * j + sign;
    for j in 0..KNOTS {
        for (sign, dir) in [(0, 1.0), (1, -1.0)] {
            let u = ramp(j, sign);
            net.w1[u] = [0.0; STATE_LEN];
            net.w1[u][IDX_GOAL_BEARING] = dir;
            net.b1[u] = -dir * knot(j);
        }
    }
    let sector_unit = |s: usize| 2 * KNOTS + s;
    for (s, (rays, _)) in SECTORS.iter().enumerate() {
        let u = sector_unit(s);
        net.w1[u] = [0.0; STATE_LEN];
        for &r in rays {
            net.w1[u][r] = -4.0 / 3.0;
        }
        net.b1[u] = 1.0;
    }
    let dist_unit = 2 * KNOTS + SECTORS.len();
    net.w1[dist_unit] = [0.0; STATE_LEN];
    net.w1[dist_unit][IDX_GOAL_DISTANCE] = 1.0;
    net.b1[dist_unit] = 0.0;
    // Layer 2: tuning curves, then copies (ReLU of a non-negative value is itself).
    for j in 0..KNOTS {
        net.w2[j] = [0.0; HIDDEN1];
        net.w2[j][ramp(j, 0)] = -1.0 / HALF_WIDTH;
        net.w2[j][ramp(j, 1)] = -1.0 / HALF_WIDTH;
        net.b2[j] = 1.0;
    }
    for (s, src) in (0..SECTORS.len())
        .map(sector_unit)
        .chain([dist_unit])
        .enumerate()
    {
        let u = KNOTS + s;
        net.w2[u] = [0.0; HIDDEN1];
        net.w2[u][src] = 1.0;
        net.b2[u] = 0.0;
    }
    let sector_h2 = |s: usize| KNOTS + s;
    let dist_h2 = KNOTS + SECTORS.len();
    // Head.
    let mut target = [[0.0f32; HIDDEN2]; N_ACTIONS];
    for (k, row) in target.iter_mut().enumerate() {
        for j in 0..KNOTS {
            row[j] = 2.5 * yaw_reward(k, PI * knot(j));
        }
        for (s, (_, penalty)) in SECTORS.iter().enumerate() {
            row[sector_h2(s)] = -8.0 * penalty[k];
        }
    }
    let noise = 0.3 / (HIDDEN2 as f32).sqrt();
    match &mut net.head {
        FloatHead::Dueling { wv, bv, wa, ba } => {
            wv[dist_h2] = -3.0;
            *bv = 2.0;
            for k in 0..N_ACTIONS {
                for u in 0..HIDDEN2 {
                    wa[k][u] = target[k][u] + rng.uniform(-noise, noise);
                }
                ba[k] = rng.uniform(-noise, noise);
            }
        }
        FloatHead::Plain { wq, bq } => {
            for k in 0..N_ACTIONS {
                for u in 0..HIDDEN2 {
                    wq[k][u] = target[k][u] + rng.uniform(-noise, noise);
                }
                wq[k][dist_h2] -= 3.0;
                bq[k] = 2.0 + rng.uniform(-noise, noise);
            }
        }
    }
    net
}

/// A random state: ranges uniform over the LDS-01's span, the goal anywhere within 5 m.
pub fn random_state(rng: &mut Rng) -> [f32; STATE_LEN] {
    let mut ranges = [0.0f32; N_RAYS];
    for r in &mut ranges {
        *r = rng.uniform(0.12, 3.5);
    }
    let d = rng.uniform(0.0, 5.0);
    let bearing = rng.uniform(-PI, PI);
    let goal = (d * bearing.cos(), d * bearing.sin());
    assemble_state(&ranges, Pose::default(), goal, &LidarLimits::LDS01)
}

pub fn random_states(seed: u64, n: usize) -> Vec<[f32; STATE_LEN]> {
    let mut rng = Rng::new(seed);
    (0..n).map(|_| random_state(&mut rng)).collect()
}

/// Scenario (a)'s geometry (docs/SPEC.md section 5): walls with inner faces at +-1.85 m, four
/// cylinders r = 0.15 m at (+-0.6, +-0.6), static.
const WALL: f32 = 1.85;
const CYLINDERS: [(f32, f32); 4] = [(0.6, 0.6), (-0.6, 0.6), (-0.6, -0.6), (0.6, -0.6)];
const CYLINDER_RADIUS: f32 = 0.15;

/// Distance along a ray from `(x, y)` at angle `a` to the first wall or cylinder.
fn ray_range(x: f32, y: f32, a: f32) -> f32 {
    let (dy, dx) = a.sin_cos();
    let mut t = f32::INFINITY;
    for (p, d) in [(x, dx), (y, dy)] {
        if d > 1e-9 {
            t = t.min((WALL - p) / d);
        } else if d < -1e-9 {
            t = t.min((-WALL - p) / d);
        }
    }
    for (cx, cy) in CYLINDERS {
        // |p + t d - c|^2 = r^2, |d| = 1.
        let (ox, oy) = (x - cx, y - cy);
        let b = ox * dx + oy * dy;
        let c = ox * ox + oy * oy - CYLINDER_RADIUS * CYLINDER_RADIUS;
        let disc = b * b - c;
        if disc >= 0.0 {
            let hit = -b - disc.sqrt();
            if hit > 0.0 {
                t = t.min(hit);
            }
        }
    }
    t
}

fn scan(pose: Pose) -> [f32; N_RAYS] {
    core::array::from_fn(|i| ray_range(pose.x, pose.y, pose.yaw + i as f32 * TAU / N_RAYS as f32))
}

fn draw_goal(rng: &mut Rng) -> (f32, f32) {
    loop {
        let x = -1.2 + 0.1 * rng.below(25) as f32;
        let y = -1.2 + 0.1 * rng.below(25) as f32;
        let clear = CYLINDERS
            .iter()
            .all(|&(cx, cy)| (x - cx).abs() > 0.4 || (y - cy).abs() > 0.4);
        if clear && (x.abs() > 0.4 || y.abs() > 0.4) {
            return (x, y);
        }
    }
}

/// States seen by a scripted robot in scenario (a): it steers to the goal (the action whose
/// heading change best matches the bearing), turns away from anything closer than 0.4 m ahead,
/// takes a random action 20% of the time; goals respawn when reached, a collision restarts.
/// Kinematics: unicycle at the action table's (v, omega) for the 0.2 s control period.
pub fn rollout(seed: u64, steps: usize) -> Vec<[f32; STATE_LEN]> {
    let mut rng = Rng::new(seed);
    let table = ActionTable::PAPER;
    let dt = 0.2;
    let mut pose = Pose::default();
    let mut goal = (0.6, 0.0);
    let mut states = Vec::with_capacity(steps);
    for _ in 0..steps {
        let state = assemble_state(&scan(pose), pose, goal, &LidarLimits::LDS01);
        states.push(state);
        if state[IDX_MIN_RANGE] < 0.15 + 0.105 {
            pose = Pose::default();
            continue;
        }
        if state[IDX_GOAL_DISTANCE] < 0.2 {
            goal = draw_goal(&mut rng);
        }
        let front = state[..3]
            .iter()
            .chain(&state[21..N_RAYS])
            .fold(f32::INFINITY, |m, &r| m.min(r));
        let action = if rng.below(5) == 0 {
            rng.below(N_ACTIONS)
        } else if front < 0.4 {
            let left = state[1..7].iter().sum::<f32>();
            let right = state[18..24].iter().sum::<f32>();
            if left > right { 4 } else { 0 }
        } else {
            (0..N_ACTIONS)
                .max_by(|&a, &b| {
                    yaw_reward(a, state[IDX_GOAL_BEARING])
                        .total_cmp(&yaw_reward(b, state[IDX_GOAL_BEARING]))
                })
                .unwrap_or(2)
        };
        let (v, w) = table.twist(action).unwrap_or((0.0, 0.0));
        pose.x += v * dt * pose.yaw.cos();
        pose.y += v * dt * pose.yaw.sin();
        pose.yaw = wrap_angle(pose.yaw + w * dt);
    }
    states
}

/// The trainer's default normalisation.
pub fn norm() -> Normalisation {
    Normalisation::default_for_lds01()
}

/// States of the state with motion along the scripted rollout (each pushed at a fixed pose, so the
/// changes are the scans' own).
pub fn history_states(seed: u64, n: usize) -> Vec<[f32; policy_core::HISTORY_STATE_LEN]> {
    let mut history = policy_core::StateHistory::new(policy_core::StateLayout::History);
    rollout(seed, n)
        .iter()
        .map(|s| history.push(s, Pose::default()).try_into().unwrap())
        .collect()
}

/// A model file on the state with motion (format version 3) of a freshly initialised network.
pub fn history_model_file(kind: HeadKind, provenance: &str) -> Vec<u8> {
    let net = torch_default::<{ policy_core::HISTORY_STATE_LEN }>(&mut Rng::new(5), kind);
    let meta = policy_core::writer::ModelMeta {
        actions: ActionTable::PAPER,
        control_period: 0.2,
        provenance,
    };
    let norm = Normalisation::default_for_lds01();
    policy_core::writer::write_model(&net, &norm, &history_states(6, 400), &meta).unwrap()
}
