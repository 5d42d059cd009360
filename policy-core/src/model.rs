//! The model file (`docs/SPEC.md` section 8): reading it without copying the weights, and running
//! the int8 network it holds.
//!
//! # Layout (versions 2 and 3)
//! ```text
//! offset  size  field
//! 0       4     magic  b"TB3Q"                         (MAGIC)
//! 4       2     format version, u16 little-endian: 2 or 3 (FORMAT_VERSION_PAPER, FORMAT_VERSION)
//! 6       4     body length B, u32 little-endian
//! 10      B     body: postcard encoding of the fields below
//! 10+B    4     CRC-32 of bytes 0..10+B, u32 little-endian
//! ```
//! The CRC is CRC-32/ISO-HDLC (zlib's `crc32`: reflected polynomial `0xEDB88320`, initial value
//! and final xor `0xFFFFFFFF`; `crc32(b"123456789") == 0xCBF43926`).
//!
//! The body is postcard's encoding, fields back to back with no tags: integers wider than a byte
//! (u32, enum variant indices, lengths) as unsigned LEB128 varints (7 bits a byte, least
//! significant first, the high bit set on every byte but the last); a u8 as the byte itself; an
//! f32 as 4 little-endian bytes; strings and byte strings as a varint length and the bytes; fixed
//! arrays as their elements, no length. In this order:
//! 1. provenance (str, UTF-8);
//! 2. control period (f32, s);
//! 3. [`ActionTable`]: the linear speed (f32), then the 5 angular velocities (f32);
//! 4. in version 3 only, the state layout (varint: 1 the 36 values with motion,
//!    [`StateLayout::History`]; 2 the 52 values with others' motion, [`StateLayout::Motion`]; 3
//!    the 56 values with others' motion and the last commands, [`StateLayout::MotionCommands`];
//!    0, the paper's 28, is refused there, since a version 2 file is the paper's);
//! 5. [`Normalisation`]: N scales, then N offsets (f32 each; N the layout's length, 28 in version
//!    2);
//! 6. input scale `s_in` (f32);
//! 7. head kind (varint: 0 dueling, 1 plain);
//! 8. the layers `hidden1` (64xN), `hidden2` (128x64) and `head` (6x128: dueling row 0 is V and
//!    rows 1-5 are A; plain rows 0-4 are Q and row 5 is padding, which is checked like the other
//!    rows and not used: the writer stores zeros and a scale of 1.0). A layer is: outputs
//!    (varint), inputs (varint), bytes per weight (u8: 1 int8, 2 12-bit codes as i16), padding (a
//!    byte string of 0-3 zero bytes: its length byte, then the zeros), packed (a byte string: its
//!    length varint, then the row-pair layout of [`crate::quant`]). The padding is the one length
//!    that puts the packed bytes themselves (after their length varint) at a file offset that is a
//!    multiple of 4.
//!
//! The number formats are those of [`crate::quant`]. [`Model::infer`] normalises the state, runs
//! the layers as [`crate::quant`] says and dequantises the head's rows to `out[o]`; the Q values
//! are then `out[0] + out[1 + k] - mean(out[1..6])` for a dueling head ([`dueling_q`]) and
//! `out[k]` for a plain one, and the action is the first largest Q.
//!
//! The writer writes version 2 for the paper's layout, so that those files stay byte for byte what
//! earlier writers made and what firmware built before version 3 reads, and version 3 for any
//! other layout. [`Model::infer`] refuses a state of another layout than the file's.
//!
//! Version 1 (int8 activations and weights, separate value and advantage layers) is no longer read:
//! its 8-bit activations flipped the greedy action on 5% of a trained model's states.
//!
//! [`Model::from_bytes`] checks, in this order: magic, version, length, checksum, body, then every
//! shape, width, alignment, length, weight code, bias, multiplier and scale, so inference
//! afterwards cannot fail and cannot overflow.

use core::fmt;

use crate::action::{ActionTable, N_ACTIONS};
use crate::net::{HIDDEN1, HIDDEN2, HeadKind, Inference, Normalisation, dueling_q};
use crate::quant::{
    BIAS_LIMIT, Codes, Kernel, PackedLayer, SCALE_MAX, WeightWidth, network, quantise_input,
};
use crate::state::STATE_LEN;
use crate::state::{HISTORY_STATE_LEN, MOTION_COMMANDS_STATE_LEN, MOTION_STATE_LEN, StateLayout};

/// First four bytes of every model file.
pub const MAGIC: [u8; 4] = *b"TB3Q";
/// The newest format version: 3 records the state layout. This crate reads 2 and 3.
pub const FORMAT_VERSION: u16 = 3;
/// The version without a layout field (the paper's state), still written for that layout.
pub const FORMAT_VERSION_PAPER: u16 = 2;

/// The version a model of `layout` is written in (see the module docs).
pub const fn format_version(layout: StateLayout) -> u16 {
    match layout {
        StateLayout::Paper => FORMAT_VERSION_PAPER,
        StateLayout::History | StateLayout::Motion | StateLayout::MotionCommands => FORMAT_VERSION,
    }
}
/// Rows of the head layer: the dueling value and five advantages, or five Q values and a padding
/// row.
pub const HEAD_ROWS: usize = 6;
/// Bytes before the body: magic, version, body length.
pub const HEADER_LEN: usize = 10;
/// Bytes after the body: the CRC-32.
pub const CRC_LEN: usize = 4;
/// Flash the Cortex-M7 firmware sets aside for a paper-state model file: 16 KiB of the
/// STM32F746's flash (docs/SPEC.md section 20). Not a limit of the format: the exporter warns past
/// a model's [`M7Budget`].
pub const M7_MODEL_BUDGET: usize = 16 * 1024;

/// What a model may use on the robot's Cortex-M7, by the layout it was trained on (docs/SPEC.md
/// section 20). The TurtleBot3's OpenCR board is an STM32F746: 1 MB of flash, 320 KB of RAM, 216
/// MHz. The paper's model keeps the budget it was built to (16 KiB, 4 KiB, 15,000 instructions:
/// 69 us at 216 MHz); every other layout may use a sixteenth of the flash, a twentieth of the RAM
/// and 100,000 instructions (0.46 ms of a 200 ms period).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct M7Budget {
    /// Bytes of flash for the model file.
    pub flash: usize,
    /// Bytes of RAM for inference: the stack below `main` and the [`Model`] struct.
    pub ram: usize,
    /// Instructions per full inference (state, network, argmax).
    pub instructions: u32,
}

impl M7Budget {
    /// The budget of a model on states of `layout`.
    pub const fn of(layout: StateLayout) -> Self {
        match layout {
            StateLayout::Paper => Self {
                flash: M7_MODEL_BUDGET,
                ram: 4 * 1024,
                instructions: 15_000,
            },
            StateLayout::History | StateLayout::Motion | StateLayout::MotionCommands => Self {
                flash: 64 * 1024,
                ram: 16 * 1024,
                instructions: 100_000,
            },
        }
    }
}

/// The layers of a model, as named in errors.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum LayerId {
    /// First hidden layer, 64xN (N the state layout's length).
    Hidden1,
    /// Second hidden layer, 128x64.
    Hidden2,
    /// The head, 6x128 (dueling: value and advantages; plain: Q values and a padding row).
    Head,
}

impl LayerId {
    /// The shape this layer must have in a model of `layout`.
    pub const fn shape(self, layout: StateLayout) -> Shape {
        let (outputs, inputs) = match self {
            Self::Hidden1 => (HIDDEN1, layout.state_len()),
            Self::Hidden2 => (HIDDEN2, HIDDEN1),
            Self::Head => (HEAD_ROWS, HIDDEN2),
        };
        Shape {
            outputs: outputs as u32,
            inputs: inputs as u32,
        }
    }

    /// Lower-case name, as in the format description.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Hidden1 => "hidden1",
            Self::Hidden2 => "hidden2",
            Self::Head => "head",
        }
    }
}

impl fmt::Display for LayerId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Shape of a dense layer, `outputs x inputs`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Shape {
    /// Number of outputs (rows of the weight matrix).
    pub outputs: u32,
    /// Number of inputs (columns).
    pub inputs: u32,
}

impl fmt::Display for Shape {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}x{}", self.outputs, self.inputs)
    }
}

/// Why a model file was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum ModelError {
    /// The input ends inside the header or before the length the header declares.
    Truncated,
    /// The first four bytes are not [`MAGIC`]: not a model file.
    BadMagic,
    /// The format version is neither [`FORMAT_VERSION_PAPER`] nor [`FORMAT_VERSION`].
    UnsupportedVersion {
        /// Version found in the header.
        found: u16,
    },
    /// Bytes follow the checksum.
    TrailingBytes,
    /// The CRC-32 over header and body does not match the stored one.
    ChecksumMismatch {
        /// CRC stored in the file.
        stored: u32,
        /// CRC computed over the bytes read.
        computed: u32,
    },
    /// The body has a correct checksum but does not decode as this version's layout.
    BodyMalformed,
    /// A layer's declared shape is not the network's.
    ShapeMismatch {
        /// The layer.
        layer: LayerId,
        /// Shape the network has.
        expected: Shape,
        /// Shape the file declares.
        found: Shape,
    },
    /// A layer's packed bytes do not have the length its shape and weight width imply.
    TensorLengthMismatch {
        /// The layer.
        layer: LayerId,
    },
    /// A layer's bytes per weight is neither 1 (int8) nor 2 (12-bit codes).
    InvalidWeightWidth {
        /// The layer.
        layer: LayerId,
        /// Bytes per weight found.
        found: u8,
    },
    /// A layer's packed bytes do not start at a multiple of 4 in the file, or its padding is not
    /// 0-3 zero bytes.
    Misaligned {
        /// The layer.
        layer: LayerId,
    },
    /// A weight code is beyond its width's range (int8 -128, or a 12-bit code past +-2047).
    WeightOutOfRange {
        /// The layer.
        layer: LayerId,
    },
    /// A requantisation multiplier is not positive, or a head scale is not finite, positive and
    /// at most [`SCALE_MAX`].
    InvalidScale {
        /// The layer.
        layer: LayerId,
    },
    /// The input scale is not a finite, positive, normal f32.
    InvalidInputScale,
    /// A bias is beyond [`BIAS_LIMIT`] in magnitude (it could overflow the accumulator).
    BiasOutOfRange {
        /// The layer.
        layer: LayerId,
    },
    /// An input normalisation scale or offset is not finite.
    InvalidNormalisation,
    /// The state given to [`Model::infer`] is not of the layout the model was trained on.
    StateLayoutMismatch {
        /// The layout the model expects.
        expected: StateLayout,
        /// Number of values given.
        found: usize,
    },
    /// A speed in the action table is not finite.
    InvalidActionTable,
    /// The control period is not finite and positive.
    InvalidControlPeriod,
}

impl fmt::Display for ModelError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        use ModelError::*;
        match self {
            Truncated => f.write_str("model file is truncated"),
            BadMagic => f.write_str("not a model file (bad magic)"),
            UnsupportedVersion { found } => write!(
                f,
                "model format version {found} is not supported (this runtime reads versions \
                 {FORMAT_VERSION_PAPER} and {FORMAT_VERSION})"
            ),
            TrailingBytes => f.write_str("bytes follow the end of the model file"),
            ChecksumMismatch { stored, computed } => write!(
                f,
                "model file checksum mismatch (stored {stored:#010x}, computed {computed:#010x})"
            ),
            BodyMalformed => f.write_str("model body does not decode"),
            ShapeMismatch {
                layer,
                expected,
                found,
            } => write!(f, "layer {layer} has shape {found}, expected {expected}"),
            TensorLengthMismatch { layer } => {
                write!(f, "layer {layer}: packed length does not match its shape")
            }
            InvalidWeightWidth { layer, found } => write!(
                f,
                "layer {layer}: {found} bytes per weight is not supported (1 or 2)"
            ),
            Misaligned { layer } => {
                write!(f, "layer {layer}: packed weights are not 4-byte aligned")
            }
            WeightOutOfRange { layer } => write!(f, "layer {layer}: weight code out of range"),
            InvalidScale { layer } => write!(f, "layer {layer}: scale or multiplier out of range"),
            InvalidInputScale => f.write_str("input scale out of range"),
            BiasOutOfRange { layer } => write!(f, "layer {layer}: bias out of range"),
            InvalidNormalisation => f.write_str("input normalisation is not finite"),
            StateLayoutMismatch { expected, found } => write!(
                f,
                "the model expects the {expected} state, got {found} values (train and run with \
                 the same --state)"
            ),
            InvalidActionTable => f.write_str("action table is not finite"),
            InvalidControlPeriod => f.write_str("control period is not finite and positive"),
        }
    }
}

impl core::error::Error for ModelError {}

/// The file's checksum: CRC-32/ISO-HDLC, with the `crc` crate's byte-at-a-time implementation
/// (`Table<1>`: one 256-entry table, 1 KiB of flash, built at compile time). The alternatives:
/// `NoTable` (a bit loop, about 8 times the work per byte, to save that 1 KiB) and slice-by-16
/// (`Table<16>`, 16 KiB of tables: as much flash as the model itself, for a check that runs once,
/// when a model is loaded).
const CRC: crc::Crc<u32, crc::Table<1>> =
    crc::Crc::<u32, crc::Table<1>>::new(&crc::CRC_32_ISO_HDLC);

/// CRC-32 (IEEE 802.3, reflected, polynomial 0xEDB88320, as zlib's `crc32`) of `bytes`.
pub fn crc32(bytes: &[u8]) -> u32 {
    CRC.checksum(bytes)
}

/// Serialises a borrowed byte slice as a postcard byte string (varint length, bytes).
fn ser_bytes<S: serde::Serializer>(bytes: &&[u8], s: S) -> Result<S::Ok, S::Error> {
    s.serialize_bytes(bytes)
}

/// One packed layer as stored (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub(crate) struct WireLayer<'a> {
    pub outputs: u32,
    pub inputs: u32,
    pub weight_bytes: u8,
    #[serde(borrow, serialize_with = "ser_bytes")]
    pub padding: &'a [u8],
    #[serde(borrow, serialize_with = "ser_bytes")]
    pub packed: &'a [u8],
}

/// The head kind as stored.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub(crate) enum WireHeadKind {
    Dueling,
    Plain,
}

/// The body's fields before the normalisation (version 3 adds the layout after them).
type WireMeta<'a> = (&'a str, f32, ActionTable);
/// The body's fields after the normalisation: input scale, head kind, the three layers.
type WireTail<'a> = (
    f32,
    WireHeadKind,
    WireLayer<'a>,
    WireLayer<'a>,
    WireLayer<'a>,
);

/// The normalisation as read, its length the layout's.
enum WireNormalisation {
    Paper(Normalisation<STATE_LEN>),
    History(Normalisation<HISTORY_STATE_LEN>),
    Motion(Normalisation<MOTION_STATE_LEN>),
    MotionCommands(Normalisation<MOTION_COMMANDS_STATE_LEN>),
}

/// `$body` on the normalisation and first layer of an [`Input`] of either layout (the two
/// arms differ only in the input width, a const generic).
macro_rules! with_input {
    ($input:expr, |$norm:pat_param, $layer:pat_param| $body:expr) => {
        match $input {
            Input::Paper($norm, $layer) => $body,
            Input::History($norm, $layer) => $body,
            Input::Motion($norm, $layer) => $body,
            Input::MotionCommands($norm, $layer) => $body,
        }
    };
}

/// The first layer and the normalisation in front of it, for each state layout.
#[derive(Clone, Copy, Debug)]
enum Input<'a> {
    Paper(
        Normalisation<STATE_LEN>,
        PackedLayer<'a, STATE_LEN, HIDDEN1>,
    ),
    History(
        Normalisation<HISTORY_STATE_LEN>,
        PackedLayer<'a, HISTORY_STATE_LEN, HIDDEN1>,
    ),
    Motion(
        Normalisation<MOTION_STATE_LEN>,
        PackedLayer<'a, MOTION_STATE_LEN, HIDDEN1>,
    ),
    MotionCommands(
        Normalisation<MOTION_COMMANDS_STATE_LEN>,
        PackedLayer<'a, MOTION_COMMANDS_STATE_LEN, HIDDEN1>,
    ),
}

/// Where a layer's values must lie: hidden layers carry requantisation multipliers, the head
/// dequantisation scales.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Post {
    Multiplier,
    HeadScale,
}

/// Validates one stored layer: shape, width, alignment (`base` is the file's first byte),
/// length, then every weight code, bias and post word.
fn layer<'a, const IN: usize, const OUT: usize>(
    wire: &WireLayer<'a>,
    id: LayerId,
    base: *const u8,
    post: Post,
) -> Result<PackedLayer<'a, IN, OUT>, ModelError> {
    let expected = Shape {
        outputs: OUT as u32,
        inputs: IN as u32,
    };
    let found = Shape {
        outputs: wire.outputs,
        inputs: wire.inputs,
    };
    if found != expected {
        return Err(ModelError::ShapeMismatch {
            layer: id,
            expected,
            found,
        });
    }
    let width =
        WeightWidth::from_bytes(wire.weight_bytes).ok_or(ModelError::InvalidWeightWidth {
            layer: id,
            found: wire.weight_bytes,
        })?;
    let offset = (wire.packed.as_ptr() as usize).wrapping_sub(base as usize);
    if wire.padding.len() > 3 || wire.padding.iter().any(|&b| b != 0) || !offset.is_multiple_of(4) {
        return Err(ModelError::Misaligned { layer: id });
    }
    let packed = PackedLayer::<IN, OUT>::new(width, wire.packed)
        .ok_or(ModelError::TensorLengthMismatch { layer: id })?;
    let code_max = width.code_max();
    for o in 0..OUT {
        if (0..IN).any(|i| packed.weight(o, i).abs() > code_max) {
            return Err(ModelError::WeightOutOfRange { layer: id });
        }
        if packed.bias(o).unsigned_abs() > BIAS_LIMIT as u32 {
            return Err(ModelError::BiasOutOfRange { layer: id });
        }
        let ok = match post {
            Post::Multiplier => i32::from_le_bytes(packed.post(o)) > 0,
            Post::HeadScale => {
                let s = f32::from_le_bytes(packed.post(o));
                s.is_finite() && s > 0.0 && s <= SCALE_MAX
            }
        };
        if !ok {
            return Err(ModelError::InvalidScale { layer: id });
        }
    }
    Ok(packed)
}

/// A validated model borrowing its weights from the file's bytes (a `&'static` flash slice on the
/// robot). Under 480 bytes (the normalisation and references): the weights stay where they are.
#[derive(Clone, Copy, Debug)]
pub struct Model<'a> {
    provenance: &'a str,
    control_period: f32,
    actions: ActionTable,
    input: Input<'a>,
    input_scale: f32,
    head_kind: HeadKind,
    hidden2: PackedLayer<'a, HIDDEN1, HIDDEN2>,
    head: PackedLayer<'a, HIDDEN2, HEAD_ROWS>,
    head_scales: [f32; HEAD_ROWS],
}

/// Splits off the body of a framed file, checking magic, version, length and checksum; returns
/// the version and the body.
fn unframe(bytes: &[u8]) -> Result<(u16, &[u8]), ModelError> {
    let magic_len = bytes.len().min(MAGIC.len());
    if bytes.get(..magic_len) != MAGIC.get(..magic_len) {
        return Err(ModelError::BadMagic);
    }
    let Some((_, rest)) = bytes.split_first_chunk::<4>() else {
        return Err(ModelError::Truncated);
    };
    let Some((version, rest)) = rest.split_first_chunk::<2>() else {
        return Err(ModelError::Truncated);
    };
    let version = u16::from_le_bytes(*version);
    if version != FORMAT_VERSION && version != FORMAT_VERSION_PAPER {
        return Err(ModelError::UnsupportedVersion { found: version });
    }
    let Some((body_len, rest)) = rest.split_first_chunk::<4>() else {
        return Err(ModelError::Truncated);
    };
    // A length that does not even fit a usize cannot be in memory: the input is truncated.
    let body_len =
        usize::try_from(u32::from_le_bytes(*body_len)).map_err(|_| ModelError::Truncated)?;
    let Some((body, rest)) = rest.split_at_checked(body_len) else {
        return Err(ModelError::Truncated);
    };
    let Some((stored, rest)) = rest.split_first_chunk::<CRC_LEN>() else {
        return Err(ModelError::Truncated);
    };
    if !rest.is_empty() {
        return Err(ModelError::TrailingBytes);
    }
    let Some(framed) = bytes.get(..HEADER_LEN + body.len()) else {
        return Err(ModelError::Truncated);
    };
    let stored = u32::from_le_bytes(*stored);
    let computed = crc32(framed);
    if stored != computed {
        return Err(ModelError::ChecksumMismatch { stored, computed });
    }
    Ok((version, body))
}

/// Takes one postcard value off the front of `bytes`.
fn take<'a, T: serde::Deserialize<'a>>(bytes: &'a [u8]) -> Result<(T, &'a [u8]), ModelError> {
    postcard::take_from_bytes::<T>(bytes).map_err(|_| ModelError::BodyMalformed)
}

impl<'a> Model<'a> {
    /// Reads and validates a model file; the weights are borrowed from `bytes`, not copied.
    ///
    /// ```
    /// use policy_core::model::{Model, ModelError};
    /// assert_eq!(Model::from_bytes(b"TB3Q").unwrap_err(), ModelError::Truncated);
    /// assert_eq!(Model::from_bytes(b"ELF\x7f").unwrap_err(), ModelError::BadMagic);
    /// ```
    pub fn from_bytes(bytes: &'a [u8]) -> Result<Self, ModelError> {
        let base = bytes.as_ptr();
        let (version, body) = unframe(bytes)?;
        let ((provenance, control_period, actions), rest) = take::<WireMeta<'a>>(body)?;
        let (layout, rest) = if version == FORMAT_VERSION_PAPER {
            (StateLayout::Paper, rest)
        } else {
            match take::<StateLayout>(rest)? {
                // The paper's layout is written as version 2: one encoding per model.
                (StateLayout::Paper, _) => return Err(ModelError::BodyMalformed),
                other => other,
            }
        };
        // The normalisation's length is the layout's; the first layer's checks follow the tail's.
        let (normalisation, rest) = match layout {
            StateLayout::Paper => {
                let (n, rest) = take::<Normalisation<STATE_LEN>>(rest)?;
                (WireNormalisation::Paper(n), rest)
            }
            StateLayout::History => {
                let (n, rest) = take::<Normalisation<HISTORY_STATE_LEN>>(rest)?;
                (WireNormalisation::History(n), rest)
            }
            StateLayout::Motion => {
                let (n, rest) = take::<Normalisation<MOTION_STATE_LEN>>(rest)?;
                (WireNormalisation::Motion(n), rest)
            }
            StateLayout::MotionCommands => {
                let (n, rest) = take::<Normalisation<MOTION_COMMANDS_STATE_LEN>>(rest)?;
                (WireNormalisation::MotionCommands(n), rest)
            }
        };
        let ((input_scale, head_kind, hidden1, hidden2, head), rest) = take::<WireTail<'a>>(rest)?;
        if !rest.is_empty() {
            return Err(ModelError::BodyMalformed);
        }
        if !(control_period.is_finite() && control_period > 0.0) {
            return Err(ModelError::InvalidControlPeriod);
        }
        if !(actions.linear.is_finite() && actions.angular.iter().all(|w| w.is_finite())) {
            return Err(ModelError::InvalidActionTable);
        }
        let finite = match &normalisation {
            WireNormalisation::Paper(n) => n.is_finite(),
            WireNormalisation::History(n) => n.is_finite(),
            WireNormalisation::Motion(n) => n.is_finite(),
            WireNormalisation::MotionCommands(n) => n.is_finite(),
        };
        if !finite {
            return Err(ModelError::InvalidNormalisation);
        }
        let s = input_scale;
        // 1 / s must be finite too: s normal and not tiny.
        if !(s.is_normal() && s > 0.0 && (1.0 / s).is_finite()) {
            return Err(ModelError::InvalidInputScale);
        }
        let input = match normalisation {
            WireNormalisation::Paper(n) => Input::Paper(
                n,
                layer(&hidden1, LayerId::Hidden1, base, Post::Multiplier)?,
            ),
            WireNormalisation::History(n) => Input::History(
                n,
                layer(&hidden1, LayerId::Hidden1, base, Post::Multiplier)?,
            ),
            WireNormalisation::Motion(n) => Input::Motion(
                n,
                layer(&hidden1, LayerId::Hidden1, base, Post::Multiplier)?,
            ),
            WireNormalisation::MotionCommands(n) => Input::MotionCommands(
                n,
                layer(&hidden1, LayerId::Hidden1, base, Post::Multiplier)?,
            ),
        };
        let hidden2 = layer(&hidden2, LayerId::Hidden2, base, Post::Multiplier)?;
        let head = layer(&head, LayerId::Head, base, Post::HeadScale)?;
        let head_scales = core::array::from_fn(|o| f32::from_le_bytes(head.post(o)));
        Ok(Self {
            provenance,
            control_period,
            actions,
            input,
            input_scale: s,
            head_kind: match head_kind {
                WireHeadKind::Dueling => HeadKind::Dueling,
                WireHeadKind::Plain => HeadKind::Plain,
            },
            hidden2,
            head,
            head_scales,
        })
    }

    /// Greedy action and Q values for a raw state of the model's [`Self::layout`] (as from
    /// [`crate::state::assemble_state`], and [`crate::state::StateHistory::push`] for the state
    /// with motion); the model's normalisation is applied first. Fails only on a state of another
    /// length ([`ModelError::StateLayoutMismatch`]): non-finite inputs are quantised as 0 (NaN) or
    /// saturate (infinities).
    pub fn infer(&self, state: &[f32]) -> Result<Inference, ModelError> {
        let mismatch = || ModelError::StateLayoutMismatch {
            expected: self.layout(),
            found: state.len(),
        };
        let acc = with_input!(&self.input, |norm, hidden1| {
            let state = state.try_into().map_err(|_| mismatch())?;
            self.accumulate(norm, hidden1, state)
        });
        let out: [f32; HEAD_ROWS] = core::array::from_fn(|o| acc[o] as f32 * self.head_scales[o]);
        let q = match self.head_kind {
            HeadKind::Dueling => {
                let advantage: [f32; N_ACTIONS] = core::array::from_fn(|k| out[k + 1]);
                dueling_q(out[0], &advantage)
            }
            HeadKind::Plain => core::array::from_fn(|k| out[k]),
        };
        Ok(Inference::from_q(q))
    }

    /// The head's accumulators for a state of `N` values.
    fn accumulate<const N: usize>(
        &self,
        norm: &Normalisation<N>,
        hidden1: &PackedLayer<'a, N, HIDDEN1>,
        state: &[f32; N],
    ) -> [i32; HEAD_ROWS] {
        let x = norm.apply(state);
        let inv_s = 1.0 / self.input_scale;
        let input = Codes(core::array::from_fn(|i| quantise_input(x[i], inv_s)));
        network((hidden1, &self.hidden2, &self.head), &input)
    }

    /// The state layout the model was trained on (a version 2 file: the paper's).
    pub fn layout(&self) -> StateLayout {
        match self.input {
            Input::Paper(..) => StateLayout::Paper,
            Input::History(..) => StateLayout::History,
            Input::Motion(..) => StateLayout::Motion,
            Input::MotionCommands(..) => StateLayout::MotionCommands,
        }
    }

    /// Whether every layer runs on the `SMLAD` kernel (see [`PackedLayer::uses_dsp_kernel`]):
    /// the firmware checks it, so a model placed at a misaligned address is caught, not slow.
    pub fn uses_dsp_kernel(&self) -> bool {
        let hidden1 = with_input!(&self.input, |_, l| l.uses_dsp_kernel());
        hidden1 && self.hidden2.uses_dsp_kernel() && self.head.uses_dsp_kernel()
    }

    /// The kernel [`Self::infer`] runs the network on ([`crate::quant::network`]): `SMLAD` if
    /// every layer can run on it, else AVX2 on an x86_64 CPU that has it, else the portable one.
    /// The results are the same bits on each.
    pub fn kernel(&self) -> Kernel {
        if self.uses_dsp_kernel() {
            Kernel::Smlad
        } else {
            match self.head.kernel() {
                // Some layer is misaligned: `network` runs all three on the portable kernel.
                Kernel::Smlad => Kernel::Portable,
                other => other,
            }
        }
    }

    /// The first hidden layer's packed bytes, as stored (its shape is the layout's).
    pub fn hidden1_blob(&self) -> &'a [u8] {
        with_input!(&self.input, |_, l| l.blob())
    }

    /// The first hidden layer of a paper-layout model (`None` for another layout).
    pub fn hidden1(&self) -> Option<&PackedLayer<'a, STATE_LEN, HIDDEN1>> {
        match &self.input {
            Input::Paper(_, l) => Some(l),
            Input::History(..) | Input::Motion(..) | Input::MotionCommands(..) => None,
        }
    }

    /// The second hidden layer, as stored.
    pub fn hidden2(&self) -> &PackedLayer<'a, HIDDEN1, HIDDEN2> {
        &self.hidden2
    }

    /// The head layer, as stored.
    pub fn head(&self) -> &PackedLayer<'a, HIDDEN2, HEAD_ROWS> {
        &self.head
    }

    /// Which head the network has.
    pub fn head_kind(&self) -> HeadKind {
        self.head_kind
    }

    /// The run that made the model (free text written by the trainer).
    pub fn provenance(&self) -> &'a str {
        self.provenance
    }

    /// Seconds between two actions the model was trained for.
    pub fn control_period(&self) -> f32 {
        self.control_period
    }

    /// Linear speed and angular velocity of each action.
    pub fn action_table(&self) -> &ActionTable {
        &self.actions
    }

    /// Input normalisation, applied by [`Self::infer`]: the scales and the offsets, one per
    /// value of the layout's state.
    pub fn normalisation(&self) -> (&[f32], &[f32]) {
        with_input!(&self.input, |n, _| (&n.scale, &n.offset))
    }

    /// The input scale `s_in` (see [`crate::quant`]).
    pub fn input_scale(&self) -> f32 {
        self.input_scale
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn model_is_small_enough_for_a_firmware_stack() {
        // The motion layout's normalisation (2 x 52 f32) is most of it; the firmware keeps one
        // on its stack, within the 16 KiB of RAM a model may use (docs/SPEC.md section 20).
        assert!(core::mem::size_of::<Model<'static>>() <= 1024);
    }

    #[test]
    fn crc_matches_the_standard_check_value() {
        assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
        assert_eq!(crc32(b""), 0);
    }

    #[test]
    fn display_names_what_failed() {
        let e = ModelError::ShapeMismatch {
            layer: LayerId::Hidden2,
            expected: LayerId::Hidden2.shape(StateLayout::Paper),
            found: Shape {
                outputs: 128,
                inputs: 63,
            },
        };
        assert_eq!(
            e.to_string(),
            "layer hidden2 has shape 128x63, expected 128x64"
        );
        assert_eq!(
            ModelError::UnsupportedVersion { found: 7 }.to_string(),
            "model format version 7 is not supported (this runtime reads versions 2 and 3)"
        );
    }
}
