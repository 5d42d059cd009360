//! The 28-value state of the paper's Eq. 10 (`docs/SPEC.md` section 2):
//! `[r_0 .. r_23, d_g, theta_g, d_o, n]`.
//!
//! # Range cleaning rule
//! A LIDAR driver reports "no return" in several ways (0, `inf`, `NaN`, a value past the maximum).
//! Every range goes through [`LidarLimits::clean`] before it enters the state:
//! - non-finite, zero or negative, or above `range_max` -> `range_max` (no return, docs/SPEC.md
//!   section 1);
//! - positive but below `range_min` -> `range_min` (something is closer than the sensor can see:
//!   keep it as close as it can be, never as "free").
//!
//! The minimum range `d_o` and its index `n` are taken over the cleaned ranges (first index on
//! ties).
//!
//! # The state with motion ([`StateLayout::History`], not the paper's)
//! One scan cannot tell an approaching cylinder from a receding one. The history layout appends
//! to the 28 values the range change of each of [`HISTORY_SECTORS`] sectors since the previous
//! control period ([`StateHistory`]): sector `k` is the minimum of the cleaned rays `3k - 1`,
//! `3k`, `3k + 1` (mod 24; sector 0 is centred ahead), its change is `now - before` in metres
//! (negative: something comes closer), clamped to +-[`HISTORY_CHANGE_MAX`]. `before` is the
//! previous scan turned by the robot's yaw change since then, rounded to whole rays (the robot
//! turns up to 0.3 rad, 1.2 rays, in a period): so that a sector compares the same world
//! direction twice, and a turn in place does not read as motion. Under random actions in the
//! static world, where nothing else moves, this halves the changes the robot's own motion makes
//! (mean 0.075 m against 0.142 m compared in the robot's frame; `cargo run --release -p
//! sim-host --no-default-features --example motion_signal`). The change is 0 on
//! the first scan and after a reset: the robot's start, a safety stop, or a pose that jumped
//! farther than [`HISTORY_JUMP_M`] in one period (an episode reset in the simulator, a relocalised
//! odometry). Eight sectors, not 24 rays, because the model had to stay under 16 KiB of flash
//! (the paper state's budget; every input costs 128 bytes of 12-bit first-layer weights). The
//! generalist lifted it for every layout but the paper's ([`crate::model::M7Budget`]), which the
//! motion layout's 24 values use.
//!
//! # The state with others' motion ([`StateLayout::Motion`], not the paper's)
//! The history layout's changes are mostly the robot's own motion. The motion layout appends to
//! the 28 values, per ray, what the ray reads now against what the scan of
//! [`MOTION_BASELINE`] periods ago predicts for it once carried into the present frame by
//! odometry ([`crate::motion::predict_ranges`]): so the robot's own translation and turn are
//! taken out and what remains is the motion of everything else. Per ray `j`: `now_j - predicted_j`
//! in metres (negative: something came closer than a static world explains), clamped to
//! +-[`HISTORY_CHANGE_MAX`], then shrunk towards 0 by [`MOTION_DEADBAND`] (the sensor's noise and
//! the 24 rays' sampling); 0 where the earlier scan predicts nothing, where the ray has no return,
//! and until [`MOTION_BASELINE`] scans since a reset are held (the same reset rules as above).
//!
//! # The state with others' motion and the last commands ([`StateLayout::MotionCommands`])
//! Under command latency the wheels follow a command sent periods ago while the next one is
//! chosen, so where the robot will be when that choice acts depends on commands the 52 values do
//! not show: the state is no longer Markov (a delayed decision process; it is again once the
//! pending commands are part of the state). This layout appends to the motion layout's 52 values
//! the last [`COMMAND_HISTORY`] commands sent, newest first, each as `(i - 2) / 2` for action `i`
//! (-1 the hardest right turn, +1 the hardest left; [`StateHistory::record_command`]): enough for
//! up to 4 periods of latency, and four values because a layer's inputs come in groups of four
//! ([`crate::quant`]). A command not yet recorded since a reset reads 0 (straight ahead). Its
//! user must record every command it sends, in order.

// The frame's basics stay nameable here, where the state's users have always found them.
use crate::frame::RAY_STEP;
pub use crate::frame::{N_RAYS, Pose, wrap_angle};

/// Length of the state vector: 24 ranges, goal distance, goal bearing, minimum range, its index.
pub const STATE_LEN: usize = N_RAYS + 4;

/// Sectors of the state with motion (3 rays each).
pub const HISTORY_SECTORS: usize = 8;
/// Length of the state with motion: the 28 values and one range change per sector.
pub const HISTORY_STATE_LEN: usize = STATE_LEN + HISTORY_SECTORS;
/// Length of the state with others' motion: the 28 values and one motion value per ray.
pub const MOTION_STATE_LEN: usize = STATE_LEN + N_RAYS;
/// Commands a state of [`StateLayout::MotionCommands`] holds.
pub const COMMAND_HISTORY: usize = 4;
/// Length of the state with others' motion and the last commands: the 52 values and 4 commands.
pub const MOTION_COMMANDS_STATE_LEN: usize = MOTION_STATE_LEN + COMMAND_HISTORY;
/// Index of the newest command in a state of [`StateLayout::MotionCommands`]; the older ones
/// follow it.
pub const IDX_LAST_COMMAND: usize = MOTION_STATE_LEN;
/// The longest state of any layout.
pub const MAX_STATE_LEN: usize = MOTION_COMMANDS_STATE_LEN;
/// Periods between the two scans the motion layout compares (0.8 s at 5 Hz): the slowest movers
/// of our worlds, the orbiting cylinders of `dynamic-robotis` at 0.13 m/s, move 0.1 m in it, twice
/// [`MOTION_DEADBAND`]; over one period they stay under it (docs/SPEC.md section 24).
pub const MOTION_BASELINE: usize = 4;
/// Motion values within this (m) of 0 are 0, larger ones are shrunk by it: 3.5 standard deviations
/// of the difference of two ranges with the sensor's 0.01 m noise, and the size of the chord
/// errors of a 24-ray scan (docs/SPEC.md section 24).
pub const MOTION_DEADBAND: f32 = 0.05;
/// Largest range change (m) a sector reports in one period: a cylinder at 0.3 m/s closing on the
/// robot at 0.22 m/s moves 0.1 m in 0.2 s; larger changes are a ray passing an edge.
pub const HISTORY_CHANGE_MAX: f32 = 0.5;
/// A pose that moved farther than this (m) since the previous scan resets the history: the
/// Burger covers at most 0.044 m in a 0.2 s period (0.22 m/s).
pub const HISTORY_JUMP_M: f32 = 0.1;

/// Which values a state holds, recorded in the model file (`docs/SPEC.md` section 8; postcard
/// encodes it as its variant index, a varint).
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize,
)]
pub enum StateLayout {
    /// The paper's 28 values (Eq. 10). The default.
    #[default]
    Paper,
    /// The 28 values and the range change of 8 sectors ([`StateHistory`]).
    History,
    /// The 28 values and, per ray, the motion of what it sees with the robot's own taken out
    /// ([`StateHistory`], [`crate::motion`]).
    Motion,
    /// The motion layout's values and the last 4 commands sent ([`StateHistory::record_command`]).
    MotionCommands,
}

impl StateLayout {
    /// Every layout.
    pub const ALL: [Self; 4] = [
        Self::Paper,
        Self::History,
        Self::Motion,
        Self::MotionCommands,
    ];

    /// Number of values in a state of this layout.
    pub const fn state_len(self) -> usize {
        match self {
            Self::Paper => STATE_LEN,
            Self::History => HISTORY_STATE_LEN,
            Self::Motion => MOTION_STATE_LEN,
            Self::MotionCommands => MOTION_COMMANDS_STATE_LEN,
        }
    }

    /// The name used in configs and on the command line.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Paper => "paper",
            Self::History => "history",
            Self::Motion => "motion",
            Self::MotionCommands => "motion-commands",
        }
    }

    /// The layout named `name` (see [`Self::name`]).
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|l| l.name() == name)
    }

    /// The layout whose states have `len` values.
    pub fn from_len(len: usize) -> Option<Self> {
        Self::ALL.into_iter().find(|l| l.state_len() == len)
    }
}

impl core::fmt::Display for StateLayout {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "{} ({} values)", self.name(), self.state_len())
    }
}

/// The minimum cleaned range of each sector of a 28-value state (see the module docs).
pub fn sector_minima(state: &[f32; STATE_LEN]) -> [f32; HISTORY_SECTORS] {
    sector_minima_turned(state, 0)
}

/// [`sector_minima`] of the scan `state[..24]` turned by `shift` rays: sector `k` takes the rays
/// around `3k + shift`.
fn sector_minima_turned(state: &[f32], shift: usize) -> [f32; HISTORY_SECTORS] {
    core::array::from_fn(|k| {
        let centre = (3 * k + shift) % N_RAYS;
        let left = (centre + 1) % N_RAYS;
        let right = (centre + N_RAYS - 1) % N_RAYS;
        state[right].min(state[centre]).min(state[left])
    })
}

/// Builds states of a [`StateLayout`] from successive 28-value states, in fixed memory: the
/// cleaned ranges and poses of the last [`MOTION_BASELINE`] scans. One per robot (per environment
/// in a vector of them), fed every scan in order.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StateHistory {
    layout: StateLayout,
    /// The last scans, a ring: the newest at `newest`, `held` of them since the last reset.
    scans: [([f32; N_RAYS], Pose); MOTION_BASELINE],
    newest: usize,
    held: usize,
    /// The last recorded commands as the state holds them, `(i - 2) / 2`, newest first.
    commands: [f32; COMMAND_HISTORY],
    state: [f32; MAX_STATE_LEN],
}

impl StateHistory {
    /// An empty history for states of `layout`.
    pub const fn new(layout: StateLayout) -> Self {
        Self {
            layout,
            scans: [(
                [0.0; N_RAYS],
                Pose {
                    x: 0.0,
                    y: 0.0,
                    yaw: 0.0,
                },
            ); MOTION_BASELINE],
            newest: 0,
            held: 0,
            commands: [0.0; COMMAND_HISTORY],
            state: [0.0; MAX_STATE_LEN],
        }
    }

    /// The layout of the states [`Self::push`] returns.
    pub fn layout(&self) -> StateLayout {
        self.layout
    }

    /// Forgets the previous scans and commands: the next state's changes are 0, its commands
    /// straight ahead.
    pub fn reset(&mut self) {
        self.held = 0;
        self.commands = [0.0; COMMAND_HISTORY];
    }

    /// Records the command sent after the last [`Self::push`] (an index of the 5-action table),
    /// for the next states of [`StateLayout::MotionCommands`]; the other layouts hold no commands.
    /// An index outside the table records straight ahead; a caller that sends a stop instead (the
    /// firmware's controller) starts the history over with [`Self::reset`], as after every stop.
    pub fn record_command(&mut self, action: usize) {
        self.commands.copy_within(..COMMAND_HISTORY - 1, 1);
        self.commands[0] = if action < crate::action::N_ACTIONS {
            (action as f32 - 2.0) / 2.0
        } else {
            0.0
        };
    }

    /// The state of this history's layout for `state` (a 28-value state, as from
    /// [`assemble_state`]) seen at `pose`, `layout().state_len()` values long. The paper layout is
    /// `state` itself (no copy: this runs every control period on the robot).
    pub fn push<'s>(&'s mut self, state: &'s [f32; STATE_LEN], pose: Pose) -> &'s [f32] {
        if self.layout == StateLayout::Paper {
            return state;
        }
        let len = self.layout.state_len();
        self.state[..STATE_LEN].copy_from_slice(state);
        let previous = self.scans[self.newest].1;
        let (dx, dy) = (pose.x - previous.x, pose.y - previous.y);
        // A non-finite pose counts as a jump.
        let d2 = dx * dx + dy * dy;
        if d2.is_nan() || d2 > HISTORY_JUMP_M * HISTORY_JUMP_M {
            self.held = 0;
            self.commands = [0.0; COMMAND_HISTORY];
        }
        let motion_end = len.min(MOTION_STATE_LEN);
        let values = &mut self.state[STATE_LEN..motion_end];
        match self.layout {
            StateLayout::History if self.held > 0 => {
                let (ranges, at) = &self.scans[self.newest];
                // Ray i now points where ray i + shift pointed then.
                let turn = wrap_angle(pose.yaw - at.yaw);
                let shift = (libm::roundf(turn / RAY_STEP) as i32).rem_euclid(N_RAYS as i32);
                let before = sector_minima_turned(ranges, shift as usize);
                let now = sector_minima(state);
                for (c, (n, b)) in values.iter_mut().zip(now.iter().zip(&before)) {
                    *c = (n - b).clamp(-HISTORY_CHANGE_MAX, HISTORY_CHANGE_MAX);
                }
            }
            StateLayout::Motion | StateLayout::MotionCommands if self.held == MOTION_BASELINE => {
                // With the ring full, the oldest scan is the one after the newest.
                let (ranges, at) = &self.scans[(self.newest + 1) % MOTION_BASELINE];
                let range_max = LidarLimits::LDS01.range_max;
                let predicted = crate::motion::predict_ranges(ranges, *at, pose, range_max);
                for (m, (&now, &p)) in values.iter_mut().zip(state.iter().zip(&predicted)) {
                    *m = if now < range_max && !p.is_nan() {
                        let d = (now - p).clamp(-HISTORY_CHANGE_MAX, HISTORY_CHANGE_MAX);
                        if d > MOTION_DEADBAND {
                            d - MOTION_DEADBAND
                        } else if d < -MOTION_DEADBAND {
                            d + MOTION_DEADBAND
                        } else {
                            0.0
                        }
                    } else {
                        0.0
                    };
                }
            }
            _ => values.fill(0.0),
        }
        if self.layout == StateLayout::MotionCommands {
            self.state[IDX_LAST_COMMAND..len].copy_from_slice(&self.commands);
        }
        self.newest = (self.newest + 1) % MOTION_BASELINE;
        self.scans[self.newest].0.copy_from_slice(&state[..N_RAYS]);
        self.scans[self.newest].1 = pose;
        self.held = (self.held + 1).min(MOTION_BASELINE);
        &self.state[..len]
    }
}

/// Index of `d_g` (distance to the goal, m) in the state.
pub const IDX_GOAL_DISTANCE: usize = N_RAYS;
/// Index of `theta_g` (goal bearing relative to heading, rad, (-pi, pi], + = left) in the state.
pub const IDX_GOAL_BEARING: usize = N_RAYS + 1;
/// Index of `d_o` (minimum cleaned range, m) in the state.
pub const IDX_MIN_RANGE: usize = N_RAYS + 2;
/// Index of `n` (index of the minimum range, 0..23) in the state.
pub const IDX_MIN_INDEX: usize = N_RAYS + 3;

/// Range limits of the LIDAR, used to clean raw ranges.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LidarLimits {
    /// Closest measurable range (m). Default 0.12: LDS-01 datasheet (docs/SPEC.md section 1).
    pub range_min: f32,
    /// Farthest range, also the "no return" value (m). Default 3.5: LDS-01 datasheet (docs/SPEC.md
    /// section 1).
    pub range_max: f32,
}

impl Default for LidarLimits {
    fn default() -> Self {
        Self::LDS01
    }
}

impl LidarLimits {
    /// The LDS-01 on the TurtleBot3 Burger: 0.12 to 3.5 m.
    pub const LDS01: Self = Self {
        range_min: 0.12,
        range_max: 3.5,
    };

    /// Applies the module's range cleaning rule to one raw range.
    pub fn clean(&self, raw: f32) -> f32 {
        // One float comparison pair: NaN fails both, +inf fails the second, -inf the first (the
        // Cortex-M7 pays ~40 instructions per ray for `is_finite` done on the bits).
        if !(raw > 0.0 && raw <= self.range_max) {
            self.range_max
        } else if raw < self.range_min {
            self.range_min
        } else {
            raw
        }
    }
}

/// Distance (m) and bearing (rad, in (-pi, pi], counter-clockwise from the heading) of `goal`
/// from `pose`: the state's `d_g` and `theta_g` before their non-finite guard.
pub fn goal_polar(pose: Pose, goal: (f32, f32)) -> (f32, f32) {
    let dx = goal.0 - pose.x;
    let dy = goal.1 - pose.y;
    // Not `hypotf`, which computes in f64 (soft-float on the M7, ~350 instructions): `sqrtf` is
    // correctly rounded on every target, so host and robot still agree bit for bit, and
    // coordinates in metres cannot overflow the squares.
    let distance = libm::sqrtf(dx * dx + dy * dy);
    let bearing = wrap_angle(libm::atan2f(dy, dx) - pose.yaw);
    (distance, bearing)
}

/// Builds the 28-value state from raw ranges, the robot pose and the goal position (m).
///
/// A non-finite pose or goal (a corrupt odometry frame) makes distance and bearing non-finite;
/// those are replaced by 0 so that no NaN reaches the network.
pub fn assemble_state(
    ranges: &[f32; N_RAYS],
    pose: Pose,
    goal: (f32, f32),
    limits: &LidarLimits,
) -> [f32; STATE_LEN] {
    let mut state = [0.0f32; STATE_LEN];
    let mut min_range = f32::INFINITY;
    let mut min_index = 0usize;
    for (i, &raw) in ranges.iter().enumerate() {
        let r = limits.clean(raw);
        state[i] = r;
        if r < min_range {
            min_range = r;
            min_index = i;
        }
    }
    let (distance, bearing) = goal_polar(pose, goal);
    state[IDX_GOAL_DISTANCE] = if distance.is_finite() { distance } else { 0.0 };
    state[IDX_GOAL_BEARING] = if bearing.is_finite() { bearing } else { 0.0 };
    state[IDX_MIN_RANGE] = min_range;
    state[IDX_MIN_INDEX] = min_index as f32;
    state
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::f32::consts::{FRAC_PI_2, PI};

    const L: LidarLimits = LidarLimits::LDS01;

    #[test]
    fn cleaning_rule_covers_every_bad_range() {
        assert_eq!(L.clean(f32::NAN), 3.5);
        assert_eq!(L.clean(f32::INFINITY), 3.5);
        assert_eq!(L.clean(f32::NEG_INFINITY), 3.5);
        assert_eq!(L.clean(0.0), 3.5);
        assert_eq!(L.clean(-0.3), 3.5);
        assert_eq!(L.clean(7.0), 3.5);
        assert_eq!(L.clean(0.05), 0.12);
        assert_eq!(L.clean(1.25), 1.25);
        assert_eq!(L.clean(3.5), 3.5);
        assert_eq!(L.clean(0.12), 0.12);
    }

    #[test]
    fn state_layout_matches_eq10() {
        let mut ranges = [2.0f32; N_RAYS];
        ranges[5] = 0.4;
        ranges[9] = 0.4; // tie: first index wins
        ranges[3] = f32::NAN; // cleaned to 3.5
        let pose = Pose {
            x: 1.0,
            y: 1.0,
            yaw: FRAC_PI_2,
        };
        // Goal straight to the robot's left (world -x from a robot facing +y).
        let s = assemble_state(&ranges, pose, (0.0, 1.0), &L);
        assert_eq!(s[3], 3.5);
        assert_eq!(s[IDX_GOAL_DISTANCE], 1.0);
        assert!((s[IDX_GOAL_BEARING] - FRAC_PI_2).abs() < 1e-6);
        assert_eq!(s[IDX_MIN_RANGE], 0.4);
        assert_eq!(s[IDX_MIN_INDEX], 5.0);
    }

    #[test]
    fn goal_on_the_right_is_negative_and_behind_is_pi() {
        let ranges = [3.5f32; N_RAYS];
        let s = assemble_state(&ranges, Pose::default(), (0.0, -2.0), &L);
        assert!((s[IDX_GOAL_BEARING] + FRAC_PI_2).abs() < 1e-6);
        let s = assemble_state(&ranges, Pose::default(), (-2.0, 0.0), &L);
        assert_eq!(s[IDX_GOAL_BEARING], PI);
    }

    #[test]
    fn wrap_is_half_open() {
        assert_eq!(wrap_angle(-PI), PI);
        assert_eq!(wrap_angle(PI), PI);
        assert!((wrap_angle(3.0 * PI + 0.5) - (-PI + 0.5)).abs() < 1e-5);
        assert_eq!(wrap_angle(f32::NAN), 0.0);
    }

    #[test]
    fn history_reports_each_sectors_range_change() {
        let mut h = StateHistory::new(StateLayout::History);
        let ranges = [2.0f32; N_RAYS];
        let s0 = assemble_state(&ranges, Pose::default(), (1.0, 0.0), &L);
        let first = h.push(&s0, Pose::default()).to_vec();
        assert_eq!(first.len(), HISTORY_STATE_LEN);
        assert_eq!(&first[..STATE_LEN], &s0[..]);
        assert!(first[STATE_LEN..].iter().all(|&c| c == 0.0));
        // Something approaches on ray 23 (sector 0, centred ahead) and ray 4 (sector 1);
        // ray 12 (sector 4) jumps past the clamp.
        let mut closer = ranges;
        closer[23] = 1.9;
        closer[4] = 1.75;
        closer[12] = 0.3;
        let moved = Pose {
            x: 0.04,
            ..Pose::default()
        };
        let s1 = assemble_state(&closer, moved, (1.0, 0.0), &L);
        let c = h.push(&s1, moved)[STATE_LEN..].to_vec();
        assert!((c[0] + 0.1).abs() < 1e-6, "{c:?}");
        assert!((c[1] + 0.25).abs() < 1e-6, "{c:?}");
        assert_eq!(c[4], -HISTORY_CHANGE_MAX);
        assert!(
            c.iter()
                .enumerate()
                .all(|(k, &v)| [0, 1, 4].contains(&k) || v == 0.0)
        );
        // A jump of the pose (an episode reset) and a reset both start over.
        let far = Pose {
            x: 1.0,
            ..Pose::default()
        };
        assert!(h.push(&s0, far)[STATE_LEN..].iter().all(|&c| c == 0.0));
        h.reset();
        assert!(h.push(&s1, far)[STATE_LEN..].iter().all(|&c| c == 0.0));
        // A turn in place of a scan that turns with it is no change: one ray left, one ray right,
        // and one ray left across the +-pi seam of the yaw.
        use core::f32::consts::PI;
        let ray = PI / 12.0;
        for (yaw0, yaw1, rays) in [
            (0.0, ray, 1),
            (0.0, -ray, N_RAYS - 1),
            (PI - 0.1, -PI - 0.1 + ray, 1),
        ] {
            let mut h = StateHistory::new(StateLayout::History);
            let mut ranges = [2.0f32; N_RAYS];
            ranges[6] = 0.7; // something on the left
            ranges[7] = 0.9;
            // What the robot sees after turning: ray i now is ray i + rays then.
            let turned: [f32; N_RAYS] = core::array::from_fn(|i| ranges[(i + rays) % N_RAYS]);
            let (p0, p1) = (
                Pose {
                    yaw: yaw0,
                    ..Pose::default()
                },
                Pose {
                    yaw: yaw1,
                    ..Pose::default()
                },
            );
            h.push(&assemble_state(&ranges, p0, (1.0, 0.0), &L), p0);
            let c = h.push(&assemble_state(&turned, p1, (1.0, 0.0), &L), p1)[STATE_LEN..].to_vec();
            assert!(c.iter().all(|&v| v == 0.0), "{yaw0} -> {yaw1}: {c:?}");
        }
        // The paper layout is the 28 values themselves.
        let mut paper = StateHistory::new(StateLayout::Paper);
        assert_eq!(paper.push(&s1, far), &s1[..]);
    }

    #[test]
    fn motion_takes_out_the_robots_own_and_keeps_an_obstacles() {
        // One thin obstacle ahead, nothing else in range; the robot drives at it 0.04 m a
        // period. Standing, the obstacle reads 0 motion once the baseline is held; walking
        // towards the robot at 0.05 m a period, it reads the 0.2 m it came closer in 4 periods,
        // less the deadband.
        for (speed, want) in [(0.0f32, 0.0f32), (0.05, -(0.2 - MOTION_DEADBAND))] {
            let mut h = StateHistory::new(StateLayout::Motion);
            for k in 0..8 {
                let pose = Pose {
                    x: 0.04 * k as f32,
                    ..Pose::default()
                };
                let mut ranges = [3.5f32; N_RAYS];
                ranges[0] = 2.0 - (0.04 + speed) * k as f32;
                let s = assemble_state(&ranges, pose, (3.0, 0.0), &L);
                let m = h.push(&s, pose)[STATE_LEN..].to_vec();
                assert_eq!(m.len(), N_RAYS);
                let expected = if k < MOTION_BASELINE { 0.0 } else { want };
                assert!((m[0] - expected).abs() < 1e-5, "speed {speed} k {k}: {m:?}");
                assert!(m[1..].iter().all(|&v| v == 0.0), "{m:?}");
            }
            // A reset starts the baseline over.
            h.reset();
            let s = assemble_state(&[1.0; N_RAYS], Pose::default(), (3.0, 0.0), &L);
            assert!(
                h.push(&s, Pose::default())[STATE_LEN..]
                    .iter()
                    .all(|&v| v == 0.0)
            );
        }
    }

    #[test]
    fn motion_commands_are_the_motion_state_and_the_last_commands() {
        let mut motion = StateHistory::new(StateLayout::Motion);
        let mut commands = StateHistory::new(StateLayout::MotionCommands);
        let mut ranges = [3.5f32; N_RAYS];
        let value = |i: usize| (i as f32 - 2.0) / 2.0;
        for k in 0..8 {
            let pose = Pose {
                x: 0.04 * k as f32,
                ..Pose::default()
            };
            ranges[0] = 2.0 - 0.09 * k as f32;
            let s = assemble_state(&ranges, pose, (3.0, 0.0), &L);
            let m = motion.push(&s, pose).to_vec();
            let c = commands.push(&s, pose).to_vec();
            assert_eq!(c.len(), MOTION_COMMANDS_STATE_LEN);
            assert_eq!(&c[..MOTION_STATE_LEN], &m[..], "period {k}");
            // Newest first; straight ahead where none was recorded yet.
            let want: [f32; COMMAND_HISTORY] = core::array::from_fn(|age| {
                if age < k {
                    value((k - 1 - age) % 5)
                } else {
                    0.0
                }
            });
            assert_eq!(c[IDX_LAST_COMMAND..], want[..], "period {k}");
            commands.record_command(k % 5);
            motion.record_command(k % 5);
        }
        // A reset, a jump of the pose and a command outside the table all read straight ahead.
        commands.record_command(4);
        commands.reset();
        let s = assemble_state(&ranges, Pose::default(), (3.0, 0.0), &L);
        assert!(
            commands.push(&s, Pose::default())[IDX_LAST_COMMAND..]
                .iter()
                .all(|&c| c == 0.0)
        );
        commands.record_command(0);
        let far = Pose {
            x: 1.0,
            ..Pose::default()
        };
        assert!(
            commands.push(&s, far)[IDX_LAST_COMMAND..]
                .iter()
                .all(|&c| c == 0.0)
        );
        commands.record_command(4);
        commands.record_command(7);
        assert_eq!(
            commands.push(&s, far)[IDX_LAST_COMMAND..],
            [0.0, 1.0, 0.0, 0.0]
        );
    }

    #[test]
    fn layouts_are_named_and_sized() {
        for l in StateLayout::ALL {
            assert_eq!(StateLayout::from_name(l.name()), Some(l));
            assert_eq!(StateLayout::from_len(l.state_len()), Some(l));
        }
        assert_eq!(StateLayout::History.state_len(), 36);
        assert_eq!(StateLayout::Motion.state_len(), 52);
        assert_eq!(StateLayout::MotionCommands.state_len(), 56);
        assert_eq!(StateLayout::from_name("scan"), None);
    }

    #[test]
    fn non_finite_pose_never_yields_nan() {
        let ranges = [3.5f32; N_RAYS];
        let pose = Pose {
            x: f32::NAN,
            y: 0.0,
            yaw: f32::INFINITY,
        };
        let s = assemble_state(&ranges, pose, (1.0, 1.0), &L);
        assert!(s.iter().all(|v| v.is_finite()));
    }
}
