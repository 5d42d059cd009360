//! Host-only (feature `writer`): the quantiser that turns a trained [`FloatNetwork`] into int8
//! codes and scales, and the writer of the model file that [`Model::from_bytes`] reads. The
//! number formats are those of [`crate::quant`]; the layout is in [`crate::model`].
//!
//! Calibration: each activation scale is the largest magnitude its layer's input reaches over the
//! calibration states, over 127 (the signed network input) or 255 (the post-ReLU hidden
//! activations), so no calibration state saturates. Weight scales are per output channel,
//! `max_i |w[o][i]| / 127`, raised where needed so the bias fits its i32.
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
//! assert_eq!(model.infer(&state).action, 4);
//! assert_eq!(model.provenance(), "doctest");
//! ```

use std::fmt;
use std::vec::Vec;

use crate::action::ActionTable;
use crate::model::{
    FORMAT_VERSION, MAGIC, Model, ModelError, WireBody, WireHead, WireLayer, crc32,
};
use crate::net::{FloatHead, FloatNetwork, Normalisation};
use crate::quant::{BIAS_LIMIT, HIDDEN_ZERO_POINT, Q_MAX};
use crate::state::STATE_LEN;

/// What the file says about the model besides its weights.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ModelMeta<'a> {
    /// The action table the network was trained with.
    pub actions: ActionTable,
    /// Seconds between two actions (0.2 s: SPEC section 1).
    pub control_period: f32,
    /// The run that made the model (e.g. run directory and git revision).
    pub provenance: &'a str,
}

/// One quantised dense layer (see [`crate::quant`] for the meaning of each number).
#[derive(Clone, Debug, PartialEq)]
pub struct QuantisedLayer {
    /// Number of outputs.
    pub outputs: usize,
    /// Number of inputs.
    pub inputs: usize,
    /// Weight codes, row-major `(outputs, inputs)`.
    pub weights: Vec<i8>,
    /// Per-output weight scales.
    pub scales: Vec<f32>,
    /// Biases in accumulator units, the input zero point folded in.
    pub bias: Vec<i32>,
}

/// The quantised head.
#[derive(Clone, Debug, PartialEq)]
pub enum QuantisedHead {
    /// Dueling: value (1 output) and advantage (5 outputs).
    Dueling {
        /// Value layer.
        value: QuantisedLayer,
        /// Advantage layer.
        advantage: QuantisedLayer,
    },
    /// Plain Q layer (5 outputs).
    Plain {
        /// Q layer.
        q: QuantisedLayer,
    },
}

/// A quantised network with its input normalisation, ready to be written.
#[derive(Clone, Debug, PartialEq)]
pub struct QuantisedNetwork {
    /// Input normalisation.
    pub normalisation: Normalisation,
    /// `[s_in, s_h1, s_h2]`.
    pub activation_scales: [f32; 3],
    /// First hidden layer.
    pub hidden1: QuantisedLayer,
    /// Second hidden layer.
    pub hidden2: QuantisedLayer,
    /// Head.
    pub head: QuantisedHead,
}

/// Why a model could not be written.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum WriteError {
    /// No calibration states were given.
    CalibrationEmpty,
    /// A weight or bias of the network is not finite.
    NonFiniteWeights,
    /// The normalisation has a non-finite scale or offset.
    NonFiniteNormalisation,
    /// A calibration state gives a non-finite activation.
    NonFiniteCalibration,
    /// The body would be longer than the 32-bit length field allows.
    BodyTooLong,
    /// postcard could not serialise the body.
    Encode,
    /// The file written does not load (the model is outside what the format accepts).
    Refused(ModelError),
}

impl fmt::Display for WriteError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        use WriteError::*;
        match self {
            CalibrationEmpty => f.write_str("no calibration states"),
            NonFiniteWeights => f.write_str("the network has non-finite weights"),
            NonFiniteNormalisation => f.write_str("the normalisation is not finite"),
            NonFiniteCalibration => {
                f.write_str("a calibration state gives a non-finite activation")
            }
            BodyTooLong => f.write_str("model body longer than 4 GiB"),
            Encode => f.write_str("postcard could not encode the model body"),
            Refused(e) => write!(f, "the written model does not load: {e}"),
        }
    }
}

impl std::error::Error for WriteError {}

/// Largest bias the quantiser writes before folding in the zero point (which adds at most
/// 128 * 127 * 128 < 2^21), leaving room under [`BIAS_LIMIT`].
const BIAS_WRITE_LIMIT: f32 = (BIAS_LIMIT / 2) as f32;

/// `max / levels`, or 1.0 where that is not a normal f32 (a layer the calibration never drove).
fn activation_scale(max: f32, levels: i32) -> f32 {
    let s = max / levels as f32;
    if s.is_normal() { s } else { 1.0 }
}

fn quantise_layer<const IN: usize, const OUT: usize>(
    w: &[[f32; IN]; OUT],
    b: &[f32; OUT],
    s_in: f32,
    in_zero_point: i32,
) -> QuantisedLayer {
    let mut layer = QuantisedLayer {
        outputs: OUT,
        inputs: IN,
        weights: Vec::with_capacity(OUT * IN),
        scales: Vec::with_capacity(OUT),
        bias: Vec::with_capacity(OUT),
    };
    for (row, &bias) in w.iter().zip(b) {
        let max = row.iter().fold(0.0f32, |m, v| m.max(v.abs()));
        let mut scale = (max / Q_MAX as f32).max(bias.abs() / (s_in * BIAS_WRITE_LIMIT));
        if !scale.is_normal() {
            scale = 1.0; // an all-zero row with a zero bias: any scale will do
        }
        let codes: Vec<i8> = row
            .iter()
            .map(|v| (v / scale).round().clamp(-(Q_MAX as f32), Q_MAX as f32) as i8)
            .collect();
        let code_sum: i32 = codes.iter().map(|&q| i32::from(q)).sum();
        let bias_code = (bias / (scale * s_in))
            .round()
            .clamp(-BIAS_WRITE_LIMIT, BIAS_WRITE_LIMIT) as i32;
        layer.weights.extend_from_slice(&codes);
        layer.scales.push(scale);
        layer.bias.push(bias_code - in_zero_point * code_sum);
    }
    layer
}

/// Quantises `net` with activation scales calibrated on `calibration` (raw states; `norm` is
/// applied to them as the runtime will).
pub fn quantise(
    net: &FloatNetwork,
    norm: &Normalisation,
    calibration: &[[f32; STATE_LEN]],
) -> Result<QuantisedNetwork, WriteError> {
    if calibration.is_empty() {
        return Err(WriteError::CalibrationEmpty);
    }
    if !net.is_finite() {
        return Err(WriteError::NonFiniteWeights);
    }
    if !norm.is_finite() {
        return Err(WriteError::NonFiniteNormalisation);
    }
    let mut max = [0.0f32; 3];
    for state in calibration {
        let a = net.activations(norm, state);
        let mut all = a.input.iter().chain(&a.hidden1).chain(&a.hidden2);
        if !all.all(|v| v.is_finite()) {
            return Err(WriteError::NonFiniteCalibration);
        }
        max[0] = a.input.iter().fold(max[0], |m, v| m.max(v.abs()));
        max[1] = a.hidden1.iter().fold(max[1], |m, &v| m.max(v));
        max[2] = a.hidden2.iter().fold(max[2], |m, &v| m.max(v));
    }
    let s = [
        activation_scale(max[0], Q_MAX),
        activation_scale(max[1], 255),
        activation_scale(max[2], 255),
    ];
    let head = match &net.head {
        FloatHead::Dueling { wv, bv, wa, ba } => QuantisedHead::Dueling {
            value: quantise_layer(&[*wv], &[*bv], s[2], HIDDEN_ZERO_POINT),
            advantage: quantise_layer(wa, ba, s[2], HIDDEN_ZERO_POINT),
        },
        FloatHead::Plain { wq, bq } => QuantisedHead::Plain {
            q: quantise_layer(wq, bq, s[2], HIDDEN_ZERO_POINT),
        },
    };
    Ok(QuantisedNetwork {
        normalisation: *norm,
        activation_scales: s,
        hidden1: quantise_layer(&net.w1, &net.b1, s[0], 0),
        hidden2: quantise_layer(&net.w2, &net.b2, s[1], HIDDEN_ZERO_POINT),
        head,
    })
}

/// Byte buffers of one layer in the file's encoding.
struct LayerBytes {
    outputs: u32,
    inputs: u32,
    weights: Vec<u8>,
    scales: Vec<u8>,
    bias: Vec<u8>,
}

impl LayerBytes {
    fn new(layer: &QuantisedLayer) -> Self {
        Self {
            outputs: layer.outputs as u32,
            inputs: layer.inputs as u32,
            weights: layer.weights.iter().map(|&q| q as u8).collect(),
            scales: layer.scales.iter().flat_map(|s| s.to_le_bytes()).collect(),
            bias: layer.bias.iter().flat_map(|b| b.to_le_bytes()).collect(),
        }
    }

    fn wire(&self) -> WireLayer<'_> {
        WireLayer {
            outputs: self.outputs,
            inputs: self.inputs,
            weights: &self.weights,
            scales: &self.scales,
            bias: &self.bias,
        }
    }
}

/// Header, body and CRC for a body already encoded.
pub(crate) fn frame(version: u16, body: &[u8]) -> Result<Vec<u8>, WriteError> {
    let body_len = u32::try_from(body.len()).map_err(|_| WriteError::BodyTooLong)?;
    let mut out = Vec::with_capacity(crate::model::HEADER_LEN + body.len() + crate::model::CRC_LEN);
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&version.to_le_bytes());
    out.extend_from_slice(&body_len.to_le_bytes());
    out.extend_from_slice(body);
    let crc = crc32(&out);
    out.extend_from_slice(&crc.to_le_bytes());
    Ok(out)
}

/// Encodes a quantised network as a model file, as it is: shapes and scales are not checked
/// here ([`write_model`] checks the result by reading it back).
pub fn encode(net: &QuantisedNetwork, meta: &ModelMeta<'_>) -> Result<Vec<u8>, WriteError> {
    let hidden1 = LayerBytes::new(&net.hidden1);
    let hidden2 = LayerBytes::new(&net.hidden2);
    let (head_a, head_b) = match &net.head {
        QuantisedHead::Dueling { value, advantage } => {
            (LayerBytes::new(value), Some(LayerBytes::new(advantage)))
        }
        QuantisedHead::Plain { q } => (LayerBytes::new(q), None),
    };
    let head = match &head_b {
        Some(advantage) => WireHead::Dueling {
            value: head_a.wire(),
            advantage: advantage.wire(),
        },
        None => WireHead::Plain { q: head_a.wire() },
    };
    let body = WireBody {
        provenance: meta.provenance,
        control_period: meta.control_period,
        actions: meta.actions,
        normalisation: net.normalisation,
        activation_scales: net.activation_scales,
        hidden1: hidden1.wire(),
        hidden2: hidden2.wire(),
        head,
    };
    let body = postcard::to_allocvec(&body).map_err(|_| WriteError::Encode)?;
    frame(FORMAT_VERSION, &body)
}

/// Quantises `net` (calibrated on `calibration`), writes the model file and checks that
/// [`Model::from_bytes`] accepts it.
pub fn write_model(
    net: &FloatNetwork,
    norm: &Normalisation,
    calibration: &[[f32; STATE_LEN]],
    meta: &ModelMeta<'_>,
) -> Result<Vec<u8>, WriteError> {
    let bytes = encode(&quantise(net, norm, calibration)?, meta)?;
    Model::from_bytes(&bytes).map_err(WriteError::Refused)?;
    Ok(bytes)
}
