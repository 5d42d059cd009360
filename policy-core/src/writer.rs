//! Host-only (feature `writer`): the writer of the model file that [`Model::from_bytes`] reads,
//! and the quantiser ([`quantiser`]) that makes what it writes from a trained [`FloatNetwork`].
//! The layout is in [`crate::model`], the number formats in [`crate::quant`].
//!
//! [`write_model`] runs both: [`quantise`] (the quantiser's default [`QuantConfig`]), then
//! [`encode`], then checks that [`Model::from_bytes`] accepts the file. The dependency goes one
//! way: this module takes the quantiser's output ([`QuantisedNetwork`]) and wraps its errors
//! ([`WriteError::Quantise`]); the quantiser knows nothing of the file or of this module.
//!
//! ```
//! use policy_core::net::{FloatNetwork, HeadKind, Normalisation};
//! use policy_core::writer::{ModelMeta, write_model};
//! use policy_core::{ActionTable, Model};
//!
//! let mut net = FloatNetwork::zeroed(HeadKind::Dueling);
//! net.w1[0][25] = 1.0; // hidden unit 0 follows the goal bearing
//! net.w2[0][0] = 1.0;
//! if let policy_core::net::FloatHead::Dueling { wa, .. } = &mut net.head {
//!     wa[4][0] = 1.0; // turn left hard when the goal is on the left
//! }
//! let norm = Normalisation::default_for_lds01();
//! let mut state = [3.5f32; 28];
//! state[25] = 1.0;
//! let meta = ModelMeta { actions: ActionTable::PAPER, control_period: 0.2, provenance: "doctest" };
//! let bytes = write_model(&net, &norm, &[state], &meta).unwrap();
//! let model = Model::from_bytes(&bytes).unwrap();
//! assert_eq!(model.infer(&state).unwrap().action, 4);
//! assert_eq!(model.provenance(), "doctest");
//! ```

use std::fmt;
use std::vec::Vec;

use crate::action::ActionTable;
use crate::model::{
    CRC_LEN, HEADER_LEN, MAGIC, Model, ModelError, WireHeadKind, crc32, format_version,
};
use crate::net::{FloatNetwork, HeadKind, Normalisation};
use crate::state::StateLayout;

pub mod quantiser;

pub use quantiser::{
    QuantConfig, QuantiseError, QuantisedLayer, QuantisedNetwork, quantise, quantise_with,
};

/// What the file says about the model besides its weights.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ModelMeta<'a> {
    /// The action table the network was trained with.
    pub actions: ActionTable,
    /// Seconds between two actions (0.2 s: docs/SPEC.md section 1).
    pub control_period: f32,
    /// The run that made the model (e.g. run directory and git revision).
    pub provenance: &'a str,
}

/// Why a model could not be written.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum WriteError {
    /// The quantiser refused the network or its calibration states.
    Quantise(QuantiseError),
    /// The body would be longer than the 32-bit length field allows.
    BodyTooLong,
    /// postcard could not serialise the body.
    Encode,
    /// The file written does not load (the model is outside what the format accepts).
    Refused(ModelError),
    /// No state layout has this many values.
    NoStateLayout {
        /// The network's number of inputs.
        inputs: usize,
    },
}

impl fmt::Display for WriteError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        use WriteError::*;
        match self {
            Quantise(e) => write!(f, "cannot quantise the network: {e}"),
            BodyTooLong => f.write_str("model body longer than 4 GiB"),
            Encode => f.write_str("postcard could not encode the model body"),
            Refused(e) => write!(f, "the written model does not load: {e}"),
            NoStateLayout { inputs } => {
                write!(f, "no state layout has {inputs} values (28, 36, 52 or 56)")
            }
        }
    }
}

// No `source()`: the messages already end with the inner error's (callers print `to_string()`).
impl std::error::Error for WriteError {}

impl From<QuantiseError> for WriteError {
    fn from(e: QuantiseError) -> Self {
        Self::Quantise(e)
    }
}

/// Header, body and CRC for a body already encoded.
fn frame(version: u16, body: &[u8]) -> Result<Vec<u8>, WriteError> {
    let body_len = u32::try_from(body.len()).map_err(|_| WriteError::BodyTooLong)?;
    let mut out = Vec::with_capacity(HEADER_LEN + body.len() + CRC_LEN);
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&version.to_le_bytes());
    out.extend_from_slice(&body_len.to_le_bytes());
    out.extend_from_slice(body);
    let crc = crc32(&out);
    out.extend_from_slice(&crc.to_le_bytes());
    Ok(out)
}

/// Encodes a quantised network as a model file, as it is: shapes and values are not checked
/// here ([`write_model`] checks the result by reading it back). The body is postcard's encoding of
/// the fields in order (a struct is its fields back to back), written piecewise so that each
/// layer's padding can be sized to put its packed bytes at a file offset that is a multiple of 4.
pub fn encode<const N: usize>(
    net: &QuantisedNetwork<N>,
    meta: &ModelMeta<'_>,
) -> Result<Vec<u8>, WriteError> {
    fn enc<T: serde::Serialize>(v: &T) -> Result<Vec<u8>, WriteError> {
        postcard::to_allocvec(v).map_err(|_| WriteError::Encode)
    }
    let layout = StateLayout::from_len(N).ok_or(WriteError::NoStateLayout { inputs: N })?;
    let head_kind = match net.head_kind {
        HeadKind::Dueling => WireHeadKind::Dueling,
        HeadKind::Plain => WireHeadKind::Plain,
    };
    let mut body = enc(&(meta.provenance, meta.control_period, meta.actions))?;
    if layout != StateLayout::Paper {
        body.extend(enc(&layout)?);
    }
    body.extend(enc(&(net.normalisation, net.input_scale, head_kind))?);
    for layer in [&net.hidden1, &net.hidden2, &net.head] {
        let packed = layer.pack();
        body.extend(enc(&(
            layer.outputs as u32,
            layer.inputs as u32,
            layer.width.bytes(),
        ))?);
        let packed_len = enc(&(packed.len() as u32))?;
        // The padding's own length (one varint byte) and the packed length come before the data.
        let data_at = HEADER_LEN + body.len() + 1 + packed_len.len();
        let pad = (4 - data_at % 4) % 4;
        body.push(pad as u8);
        body.extend(std::iter::repeat_n(0u8, pad));
        body.extend(packed_len);
        body.extend(packed);
    }
    frame(format_version(layout), &body)
}

/// Quantises `net` (calibrated on `calibration`), writes the model file and checks that
/// [`Model::from_bytes`] accepts it.
pub fn write_model<const N: usize>(
    net: &FloatNetwork<N>,
    norm: &Normalisation<N>,
    calibration: &[[f32; N]],
    meta: &ModelMeta<'_>,
) -> Result<Vec<u8>, WriteError> {
    let bytes = encode(&quantise(net, norm, calibration)?, meta)?;
    Model::from_bytes(&bytes).map_err(WriteError::Refused)?;
    Ok(bytes)
}
