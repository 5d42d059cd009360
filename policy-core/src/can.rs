//! The robot bus: encode and decode every frame of `tools/can/turtlebot3.dbc` (`docs/SPEC.md`
//! section 8).
//!
//! Classic CAN, 11-bit ids, 8-byte payloads, little-endian (Intel) signals. Every control period
//! the robot sends [`Goal`], [`Odometry`] and the [`SEGMENT_COUNT`] [`LidarSegment`]s of one scan;
//! the controller answers with a [`WheelCommandFrame`], a [`ControllerStatus`] and a
//! [`ControllerFaults`].
//!
//! | id | frame | from | signals (bit start, length, scale) |
//! |---|---|---|---|
//! | `0x080` | `WheelCommand` | controller | left, right wheel (0, 16 / 16, 16, signed, 0.25 mrad/s), action (32, 8; 255 = none), scan seq (40, 8), timeout stop (48, 1), saturated (49, 1), counter (56, 8) |
//! | `0x081` | `ControllerStatus` | controller | counter (0, 8), mode (8, 4), scans used (16, 16), scans dropped (32, 16), frames malformed (48, 16) |
//! | `0x082` | `ControllerFaults` | controller | scans mixed (0, 16), incomplete (16, 16), out of order (32, 16), timeout stops (48, 16) |
//! | `0x200` | `LidarSegment` | robot | scan seq (0, 8), segment (8, 4), segment count = 8 (12, 4), 3 ranges (16/32/48, 16, 1 mm; 0 = no return) |
//! | `0x210` | `Odometry` | robot | x, y (0/20, 20, signed, 0.1 mm), yaw (40, 16, signed, 0.1 mrad), scan seq (56, 8) |
//! | `0x220` | `Goal` | robot | x, y (0/20, 20, signed, 0.1 mm), goal id (40, 8) |
//!
//! Bits the table does not name are reserved and must be zero. Decoding never panics: a frame
//! with an unknown id, a length other than 8, a reserved bit set or a value outside its signal's
//! range is an error ([`CanError`]). Physical values are rebuilt by dividing the raw integer by the
//! inverse scale (so 6000 raw is exactly the `f32` nearest 0.6 m), and encoded by rounding to
//! nearest, except wheel speeds, which round toward zero so quantisation never grows a command.

use crate::action::{N_ACTIONS, WheelCommand};
use crate::state::{N_RAYS, Pose, wrap_angle};

/// Payload length of every frame on the bus (classic CAN, full frames).
pub const FRAME_LEN: usize = 8;
/// Segment frames per LIDAR scan.
pub const SEGMENT_COUNT: usize = 8;
/// Rays in one segment frame.
pub const RAYS_PER_SEGMENT: usize = 3;
const _: () = assert!(SEGMENT_COUNT * RAYS_PER_SEGMENT == N_RAYS);

/// Raw wheel speed units per rad/s (scale 0.00025 rad/s).
pub const WHEEL_UNITS_PER_RAD_S: f32 = 4000.0;
/// Largest raw wheel speed magnitude on the bus: 8.0815 rad/s, the XL430 limit of
/// [`crate::RobotLimits::BURGER`] (8.0816 rad/s) rounded toward zero.
pub const WHEEL_RAW_MAX: i16 = 32_326;
/// Raw position units per metre (scale 0.1 mm) of [`Odometry`] and [`Goal`].
pub const POSITION_UNITS_PER_M: f32 = 10_000.0;
/// Raw heading units per radian (scale 0.1 mrad) of [`Odometry`].
pub const YAW_UNITS_PER_RAD: f32 = 10_000.0;
/// Largest raw heading magnitude: pi rounded to 0.1 mrad.
pub const YAW_RAW_MAX: i16 = 31_416;
/// Raw range units per metre (1 mm, the LDS-01's own resolution).
pub const RANGE_UNITS_PER_M: f32 = 1000.0;
/// [`WheelCommandFrame::action`] value of a command that no action produced (a stop).
pub const ACTION_NONE: u8 = 255;

const POSITION_BITS: u32 = 20;
const POSITION_RAW_MAX: i32 = (1 << (POSITION_BITS - 1)) - 1;
const POSITION_RAW_MIN: i32 = -(1 << (POSITION_BITS - 1));

/// Frame ids (11-bit). Lower ids win arbitration: the wheel command first.
pub mod id {
    /// Controller -> robot: wheel velocities.
    pub const WHEEL_COMMAND: u16 = 0x080;
    /// Controller -> robot: heartbeat and summary counters.
    pub const CONTROLLER_STATUS: u16 = 0x081;
    /// Controller -> robot: fault counters.
    pub const CONTROLLER_FAULTS: u16 = 0x082;
    /// Robot -> controller: one segment of a LIDAR scan.
    pub const LIDAR_SEGMENT: u16 = 0x200;
    /// Robot -> controller: pose at the time of a scan.
    pub const ODOMETRY: u16 = 0x210;
    /// Robot -> controller: the current goal.
    pub const GOAL: u16 = 0x220;
}

/// What went wrong encoding or decoding a frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum CanError {
    /// The id is none of the bus's frames.
    IdUnknown(u16),
    /// The payload of frame `id` is `len` bytes, not [`FRAME_LEN`].
    LengthWrong {
        /// Frame id.
        id: u16,
        /// Payload length received.
        len: usize,
    },
    /// A reserved bit of frame `id` is set.
    ReservedBitsSet(u16),
    /// A LIDAR segment index is [`SEGMENT_COUNT`] or more.
    SegmentIndexOutOfRange(u8),
    /// A LIDAR segment's segment-count field is not [`SEGMENT_COUNT`].
    SegmentCountWrong(u8),
    /// An odometry heading is outside [-pi, pi] (raw units of 0.1 mrad).
    YawOutOfRange(i16),
    /// A wheel speed is beyond [`WHEEL_RAW_MAX`] (raw units of 0.25 mrad/s).
    WheelOutOfRange(i16),
    /// An action index is neither below [`N_ACTIONS`] nor [`ACTION_NONE`].
    ActionOutOfRange(u8),
    /// A controller mode is none of [`Mode`]'s.
    ModeUnknown(u8),
    /// A value to encode is NaN or infinite.
    EncodeNonFinite,
    /// A value to encode does not fit its signal.
    EncodeOutOfRange,
}

impl core::fmt::Display for CanError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            Self::IdUnknown(id) => write!(f, "unknown frame id {id:#05x}"),
            Self::LengthWrong { id, len } => {
                write!(
                    f,
                    "frame {id:#05x} has {len} data bytes, expected {FRAME_LEN}"
                )
            }
            Self::ReservedBitsSet(id) => write!(f, "frame {id:#05x} has reserved bits set"),
            Self::SegmentIndexOutOfRange(i) => {
                write!(f, "LIDAR segment index {i} is not below {SEGMENT_COUNT}")
            }
            Self::SegmentCountWrong(n) => {
                write!(f, "LIDAR segment count {n}, expected {SEGMENT_COUNT}")
            }
            Self::YawOutOfRange(raw) => {
                write!(f, "odometry yaw {raw} x 0.1 mrad is outside [-pi, pi]")
            }
            Self::WheelOutOfRange(raw) => {
                write!(
                    f,
                    "wheel speed {raw} x 0.25 mrad/s is beyond +-{WHEEL_RAW_MAX}"
                )
            }
            Self::ActionOutOfRange(a) => write!(
                f,
                "action index {a} is neither below {N_ACTIONS} nor {ACTION_NONE}"
            ),
            Self::ModeUnknown(m) => write!(f, "controller mode {m} is unknown"),
            Self::EncodeNonFinite => write!(f, "value to encode is not finite"),
            Self::EncodeOutOfRange => write!(f, "value to encode does not fit its signal"),
        }
    }
}

impl core::error::Error for CanError {}

/// One segment of a LIDAR scan: rays `3 * segment .. 3 * segment + 2`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct LidarSegment {
    /// Scan sequence number, the same in every segment of a scan.
    pub seq: u8,
    /// Segment index, 0 .. [`SEGMENT_COUNT`].
    pub segment: u8,
    /// Ranges in mm; 0 = no return.
    pub ranges_mm: [u16; RAYS_PER_SEGMENT],
}

impl LidarSegment {
    /// The segments of a whole scan of ranges in metres, in sending order. A range that is not
    /// finite or not positive becomes 0 (no return); one past 65.535 m saturates there (both are
    /// cleaned to the LIDAR's maximum by [`crate::LidarLimits::clean`]).
    pub fn split_scan(seq: u8, ranges: &[f32; N_RAYS]) -> [Self; SEGMENT_COUNT] {
        let mut out = [Self::default(); SEGMENT_COUNT];
        for (segment, frame) in out.iter_mut().enumerate() {
            frame.seq = seq;
            frame.segment = segment as u8;
            for (k, mm) in frame.ranges_mm.iter_mut().enumerate() {
                *mm = range_to_mm(ranges[segment * RAYS_PER_SEGMENT + k]);
            }
        }
        out
    }

    /// The ranges of this segment in metres (0.0 for no return).
    pub fn ranges_m(&self) -> [f32; RAYS_PER_SEGMENT] {
        self.ranges_mm.map(|mm| f32::from(mm) / RANGE_UNITS_PER_M)
    }

    /// Index of this segment's first ray in the scan.
    pub fn first_ray(&self) -> usize {
        usize::from(self.segment) * RAYS_PER_SEGMENT
    }
}

fn range_to_mm(range: f32) -> u16 {
    if !range.is_finite() || range <= 0.0 {
        return 0;
    }
    let mm = libm::roundf(range * RANGE_UNITS_PER_M);
    if mm >= f32::from(u16::MAX) {
        u16::MAX
    } else {
        mm as u16
    }
}

/// The robot pose at the time of scan `seq`, in raw bus units.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Odometry {
    /// x (0.1 mm).
    pub x: i32,
    /// y (0.1 mm).
    pub y: i32,
    /// Heading (0.1 mrad), within +-[`YAW_RAW_MAX`].
    pub yaw: i16,
    /// Sequence number of the scan taken at this pose.
    pub seq: u8,
}

impl Odometry {
    /// Quantises `pose` (heading wrapped to (-pi, pi] first).
    pub fn from_pose(pose: Pose, seq: u8) -> Result<Self, CanError> {
        if !pose.yaw.is_finite() {
            return Err(CanError::EncodeNonFinite);
        }
        let yaw = libm::roundf(wrap_angle(pose.yaw) * YAW_UNITS_PER_RAD) as i16;
        Ok(Self {
            x: position_to_raw(pose.x)?,
            y: position_to_raw(pose.y)?,
            yaw: yaw.clamp(-YAW_RAW_MAX, YAW_RAW_MAX),
            seq,
        })
    }

    /// The pose in metres and radians.
    pub fn pose(&self) -> Pose {
        Pose {
            x: self.x as f32 / POSITION_UNITS_PER_M,
            y: self.y as f32 / POSITION_UNITS_PER_M,
            yaw: f32::from(self.yaw) / YAW_UNITS_PER_RAD,
        }
    }
}

fn position_to_raw(v: f32) -> Result<i32, CanError> {
    if !v.is_finite() {
        return Err(CanError::EncodeNonFinite);
    }
    let raw = libm::roundf(v * POSITION_UNITS_PER_M);
    if raw < POSITION_RAW_MIN as f32 || raw > POSITION_RAW_MAX as f32 {
        return Err(CanError::EncodeOutOfRange);
    }
    Ok(raw as i32)
}

/// The current goal, in raw bus units.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Goal {
    /// x (0.1 mm).
    pub x: i32,
    /// y (0.1 mm).
    pub y: i32,
    /// Rolling goal number: changes when a new goal is spawned.
    pub goal_id: u8,
}

impl Goal {
    /// Quantises a goal position (m).
    pub fn from_xy(x: f32, y: f32, goal_id: u8) -> Result<Self, CanError> {
        Ok(Self {
            x: position_to_raw(x)?,
            y: position_to_raw(y)?,
            goal_id,
        })
    }

    /// The goal position in metres.
    pub fn xy(&self) -> (f32, f32) {
        (
            self.x as f32 / POSITION_UNITS_PER_M,
            self.y as f32 / POSITION_UNITS_PER_M,
        )
    }
}

/// Wheel velocities for one control period, in raw bus units.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct WheelCommandFrame {
    /// Left wheel (0.25 mrad/s), within +-[`WHEEL_RAW_MAX`].
    pub left: i16,
    /// Right wheel (0.25 mrad/s), within +-[`WHEEL_RAW_MAX`].
    pub right: i16,
    /// Action index, or [`ACTION_NONE`].
    pub action: u8,
    /// Sequence number of the scan this command answers.
    pub seq: u8,
    /// A safety stop: no complete scan for 3 control periods.
    pub timeout_stop: bool,
    /// The action's wheel speeds were scaled down to the wheel limit.
    pub saturated: bool,
    /// Rolling count of commands sent.
    pub counter: u8,
}

impl WheelCommandFrame {
    /// Raw wheel speed of `rad_s`, rounded toward zero and clamped to +-[`WHEEL_RAW_MAX`];
    /// a non-finite speed gives 0.
    pub fn wheel_to_raw(rad_s: f32) -> i16 {
        if !rad_s.is_finite() {
            return 0;
        }
        let raw = libm::truncf(rad_s * WHEEL_UNITS_PER_RAD_S);
        raw.clamp(-f32::from(WHEEL_RAW_MAX), f32::from(WHEEL_RAW_MAX)) as i16
    }

    /// Sets the wheel speeds from a command (see [`Self::wheel_to_raw`]).
    pub fn set_wheels(&mut self, command: WheelCommand) {
        self.left = Self::wheel_to_raw(command.left);
        self.right = Self::wheel_to_raw(command.right);
    }

    /// The wheel speeds in rad/s.
    pub fn wheels(&self) -> WheelCommand {
        WheelCommand {
            left: f32::from(self.left) / WHEEL_UNITS_PER_RAD_S,
            right: f32::from(self.right) / WHEEL_UNITS_PER_RAD_S,
        }
    }
}

/// Controller mode in [`ControllerStatus`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[repr(u8)]
pub enum Mode {
    /// No complete scan with pose and goal seen yet: commanding stops.
    #[default]
    Waiting = 0,
    /// Commanding the policy's actions.
    Running = 1,
    /// No complete scan for 3 control periods: commanding stops.
    TimeoutStop = 2,
}

/// Controller heartbeat and summary counters (wrapping).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ControllerStatus {
    /// Rolling heartbeat count.
    pub counter: u8,
    /// Controller mode.
    pub mode: Mode,
    /// Complete scans turned into a command.
    pub scans_used: u16,
    /// Scans never used (sum of [`ControllerFaults`]' scan counters).
    pub scans_dropped: u16,
    /// Frames dropped as malformed.
    pub frames_malformed: u16,
}

/// Controller fault counters (wrapping).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ControllerFaults {
    /// Scans abandoned because a segment of another sequence number arrived.
    pub scans_mixed: u16,
    /// Scans abandoned with a segment missing.
    pub scans_incomplete: u16,
    /// Scans abandoned because a segment arrived out of order or twice.
    pub segments_out_of_order: u16,
    /// Times the controller went into its safety stop (the stop is repeated every period).
    pub timeout_stops: u16,
}

/// Any frame of the bus.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Frame {
    /// `0x080`.
    WheelCommand(WheelCommandFrame),
    /// `0x081`.
    ControllerStatus(ControllerStatus),
    /// `0x082`.
    ControllerFaults(ControllerFaults),
    /// `0x200`.
    LidarSegment(LidarSegment),
    /// `0x210`.
    Odometry(Odometry),
    /// `0x220`.
    Goal(Goal),
}

/// Little-endian bit field access on a 64-bit payload.
#[derive(Clone, Copy)]
struct Bits(u64);

impl Bits {
    fn get(self, start: u32, len: u32) -> u64 {
        (self.0 >> start) & ((1u64 << len) - 1)
    }
    fn get_signed(self, start: u32, len: u32) -> i64 {
        let shift = 64 - len;
        ((self.get(start, len) << shift) as i64) >> shift
    }
    fn set(&mut self, start: u32, len: u32, value: u64) {
        let mask = ((1u64 << len) - 1) << start;
        self.0 = (self.0 & !mask) | ((value << start) & mask);
    }
    fn set_signed(&mut self, start: u32, len: u32, value: i64) {
        self.set(start, len, value as u64);
    }
}

impl Frame {
    /// The frame's 11-bit id.
    pub fn id(&self) -> u16 {
        match self {
            Self::WheelCommand(_) => id::WHEEL_COMMAND,
            Self::ControllerStatus(_) => id::CONTROLLER_STATUS,
            Self::ControllerFaults(_) => id::CONTROLLER_FAULTS,
            Self::LidarSegment(_) => id::LIDAR_SEGMENT,
            Self::Odometry(_) => id::ODOMETRY,
            Self::Goal(_) => id::GOAL,
        }
    }

    /// The 8-byte payload. Fields are written as they are (a caller that builds a frame by hand
    /// with out-of-range values gets a frame that [`Frame::decode`] refuses).
    pub fn encode(&self) -> [u8; FRAME_LEN] {
        let mut b = Bits(0);
        match *self {
            Self::WheelCommand(c) => {
                b.set_signed(0, 16, c.left.into());
                b.set_signed(16, 16, c.right.into());
                b.set(32, 8, c.action.into());
                b.set(40, 8, c.seq.into());
                b.set(48, 1, c.timeout_stop.into());
                b.set(49, 1, c.saturated.into());
                b.set(56, 8, c.counter.into());
            }
            Self::ControllerStatus(s) => {
                b.set(0, 8, s.counter.into());
                b.set(8, 4, s.mode as u64);
                b.set(16, 16, s.scans_used.into());
                b.set(32, 16, s.scans_dropped.into());
                b.set(48, 16, s.frames_malformed.into());
            }
            Self::ControllerFaults(s) => {
                b.set(0, 16, s.scans_mixed.into());
                b.set(16, 16, s.scans_incomplete.into());
                b.set(32, 16, s.segments_out_of_order.into());
                b.set(48, 16, s.timeout_stops.into());
            }
            Self::LidarSegment(s) => {
                b.set(0, 8, s.seq.into());
                b.set(8, 4, s.segment.into());
                b.set(12, 4, SEGMENT_COUNT as u64);
                for (k, &mm) in s.ranges_mm.iter().enumerate() {
                    b.set(16 + 16 * k as u32, 16, mm.into());
                }
            }
            Self::Odometry(o) => {
                b.set_signed(0, POSITION_BITS, o.x.into());
                b.set_signed(20, POSITION_BITS, o.y.into());
                b.set_signed(40, 16, o.yaw.into());
                b.set(56, 8, o.seq.into());
            }
            Self::Goal(g) => {
                b.set_signed(0, POSITION_BITS, g.x.into());
                b.set_signed(20, POSITION_BITS, g.y.into());
                b.set(40, 8, g.goal_id.into());
            }
        }
        b.0.to_le_bytes()
    }

    /// Decodes the payload of standard frame `id`, checking length, reserved bits and ranges.
    pub fn decode(id: u16, data: &[u8]) -> Result<Self, CanError> {
        if !matches!(
            id,
            id::WHEEL_COMMAND
                | id::CONTROLLER_STATUS
                | id::CONTROLLER_FAULTS
                | id::LIDAR_SEGMENT
                | id::ODOMETRY
                | id::GOAL
        ) {
            return Err(CanError::IdUnknown(id));
        }
        let bytes: [u8; FRAME_LEN] = data.try_into().map_err(|_| CanError::LengthWrong {
            id,
            len: data.len(),
        })?;
        let b = Bits(u64::from_le_bytes(bytes));
        Ok(match id {
            id::WHEEL_COMMAND => Self::WheelCommand(b.wheel_command()?),
            id::CONTROLLER_STATUS => Self::ControllerStatus(b.controller_status()?),
            id::CONTROLLER_FAULTS => Self::ControllerFaults(b.controller_faults()),
            id::LIDAR_SEGMENT => Self::LidarSegment(b.lidar_segment()?),
            id::ODOMETRY => Self::Odometry(b.odometry()?),
            _ => Self::Goal(b.goal()?),
        })
    }
}

/// The payload decoders of [`Frame::decode`], one per frame, each checking its reserved bits
/// first and then its fields' ranges in the order the fields are listed.
impl Bits {
    /// `Err(ReservedBitsSet(id))` unless the `len` bits from `start` are zero.
    fn reserved(self, id: u16, start: u32, len: u32) -> Result<(), CanError> {
        if self.get(start, len) == 0 {
            Ok(())
        } else {
            Err(CanError::ReservedBitsSet(id))
        }
    }

    fn wheel_command(self) -> Result<WheelCommandFrame, CanError> {
        self.reserved(id::WHEEL_COMMAND, 50, 6)?;
        let wheel = |start| {
            let raw = self.get_signed(start, 16) as i16;
            if raw.unsigned_abs() > WHEEL_RAW_MAX as u16 {
                Err(CanError::WheelOutOfRange(raw))
            } else {
                Ok(raw)
            }
        };
        let action = self.get(32, 8) as u8;
        if usize::from(action) >= N_ACTIONS && action != ACTION_NONE {
            return Err(CanError::ActionOutOfRange(action));
        }
        Ok(WheelCommandFrame {
            left: wheel(0)?,
            right: wheel(16)?,
            action,
            seq: self.get(40, 8) as u8,
            timeout_stop: self.get(48, 1) == 1,
            saturated: self.get(49, 1) == 1,
            counter: self.get(56, 8) as u8,
        })
    }

    fn controller_status(self) -> Result<ControllerStatus, CanError> {
        self.reserved(id::CONTROLLER_STATUS, 12, 4)?;
        let mode = match self.get(8, 4) as u8 {
            0 => Mode::Waiting,
            1 => Mode::Running,
            2 => Mode::TimeoutStop,
            m => return Err(CanError::ModeUnknown(m)),
        };
        Ok(ControllerStatus {
            counter: self.get(0, 8) as u8,
            mode,
            scans_used: self.get(16, 16) as u16,
            scans_dropped: self.get(32, 16) as u16,
            frames_malformed: self.get(48, 16) as u16,
        })
    }

    fn controller_faults(self) -> ControllerFaults {
        ControllerFaults {
            scans_mixed: self.get(0, 16) as u16,
            scans_incomplete: self.get(16, 16) as u16,
            segments_out_of_order: self.get(32, 16) as u16,
            timeout_stops: self.get(48, 16) as u16,
        }
    }

    fn lidar_segment(self) -> Result<LidarSegment, CanError> {
        let segment = self.get(8, 4) as u8;
        if usize::from(segment) >= SEGMENT_COUNT {
            return Err(CanError::SegmentIndexOutOfRange(segment));
        }
        let count = self.get(12, 4) as u8;
        if usize::from(count) != SEGMENT_COUNT {
            return Err(CanError::SegmentCountWrong(count));
        }
        Ok(LidarSegment {
            seq: self.get(0, 8) as u8,
            segment,
            ranges_mm: [
                self.get(16, 16) as u16,
                self.get(32, 16) as u16,
                self.get(48, 16) as u16,
            ],
        })
    }

    fn odometry(self) -> Result<Odometry, CanError> {
        let yaw = self.get_signed(40, 16) as i16;
        if yaw.unsigned_abs() > YAW_RAW_MAX as u16 {
            return Err(CanError::YawOutOfRange(yaw));
        }
        Ok(Odometry {
            x: self.get_signed(0, POSITION_BITS) as i32,
            y: self.get_signed(20, POSITION_BITS) as i32,
            yaw,
            seq: self.get(56, 8) as u8,
        })
    }

    fn goal(self) -> Result<Goal, CanError> {
        self.reserved(id::GOAL, 48, 16)?;
        Ok(Goal {
            x: self.get_signed(0, POSITION_BITS) as i32,
            y: self.get_signed(20, POSITION_BITS) as i32,
            goal_id: self.get(40, 8) as u8,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Golden frames generated once by `tools/can/make-golden.py` with cantools from the DBC
    /// (`tools/can/golden-frames.txt`; the Python tests check that file still matches the DBC).
    const GOLDEN: &str = include_str!("../../tools/can/golden-frames.txt");

    fn golden(name: &str) -> (u16, [u8; 8]) {
        for line in GOLDEN.lines() {
            let mut it = line.split_whitespace();
            if it.next() == Some(name) {
                let id =
                    u16::from_str_radix(it.next().unwrap().trim_start_matches("0x"), 16).unwrap();
                let hex = it.next().unwrap();
                let mut bytes = [0u8; 8];
                for (i, b) in bytes.iter_mut().enumerate() {
                    *b = u8::from_str_radix(&hex[2 * i..2 * i + 2], 16).unwrap();
                }
                return (id, bytes);
            }
        }
        panic!("no golden frame {name}");
    }

    /// The same frames as `make-golden.py` builds, written with this codec.
    fn rust_frames() -> [(&'static str, Frame); 10] {
        [
            (
                "wheel_straight",
                Frame::WheelCommand(WheelCommandFrame {
                    left: WheelCommandFrame::wheel_to_raw(0.15 / 0.033),
                    right: WheelCommandFrame::wheel_to_raw(0.15 / 0.033),
                    action: 2,
                    seq: 17,
                    timeout_stop: false,
                    saturated: false,
                    counter: 200,
                }),
            ),
            (
                "wheel_stop",
                Frame::WheelCommand(WheelCommandFrame {
                    left: 0,
                    right: 0,
                    action: ACTION_NONE,
                    seq: 255,
                    timeout_stop: true,
                    saturated: false,
                    counter: 3,
                }),
            ),
            (
                "wheel_turn_saturated",
                Frame::WheelCommand(WheelCommandFrame {
                    left: -WHEEL_RAW_MAX,
                    right: 4000,
                    action: 0,
                    seq: 9,
                    timeout_stop: false,
                    saturated: true,
                    counter: 0,
                }),
            ),
            (
                "status",
                Frame::ControllerStatus(ControllerStatus {
                    counter: 42,
                    mode: Mode::Running,
                    scans_used: 1234,
                    scans_dropped: 7,
                    frames_malformed: 65535,
                }),
            ),
            (
                "faults",
                Frame::ControllerFaults(ControllerFaults {
                    scans_mixed: 1,
                    scans_incomplete: 2,
                    segments_out_of_order: 3,
                    timeout_stops: 40000,
                }),
            ),
            (
                "lidar_seg0",
                Frame::LidarSegment(LidarSegment {
                    seq: 5,
                    segment: 0,
                    ranges_mm: [120, 3500, 0],
                }),
            ),
            (
                "lidar_seg7",
                Frame::LidarSegment(LidarSegment {
                    seq: 255,
                    segment: 7,
                    ranges_mm: [65535, 1, 1999],
                }),
            ),
            (
                "odometry",
                Frame::Odometry(
                    Odometry::from_pose(
                        Pose {
                            x: -1.2345,
                            y: 0.6,
                            yaw: -2.9876,
                        },
                        7,
                    )
                    .unwrap(),
                ),
            ),
            (
                "odometry_extremes",
                Frame::Odometry(Odometry {
                    x: POSITION_RAW_MAX,
                    y: POSITION_RAW_MIN,
                    yaw: YAW_RAW_MAX,
                    seq: 0,
                }),
            ),
            ("goal", Frame::Goal(Goal::from_xy(0.6, -1.1, 3).unwrap())),
        ]
    }

    #[test]
    fn frames_match_cantools_golden_bytes() {
        for (name, frame) in rust_frames() {
            let (id, bytes) = golden(name);
            assert_eq!(frame.id(), id, "{name}");
            assert_eq!(frame.encode(), bytes, "{name}");
            assert_eq!(Frame::decode(id, &bytes), Ok(frame), "{name}");
        }
    }

    #[test]
    fn physical_values_survive_the_bus() {
        let o = Odometry::from_pose(
            Pose {
                x: -1.2345,
                y: 0.6,
                yaw: 1.0,
            },
            1,
        )
        .unwrap();
        assert_eq!(
            o.pose(),
            Pose {
                x: -1.2345,
                y: 0.6,
                yaw: 1.0
            }
        );
        let g = Goal::from_xy(0.6, -1.1, 0).unwrap();
        assert_eq!(g.xy(), (0.6, -1.1));
        let mut ranges = [0.0f32; N_RAYS];
        for (i, r) in ranges.iter_mut().enumerate() {
            *r = 0.1234 * i as f32;
        }
        ranges[5] = f32::NAN;
        ranges[6] = 100.0;
        let segs = LidarSegment::split_scan(9, &ranges);
        assert_eq!(segs[1].ranges_mm, [370, 494, 0]);
        assert_eq!(segs[2].ranges_mm[0], u16::MAX);
        assert_eq!(segs[7].first_ray(), 21);
        assert_eq!(segs[3].ranges_m()[0], 1.111);
    }

    #[test]
    fn wheel_speeds_round_toward_zero_and_stay_within_the_limit() {
        assert_eq!(WheelCommandFrame::wheel_to_raw(1.00024), 4000);
        assert_eq!(WheelCommandFrame::wheel_to_raw(-1.00024), -4000);
        assert_eq!(WheelCommandFrame::wheel_to_raw(8.1), WHEEL_RAW_MAX);
        assert_eq!(WheelCommandFrame::wheel_to_raw(-1e9), -WHEEL_RAW_MAX);
        assert_eq!(WheelCommandFrame::wheel_to_raw(f32::NAN), 0);
        let limit = crate::RobotLimits::BURGER.max_wheel_speed;
        assert!(f32::from(WHEEL_RAW_MAX) / WHEEL_UNITS_PER_RAD_S <= limit);
        assert!(f32::from(WHEEL_RAW_MAX + 1) / WHEEL_UNITS_PER_RAD_S > limit);
    }

    #[test]
    fn malformed_frames_are_errors() {
        let good = Frame::LidarSegment(LidarSegment::default()).encode();
        assert_eq!(Frame::decode(0x201, &good), Err(CanError::IdUnknown(0x201)));
        assert_eq!(
            Frame::decode(id::LIDAR_SEGMENT, &good[..7]),
            Err(CanError::LengthWrong {
                id: id::LIDAR_SEGMENT,
                len: 7
            })
        );
        assert_eq!(
            Frame::decode(id::LIDAR_SEGMENT, &[0; 9]),
            Err(CanError::LengthWrong {
                id: id::LIDAR_SEGMENT,
                len: 9
            })
        );
        let mut bad = good;
        bad[1] = 0x88; // segment 8, count 8
        assert_eq!(
            Frame::decode(id::LIDAR_SEGMENT, &bad),
            Err(CanError::SegmentIndexOutOfRange(8))
        );
        bad[1] = 0x71;
        assert_eq!(
            Frame::decode(id::LIDAR_SEGMENT, &bad),
            Err(CanError::SegmentCountWrong(7))
        );
        let mut odo = Frame::Odometry(Odometry::default()).encode();
        odo[5..7].copy_from_slice(&31417i16.to_le_bytes());
        assert_eq!(
            Frame::decode(id::ODOMETRY, &odo),
            Err(CanError::YawOutOfRange(31417))
        );
        let mut goal = Frame::Goal(Goal::default()).encode();
        goal[7] = 1;
        assert_eq!(
            Frame::decode(id::GOAL, &goal),
            Err(CanError::ReservedBitsSet(id::GOAL))
        );
        let mut cmd = Frame::WheelCommand(WheelCommandFrame::default()).encode();
        cmd[4] = 5;
        assert_eq!(
            Frame::decode(id::WHEEL_COMMAND, &cmd),
            Err(CanError::ActionOutOfRange(5))
        );
        cmd[4] = 0;
        cmd[0..2].copy_from_slice(&(-32327i16).to_le_bytes());
        assert_eq!(
            Frame::decode(id::WHEEL_COMMAND, &cmd),
            Err(CanError::WheelOutOfRange(-32327))
        );
        let mut status = Frame::ControllerStatus(ControllerStatus::default()).encode();
        status[1] = 3;
        assert_eq!(
            Frame::decode(id::CONTROLLER_STATUS, &status),
            Err(CanError::ModeUnknown(3))
        );
        assert_eq!(
            Odometry::from_pose(
                Pose {
                    x: 53.0,
                    y: 0.0,
                    yaw: 0.0
                },
                0
            ),
            Err(CanError::EncodeOutOfRange)
        );
        assert_eq!(
            Goal::from_xy(f32::NAN, 0.0, 0),
            Err(CanError::EncodeNonFinite)
        );
    }

    #[test]
    fn yaw_is_wrapped_before_encoding() {
        let o = Odometry::from_pose(
            Pose {
                x: 0.0,
                y: 0.0,
                yaw: 3.0 * core::f32::consts::PI,
            },
            0,
        )
        .unwrap();
        assert_eq!(o.yaw, YAW_RAW_MAX);
        let o = Odometry::from_pose(
            Pose {
                x: 0.0,
                y: 0.0,
                yaw: -0.5 - 4.0 * core::f32::consts::PI,
            },
            0,
        )
        .unwrap();
        assert_eq!(o.yaw, -5000);
    }

    proptest! {
        /// Any 8 bytes on any id either decode to a frame that encodes back to the same bytes, or
        /// are an error; never a panic.
        #[test]
        fn decode_is_total_and_exact(id in 0u16..0x800, bytes in any::<[u8; 8]>(), len in 0usize..=8) {
            if let Ok(frame) = Frame::decode(id, &bytes[..len]) {
                prop_assert_eq!(len, 8);
                prop_assert_eq!(frame.id(), id);
                prop_assert_eq!(frame.encode(), bytes);
            }
        }

        #[test]
        fn known_ids_decode_what_they_encode(seq in any::<u8>(), seg in 0u8..8, mm in any::<[u16; 3]>(),
                                             x in -52.0f32..52.0, y in -52.0f32..52.0, yaw in -10.0f32..10.0) {
            let s = Frame::LidarSegment(LidarSegment { seq, segment: seg, ranges_mm: mm });
            prop_assert_eq!(Frame::decode(s.id(), &s.encode()), Ok(s));
            let o = Frame::Odometry(Odometry::from_pose(Pose { x, y, yaw }, seq).unwrap());
            prop_assert_eq!(Frame::decode(o.id(), &o.encode()), Ok(o));
            if let Frame::Odometry(odo) = o {
                let p = odo.pose();
                prop_assert!((p.x - x).abs() <= 0.5e-4 + 1e-5 && (p.y - y).abs() <= 0.5e-4 + 1e-5);
                prop_assert!(libm::fabsf(wrap_angle(p.yaw - yaw)) <= 1e-4);
            }
        }
    }
}
