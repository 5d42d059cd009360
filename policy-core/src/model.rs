//! The model file (`SPEC.md` section 8): reading it without copying the weights, and running the
//! int8 network it holds.
//!
//! # Layout (version 1)
//! ```text
//! offset  size  field
//! 0       4     magic  b"TB3Q"                         (MAGIC)
//! 4       2     format version, u16 little-endian      (FORMAT_VERSION)
//! 6       4     body length B, u32 little-endian
//! 10      B     body: postcard encoding of the fields below
//! 10+B    4     CRC-32 (IEEE) of bytes 0..10+B, u32 little-endian
//! ```
//! The body, in postcard's encoding (varints for integers, f32 as 4 little-endian bytes, byte
//! strings as a varint length and the bytes), in this order: provenance (str), control period (f32,
//! s), [`ActionTable`], [`Normalisation`], activation scales `[s_in, s_h1, s_h2]` (f32 each), layer
//! `hidden1` (64x28), layer `hidden2` (128x64), then the head: variant 0 `Dueling` with layers
//! `value` (1x128) and `advantage` (5x128), or variant 1 `Plain` with layer `q` (5x128). A layer is:
//! outputs (varint), inputs (varint), weights (byte string, `outputs * inputs` i8 codes, row-major
//! `(out, in)`), scales (byte string, one f32 LE per output), biases (byte string, one i32 LE per
//! output). The number formats are those of [`crate::quant`].
//!
//! [`Model::from_bytes`] checks, in this order: magic, version, length, checksum, body, then every
//! shape, length, scale and bias, so inference afterwards cannot fail.

use core::fmt;

use crate::action::{ActionTable, N_ACTIONS};
use crate::net::{HIDDEN1, HIDDEN2, HeadKind, Inference, Normalisation, dueling_q};
use crate::quant::{BIAS_LIMIT, QuantLayer, SCALE_PRODUCT_MAX, quantise_input};
use crate::state::STATE_LEN;

/// First four bytes of every model file.
pub const MAGIC: [u8; 4] = *b"TB3Q";
/// The format version this crate reads and writes.
pub const FORMAT_VERSION: u16 = 1;
/// Bytes before the body: magic, version, body length.
pub const HEADER_LEN: usize = 10;
/// Bytes after the body: the CRC-32.
pub const CRC_LEN: usize = 4;

/// The layers of a model, as named in errors.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum LayerId {
    /// First hidden layer, 64x28.
    Hidden1,
    /// Second hidden layer, 128x64.
    Hidden2,
    /// Dueling value head, 1x128.
    Value,
    /// Dueling advantage head, 5x128.
    Advantage,
    /// Plain Q head, 5x128.
    Q,
}

impl LayerId {
    /// The shape this layer must have.
    pub const fn shape(self) -> Shape {
        let (outputs, inputs) = match self {
            Self::Hidden1 => (HIDDEN1, STATE_LEN),
            Self::Hidden2 => (HIDDEN2, HIDDEN1),
            Self::Value => (1, HIDDEN2),
            Self::Advantage | Self::Q => (N_ACTIONS, HIDDEN2),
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
            Self::Value => "value",
            Self::Advantage => "advantage",
            Self::Q => "q",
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
    /// The format version is not [`FORMAT_VERSION`].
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
    /// A layer's weights, scales or biases do not have the length its shape implies.
    TensorLengthMismatch {
        /// The layer.
        layer: LayerId,
    },
    /// A weight scale is not finite and positive, or combined with the activation scales it
    /// leaves the range that keeps inference finite.
    InvalidScale {
        /// The layer.
        layer: LayerId,
    },
    /// An activation scale is not a finite, positive, normal f32.
    InvalidActivationScale {
        /// 0: network input, 1: after hidden1, 2: after hidden2.
        index: u8,
    },
    /// A bias is beyond [`BIAS_LIMIT`] in magnitude (it could overflow the accumulator).
    BiasOutOfRange {
        /// The layer.
        layer: LayerId,
    },
    /// An input normalisation scale or offset is not finite.
    InvalidNormalisation,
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
                "model format version {found} is not supported (this runtime reads version {FORMAT_VERSION})"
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
                write!(f, "layer {layer}: tensor length does not match its shape")
            }
            InvalidScale { layer } => write!(f, "layer {layer}: weight scale out of range"),
            InvalidActivationScale { index } => write!(f, "activation scale {index} out of range"),
            BiasOutOfRange { layer } => write!(f, "layer {layer}: bias out of range"),
            InvalidNormalisation => f.write_str("input normalisation is not finite"),
            InvalidActionTable => f.write_str("action table is not finite"),
            InvalidControlPeriod => f.write_str("control period is not finite and positive"),
        }
    }
}

impl core::error::Error for ModelError {}

/// CRC-32 (IEEE 802.3, reflected, polynomial 0xEDB88320, as zlib's `crc32`) of `bytes`.
pub fn crc32(bytes: &[u8]) -> u32 {
    const TABLE: [u32; 256] = {
        let mut table = [0u32; 256];
        let mut i = 0;
        while i < 256 {
            let mut c = i as u32;
            let mut k = 0;
            while k < 8 {
                c = if c & 1 != 0 {
                    0xEDB8_8320 ^ (c >> 1)
                } else {
                    c >> 1
                };
                k += 1;
            }
            table[i] = c;
            i += 1;
        }
        table
    };
    !bytes.iter().fold(!0u32, |c, &b| {
        TABLE[((c ^ u32::from(b)) & 0xFF) as usize] ^ (c >> 8)
    })
}

/// Serialises a borrowed byte slice as a postcard byte string (varint length, bytes).
fn ser_bytes<S: serde::Serializer>(bytes: &&[u8], s: S) -> Result<S::Ok, S::Error> {
    s.serialize_bytes(bytes)
}

/// One dense layer as stored (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub(crate) struct WireLayer<'a> {
    pub outputs: u32,
    pub inputs: u32,
    #[serde(borrow, serialize_with = "ser_bytes")]
    pub weights: &'a [u8],
    #[serde(borrow, serialize_with = "ser_bytes")]
    pub scales: &'a [u8],
    #[serde(borrow, serialize_with = "ser_bytes")]
    pub bias: &'a [u8],
}

/// The head as stored.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub(crate) enum WireHead<'a> {
    Dueling {
        #[serde(borrow)]
        value: WireLayer<'a>,
        #[serde(borrow)]
        advantage: WireLayer<'a>,
    },
    Plain {
        #[serde(borrow)]
        q: WireLayer<'a>,
    },
}

/// The body as stored.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub(crate) struct WireBody<'a> {
    #[serde(borrow)]
    pub provenance: &'a str,
    pub control_period: f32,
    pub actions: ActionTable,
    pub normalisation: Normalisation,
    pub activation_scales: [f32; 3],
    #[serde(borrow)]
    pub hidden1: WireLayer<'a>,
    #[serde(borrow)]
    pub hidden2: WireLayer<'a>,
    #[serde(borrow)]
    pub head: WireHead<'a>,
}

/// Splits `bytes` into exactly `OUT` chunks of `N` bytes.
fn chunks<const N: usize, const OUT: usize>(
    bytes: &[u8],
    layer: LayerId,
) -> Result<&[[u8; N]; OUT], ModelError> {
    let (rows, rest) = bytes.as_chunks::<N>();
    if !rest.is_empty() {
        return Err(ModelError::TensorLengthMismatch { layer });
    }
    rows.try_into()
        .map_err(|_| ModelError::TensorLengthMismatch { layer })
}

/// Validates one stored layer against the network's shape and the activation scales around it.
fn layer<'a, const IN: usize, const OUT: usize>(
    wire: &WireLayer<'a>,
    id: LayerId,
    s_in: f32,
    s_out: Option<f32>,
) -> Result<QuantLayer<'a, IN, OUT>, ModelError> {
    let expected = id.shape();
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
    let layer = QuantLayer {
        weights: chunks::<IN, OUT>(wire.weights, id)?,
        scales: chunks::<4, OUT>(wire.scales, id)?,
        bias: chunks::<4, OUT>(wire.bias, id)?,
    };
    let ratio = s_out.map(|s_out| s_in / s_out);
    for o in 0..OUT {
        let scale = layer.scale(o);
        let product = scale * s_in;
        let ok = scale.is_finite()
            && scale > 0.0
            && product > 0.0
            && product <= SCALE_PRODUCT_MAX
            && ratio.is_none_or(|r| {
                let m = scale * r;
                m.is_finite() && m > 0.0
            });
        if !ok {
            return Err(ModelError::InvalidScale { layer: id });
        }
    }
    if layer
        .bias
        .iter()
        .any(|b| i32::from_le_bytes(*b).unsigned_abs() > BIAS_LIMIT as u32)
    {
        return Err(ModelError::BiasOutOfRange { layer: id });
    }
    Ok(layer)
}

#[derive(Clone, Copy, Debug)]
enum QuantHead<'a> {
    Dueling {
        value: QuantLayer<'a, HIDDEN2, 1>,
        advantage: QuantLayer<'a, HIDDEN2, N_ACTIONS>,
    },
    Plain {
        q: QuantLayer<'a, HIDDEN2, N_ACTIONS>,
    },
}

/// A validated int8 model borrowing its weights from the file's bytes (a `&'static` flash slice
/// on the robot). Under 400 bytes (the normalisation and references): the weights stay where they
/// are.
#[derive(Clone, Copy, Debug)]
pub struct Model<'a> {
    provenance: &'a str,
    control_period: f32,
    actions: ActionTable,
    normalisation: Normalisation,
    activation_scales: [f32; 3],
    hidden1: QuantLayer<'a, STATE_LEN, HIDDEN1>,
    hidden2: QuantLayer<'a, HIDDEN1, HIDDEN2>,
    head: QuantHead<'a>,
}

/// Splits off the body of a framed file, checking magic, version, length and checksum.
fn unframe(bytes: &[u8]) -> Result<&[u8], ModelError> {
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
    if version != FORMAT_VERSION {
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
    Ok(body)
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
        let body = unframe(bytes)?;
        let (wire, rest) = postcard::take_from_bytes::<WireBody<'a>>(body)
            .map_err(|_| ModelError::BodyMalformed)?;
        if !rest.is_empty() {
            return Err(ModelError::BodyMalformed);
        }
        Self::from_wire(&wire)
    }

    fn from_wire(wire: &WireBody<'a>) -> Result<Self, ModelError> {
        if !(wire.control_period.is_finite() && wire.control_period > 0.0) {
            return Err(ModelError::InvalidControlPeriod);
        }
        let actions = &wire.actions;
        if !(actions.linear.is_finite() && actions.angular.iter().all(|w| w.is_finite())) {
            return Err(ModelError::InvalidActionTable);
        }
        if !wire.normalisation.is_finite() {
            return Err(ModelError::InvalidNormalisation);
        }
        for (index, s) in (0u8..).zip(wire.activation_scales) {
            if !(s.is_normal() && s > 0.0) {
                return Err(ModelError::InvalidActivationScale { index });
            }
        }
        let [s0, s1, s2] = wire.activation_scales;
        let hidden1 = layer(&wire.hidden1, LayerId::Hidden1, s0, Some(s1))?;
        let hidden2 = layer(&wire.hidden2, LayerId::Hidden2, s1, Some(s2))?;
        let head = match &wire.head {
            WireHead::Dueling { value, advantage } => QuantHead::Dueling {
                value: layer(value, LayerId::Value, s2, None)?,
                advantage: layer(advantage, LayerId::Advantage, s2, None)?,
            },
            WireHead::Plain { q } => QuantHead::Plain {
                q: layer(q, LayerId::Q, s2, None)?,
            },
        };
        Ok(Self {
            provenance: wire.provenance,
            control_period: wire.control_period,
            actions: wire.actions,
            normalisation: wire.normalisation,
            activation_scales: wire.activation_scales,
            hidden1,
            hidden2,
            head,
        })
    }

    /// Greedy action and Q values for a raw 28-value state (as from
    /// [`crate::state::assemble_state`]); the model's normalisation is applied first. Never fails:
    /// non-finite inputs are quantised as 0 (NaN) or saturate (infinities).
    pub fn infer(&self, state: &[f32; STATE_LEN]) -> Inference {
        let x = self.normalisation.apply(state);
        let [s0, s1, s2] = self.activation_scales;
        let inv_s0 = 1.0 / s0;
        let input: [i8; STATE_LEN] = core::array::from_fn(|i| quantise_input(x[i], inv_s0));
        let h1 = self.hidden1.forward_relu(&input, s0, s1);
        let h2 = self.hidden2.forward_relu(&h1, s1, s2);
        let q = match &self.head {
            QuantHead::Dueling { value, advantage } => {
                let [v] = value.forward_linear(&h2, s2);
                dueling_q(v, &advantage.forward_linear(&h2, s2))
            }
            QuantHead::Plain { q } => q.forward_linear(&h2, s2),
        };
        Inference::from_q(q)
    }

    /// Which head the network has.
    pub fn head_kind(&self) -> HeadKind {
        match self.head {
            QuantHead::Dueling { .. } => HeadKind::Dueling,
            QuantHead::Plain { .. } => HeadKind::Plain,
        }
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

    /// Input normalisation, applied by [`Self::infer`].
    pub fn normalisation(&self) -> &Normalisation {
        &self.normalisation
    }

    /// Activation scales `[s_in, s_h1, s_h2]` (see [`crate::quant`]).
    pub fn activation_scales(&self) -> [f32; 3] {
        self.activation_scales
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn model_is_small_enough_for_a_firmware_stack() {
        assert!(core::mem::size_of::<Model<'static>>() <= 400);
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
            expected: LayerId::Hidden2.shape(),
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
            "model format version 7 is not supported (this runtime reads version 1)"
        );
    }
}
