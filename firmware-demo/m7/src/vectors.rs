//! The two test vector files the host generator (`gen/`) writes and the firmware embeds. All
//! integers and floats little-endian; every read is checked ([`VectorError`]), nothing panics.
//!
//! `frames.tb3v`: the bus traffic of a replay.
//! ```text
//! offset size  field
//! 0      4     magic b"TB3F"
//! 4      2     version (2)
//! 6      4     n_rx: frames the controller receives
//! 10     4     n_tx: frames the host controller sent in answer
//! 14     20*n  n_rx receive records, then n_tx transmit records (FrameRecord)
//! ```
//! A [`FrameRecord`] (20 bytes): time (u32, us since the replay started), id and flags (u32:
//! bits 0-28 the id, bit 29 extended, bit 30 remote), data length (u8, 0..8), 8 data bytes
//! (unused ones 0), 3 zero bytes.
//!
//! `states.tb3s`: raw inputs of single inferences and the action the host chose.
//! ```text
//! 0      4     magic b"TB3S"
//! 4      2     version (2)
//! 6      4     n
//! 10     120*n StateRecord: 24 ranges (f32, m), pose x, y, yaw (f32), goal x, y (f32),
//!              action (u8), fresh (u8: 1 where the controller starts its state history over,
//!              else 0), 2 zero bytes
//! ```
//! Version 2 added `fresh` (the state with motion, docs/SPEC.md section 10) to a byte that was
//! zero.

use core::fmt;

use policy_core::{N_RAYS, Pose};

use crate::memcan::BusFrame;

/// Magic of the frames file.
pub const FRAMES_MAGIC: [u8; 4] = *b"TB3F";
/// Magic of the states file.
pub const STATES_MAGIC: [u8; 4] = *b"TB3S";
/// Version of both formats.
pub const VERSION: u16 = 2;
/// Bytes before the records of the frames file.
pub const FRAMES_HEADER_LEN: usize = 14;
/// Bytes before the records of the states file.
pub const STATES_HEADER_LEN: usize = 10;
/// Bytes of one [`FrameRecord`].
pub const FRAME_RECORD_LEN: usize = 20;
/// Bytes of one [`StateRecord`].
pub const STATE_RECORD_LEN: usize = 120;

const EXTENDED_BIT: u32 = 1 << 29;
const REMOTE_BIT: u32 = 1 << 30;
const ID_MASK: u32 = (1 << 29) - 1;

/// Why a vector file was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum VectorError {
    /// The magic is not the expected one.
    BadMagic,
    /// The version is not [`VERSION`].
    UnsupportedVersion,
    /// The file is shorter or longer than its header says.
    LengthMismatch,
    /// A record has a data length over 8, an id out of range or non-zero padding.
    RecordMalformed,
}

impl fmt::Display for VectorError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::BadMagic => "not a vector file of this kind (bad magic)",
            Self::UnsupportedVersion => "vector file version not supported",
            Self::LengthMismatch => "vector file length does not match its header",
            Self::RecordMalformed => "malformed vector record",
        })
    }
}

impl core::error::Error for VectorError {}

/// One frame on the bus at a time.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FrameRecord {
    /// Microseconds since the replay started.
    pub t_us: u32,
    /// The frame.
    pub frame: BusFrame,
}

impl FrameRecord {
    /// The 20-byte encoding.
    pub fn encode(&self) -> [u8; FRAME_RECORD_LEN] {
        use embedded_can::Frame as _;
        let mut out = [0u8; FRAME_RECORD_LEN];
        let mut id = self.frame.raw_id();
        if self.frame.is_extended() {
            id |= EXTENDED_BIT;
        }
        if self.frame.is_remote_frame() {
            id |= REMOTE_BIT;
        }
        out[0..4].copy_from_slice(&self.t_us.to_le_bytes());
        out[4..8].copy_from_slice(&id.to_le_bytes());
        out[8] = self.frame.dlc() as u8;
        let data = self.frame.data();
        out[9..9 + data.len()].copy_from_slice(data);
        out
    }

    /// Decodes one record.
    pub fn decode(bytes: &[u8; FRAME_RECORD_LEN]) -> Result<Self, VectorError> {
        let (t, rest) = bytes
            .split_first_chunk::<4>()
            .ok_or(VectorError::RecordMalformed)?;
        let (id, rest) = rest
            .split_first_chunk::<4>()
            .ok_or(VectorError::RecordMalformed)?;
        let (&len, rest) = rest.split_first().ok_or(VectorError::RecordMalformed)?;
        let (data, pad) = rest
            .split_first_chunk::<8>()
            .ok_or(VectorError::RecordMalformed)?;
        let id = u32::from_le_bytes(*id);
        let len = usize::from(len);
        let remote = id & REMOTE_BIT != 0;
        let payload = data.get(..len).ok_or(VectorError::RecordMalformed)?;
        let unused_zero = data.get(len..).is_some_and(|u| u.iter().all(|&b| b == 0));
        if !unused_zero
            || pad.iter().any(|&b| b != 0)
            || id & !(ID_MASK | EXTENDED_BIT | REMOTE_BIT) != 0
        {
            return Err(VectorError::RecordMalformed);
        }
        let frame = if remote {
            BusFrame::from_raw(id & ID_MASK, id & EXTENDED_BIT != 0, true, &[0; 8][..len])
        } else {
            BusFrame::from_raw(id & ID_MASK, id & EXTENDED_BIT != 0, false, payload)
        }
        .ok_or(VectorError::RecordMalformed)?;
        if remote && payload.iter().any(|&b| b != 0) {
            return Err(VectorError::RecordMalformed);
        }
        Ok(Self {
            t_us: u32::from_le_bytes(*t),
            frame,
        })
    }
}

/// A validated frames file: the receive and transmit records, decoded on demand.
#[derive(Clone, Copy, Debug)]
pub struct Frames<'a> {
    rx: &'a [[u8; FRAME_RECORD_LEN]],
    tx: &'a [[u8; FRAME_RECORD_LEN]],
}

/// The frames file header for `n_rx` and `n_tx` records.
pub fn frames_header(n_rx: u32, n_tx: u32) -> [u8; FRAMES_HEADER_LEN] {
    let mut h = [0u8; FRAMES_HEADER_LEN];
    h[0..4].copy_from_slice(&FRAMES_MAGIC);
    h[4..6].copy_from_slice(&VERSION.to_le_bytes());
    h[6..10].copy_from_slice(&n_rx.to_le_bytes());
    h[10..14].copy_from_slice(&n_tx.to_le_bytes());
    h
}

fn header(bytes: &[u8], magic: [u8; 4]) -> Result<&[u8], VectorError> {
    let (m, rest) = bytes
        .split_first_chunk::<4>()
        .ok_or(VectorError::BadMagic)?;
    if *m != magic {
        return Err(VectorError::BadMagic);
    }
    let (v, rest) = rest
        .split_first_chunk::<2>()
        .ok_or(VectorError::LengthMismatch)?;
    if u16::from_le_bytes(*v) != VERSION {
        return Err(VectorError::UnsupportedVersion);
    }
    Ok(rest)
}

fn count(bytes: &[u8]) -> Result<(usize, &[u8]), VectorError> {
    let (n, rest) = bytes
        .split_first_chunk::<4>()
        .ok_or(VectorError::LengthMismatch)?;
    let n = usize::try_from(u32::from_le_bytes(*n)).map_err(|_| VectorError::LengthMismatch)?;
    Ok((n, rest))
}

impl<'a> Frames<'a> {
    /// Checks the header and the length; every record is validated in [`Self::rx`] / [`Self::tx`].
    pub fn parse(bytes: &'a [u8]) -> Result<Self, VectorError> {
        let rest = header(bytes, FRAMES_MAGIC)?;
        let (n_rx, rest) = count(rest)?;
        let (n_tx, rest) = count(rest)?;
        let (records, tail) = rest.as_chunks::<FRAME_RECORD_LEN>();
        if !tail.is_empty() || Some(records.len()) != n_rx.checked_add(n_tx) {
            return Err(VectorError::LengthMismatch);
        }
        let (rx, tx) = records.split_at(n_rx);
        Ok(Self { rx, tx })
    }

    /// The frames the controller receives, in order.
    pub fn rx(&self) -> impl ExactSizeIterator<Item = Result<FrameRecord, VectorError>> + 'a {
        self.rx.iter().map(FrameRecord::decode)
    }

    /// The frames the host controller sent, in order.
    pub fn tx(&self) -> impl ExactSizeIterator<Item = Result<FrameRecord, VectorError>> + 'a {
        self.tx.iter().map(FrameRecord::decode)
    }
}

/// The raw inputs of one inference and the host's action.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StateRecord {
    /// Raw ranges (m), as the controller assembled them from the bus.
    pub ranges: [f32; N_RAYS],
    /// Robot pose.
    pub pose: Pose,
    /// Goal position (m).
    pub goal: (f32, f32),
    /// The action the host `policy-core` chose.
    pub action: u8,
    /// Whether the controller's state history starts over at this scan (the first scan, and the
    /// first after a lost scan, a stop for a missing pose or the safety stop).
    pub fresh: bool,
}

impl StateRecord {
    /// The 120-byte encoding.
    pub fn encode(&self) -> [u8; STATE_RECORD_LEN] {
        let mut out = [0u8; STATE_RECORD_LEN];
        let values = self.ranges.iter().copied().chain([
            self.pose.x,
            self.pose.y,
            self.pose.yaw,
            self.goal.0,
            self.goal.1,
        ]);
        for (chunk, v) in out.chunks_exact_mut(4).zip(values) {
            chunk.copy_from_slice(&v.to_le_bytes());
        }
        out[116] = self.action;
        out[117] = u8::from(self.fresh);
        out
    }

    /// Decodes one record.
    pub fn decode(bytes: &[u8; STATE_RECORD_LEN]) -> Result<Self, VectorError> {
        let (floats, tail) = bytes.as_chunks::<4>();
        let f = |i: usize| floats.get(i).map_or(f32::NAN, |b| f32::from_le_bytes(*b));
        if tail.is_empty() && bytes[117] <= 1 && bytes[118..].iter().all(|&b| b == 0) {
            Ok(Self {
                ranges: core::array::from_fn(f),
                pose: Pose {
                    x: f(24),
                    y: f(25),
                    yaw: f(26),
                },
                goal: (f(27), f(28)),
                action: bytes[116],
                fresh: bytes[117] == 1,
            })
        } else {
            Err(VectorError::RecordMalformed)
        }
    }
}

/// The states file header for `n` records.
pub fn states_header(n: u32) -> [u8; STATES_HEADER_LEN] {
    let mut h = [0u8; STATES_HEADER_LEN];
    h[0..4].copy_from_slice(&STATES_MAGIC);
    h[4..6].copy_from_slice(&VERSION.to_le_bytes());
    h[6..10].copy_from_slice(&n.to_le_bytes());
    h
}

/// Checks a states file's header and length and returns its records.
pub fn parse_states(
    bytes: &[u8],
) -> Result<impl ExactSizeIterator<Item = Result<StateRecord, VectorError>> + '_, VectorError> {
    let rest = header(bytes, STATES_MAGIC)?;
    let (n, rest) = count(rest)?;
    let (records, tail) = rest.as_chunks::<STATE_RECORD_LEN>();
    if !tail.is_empty() || records.len() != n {
        return Err(VectorError::LengthMismatch);
    }
    Ok(records.iter().map(StateRecord::decode))
}
