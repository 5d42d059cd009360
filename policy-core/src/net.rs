//! The Q network of `docs/SPEC.md` section 6 in f32: the reference forward pass that the host uses
//! and that the int8 path of [`crate::model`] is tested against.
//!
//! Two heads share the 28-64-128 ReLU trunk:
//! - [`FloatHead::Dueling`] (Duel DQN, PMR-DQN, PER-D2MQN; paper Eq. 3):
//!   `Q(s, a) = V(s) + A(s, a) - mean_a' A(s, a')`;
//! - [`FloatHead::Plain`] (DQN): a 128-5 linear layer.
//!
//! Weights are row-major `(out, in)`, the layout of PyTorch's `nn.Linear.weight`, so a trainer
//! copies tensors in unchanged. The state is normalised by [`Normalisation`] (`x * scale + offset`)
//! before the first layer, on the host and on the robot alike (docs/SPEC.md section 2).

use crate::action::N_ACTIONS;
use crate::state::{
    HISTORY_CHANGE_MAX, IDX_GOAL_BEARING, IDX_GOAL_DISTANCE, IDX_LAST_COMMAND, IDX_MIN_INDEX,
    IDX_MIN_RANGE, MOTION_COMMANDS_STATE_LEN, N_RAYS, STATE_LEN,
};

/// Width of the first hidden layer (docs/SPEC.md section 6).
pub const HIDDEN1: usize = 64;
/// Width of the second hidden layer (docs/SPEC.md section 6).
pub const HIDDEN2: usize = 128;

/// Per-input affine normalisation applied before the first layer: `x[i] * scale[i] + offset[i]`,
/// for states of `N` values (28: the paper's; 36: with motion, [`crate::state::StateLayout`]).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Normalisation<const N: usize = STATE_LEN> {
    /// Multiplier of each state value.
    #[serde(with = "f32_array")]
    pub scale: [f32; N],
    /// Added to each value after scaling.
    #[serde(with = "f32_array")]
    pub offset: [f32; N],
}

/// `[f32; N]` as a serde tuple (postcard: N little-endian f32 back to back, as serde's own
/// arrays, which stop at 32 elements).
mod f32_array {
    use core::fmt;
    use core::marker::PhantomData;
    use serde::de::{Error, SeqAccess, Visitor};
    use serde::ser::SerializeTuple;

    pub fn serialize<S: serde::Serializer, const N: usize>(
        v: &[f32; N],
        s: S,
    ) -> Result<S::Ok, S::Error> {
        let mut t = s.serialize_tuple(N)?;
        for x in v {
            t.serialize_element(x)?;
        }
        t.end()
    }

    pub fn deserialize<'de, D: serde::Deserializer<'de>, const N: usize>(
        d: D,
    ) -> Result<[f32; N], D::Error> {
        struct Floats<const N: usize>(PhantomData<[f32; N]>);
        impl<'de, const N: usize> Visitor<'de> for Floats<N> {
            type Value = [f32; N];
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                write!(f, "{N} f32 values")
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<[f32; N], A::Error> {
                let mut out = [0.0f32; N];
                for (i, v) in out.iter_mut().enumerate() {
                    *v = seq
                        .next_element()?
                        .ok_or_else(|| A::Error::invalid_length(i, &self))?;
                }
                Ok(out)
            }
        }
        d.deserialize_tuple(N, Floats::<N>(PhantomData))
    }
}

impl<const N: usize> Normalisation<N> {
    /// Leaves the state as it is.
    pub const IDENTITY: Self = Self {
        scale: [1.0; N],
        offset: [0.0; N],
    };

    /// Range divisor (m): the LDS-01's maximum range, 3.5 m (docs/SPEC.md section 1). Used for
    /// `r_i`, `d_o`.
    pub const RANGE_MAX: f32 = 3.5;
    /// Goal distance divisor (m): 7.0, longer than any distance inside scenario (c)'s walls (inner
    /// square 4.7 m, diagonal 6.65 m; docs/SPEC.md section 5), so every reachable `d_g` maps into
    /// [0, 1].
    pub const GOAL_DISTANCE_MAX: f32 = 7.0;
    /// Goal bearing divisor (rad): pi, so `theta_g` in (-pi, pi] maps into (-1, 1].
    pub const BEARING_MAX: f32 = core::f32::consts::PI;
    /// Minimum-range index divisor: 23, the last ray index, so `n` maps into [0, 1].
    pub const INDEX_MAX: f32 = (N_RAYS - 1) as f32;

    /// The normalisation the trainer uses for LDS-01 states: every value into [0, 1] (the bearing
    /// into (-1, 1]), no offsets: `r_i / 3.5`, `d_g / 7`, `theta_g / pi`, `d_o / 3.5`, `n / 23`;
    /// the range changes of the state with motion into [-1, 1]: `/ HISTORY_CHANGE_MAX`; the
    /// commands of [`crate::StateLayout::MotionCommands`] as they are.
    pub const fn default_for_lds01() -> Self {
        let mut scale = [1.0 / Self::RANGE_MAX; N];
        let mut i = STATE_LEN;
        while i < N {
            scale[i] = 1.0 / HISTORY_CHANGE_MAX;
            i += 1;
        }
        scale[IDX_GOAL_DISTANCE] = 1.0 / Self::GOAL_DISTANCE_MAX;
        scale[IDX_GOAL_BEARING] = 1.0 / Self::BEARING_MAX;
        scale[IDX_MIN_RANGE] = 1.0 / Self::RANGE_MAX;
        scale[IDX_MIN_INDEX] = 1.0 / Self::INDEX_MAX;
        // The commands of the state with them are already in [-1, 1].
        if N == MOTION_COMMANDS_STATE_LEN {
            let mut i = IDX_LAST_COMMAND;
            while i < N {
                scale[i] = 1.0;
                i += 1;
            }
        }
        Self {
            scale,
            offset: [0.0; N],
        }
    }

    /// The normalised state `x * scale + offset`.
    pub fn apply(&self, state: &[f32; N]) -> [f32; N] {
        core::array::from_fn(|i| state[i] * self.scale[i] + self.offset[i])
    }

    /// Whether every scale and offset is finite (a model file with any other is refused).
    pub fn is_finite(&self) -> bool {
        self.scale.iter().chain(&self.offset).all(|v| v.is_finite())
    }
}

impl<const N: usize> Default for Normalisation<N> {
    fn default() -> Self {
        Self::default_for_lds01()
    }
}

/// Which head a network has.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum HeadKind {
    /// `Q = V + A - mean(A)`, heads V(1) and A(5) (paper Eq. 3).
    Dueling,
    /// One linear layer 128 -> 5 (DQN).
    Plain,
}

/// The output layer(s) of a [`FloatNetwork`]. Weights `(out, in)` as in `nn.Linear`.
#[derive(Clone, Debug, PartialEq)]
// Box-free on purpose: the variants differ by the 128 value weights, and the type is host-only.
#[allow(clippy::large_enum_variant)]
pub enum FloatHead {
    /// Dueling head: `Q = V + A - mean(A)`.
    Dueling {
        /// Value weights, `nn.Linear(128, 1).weight[0]`.
        wv: [f32; HIDDEN2],
        /// Value bias.
        bv: f32,
        /// Advantage weights, `nn.Linear(128, 5).weight`.
        wa: [[f32; HIDDEN2]; N_ACTIONS],
        /// Advantage biases.
        ba: [f32; N_ACTIONS],
    },
    /// Plain head: `Q = wq h + bq`.
    Plain {
        /// Q weights, `nn.Linear(128, 5).weight`.
        wq: [[f32; HIDDEN2]; N_ACTIONS],
        /// Q biases.
        bq: [f32; N_ACTIONS],
    },
}

impl FloatHead {
    /// Which head this is.
    pub fn kind(&self) -> HeadKind {
        match self {
            Self::Dueling { .. } => HeadKind::Dueling,
            Self::Plain { .. } => HeadKind::Plain,
        }
    }
}

/// The f32 Q network: N-64-128 ReLU trunk (N = 28, the paper's state, by default) and a
/// [`FloatHead`]. About 43 KB: meant for the host.
#[derive(Clone, Debug, PartialEq)]
pub struct FloatNetwork<const N: usize = STATE_LEN> {
    /// First layer weights `(64, N)`.
    pub w1: [[f32; N]; HIDDEN1],
    /// First layer biases.
    pub b1: [f32; HIDDEN1],
    /// Second layer weights `(128, 64)`.
    pub w2: [[f32; HIDDEN1]; HIDDEN2],
    /// Second layer biases.
    pub b2: [f32; HIDDEN2],
    /// Output head.
    pub head: FloatHead,
}

/// The result of one inference: the greedy action and the Q values it was chosen from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Inference {
    /// Index of the largest Q value (the first one on ties), `0..N_ACTIONS`.
    pub action: usize,
    /// Q value of each action (for telemetry).
    pub q: [f32; N_ACTIONS],
}

impl Inference {
    /// The greedy action of `q` with `q` kept for telemetry.
    pub fn from_q(q: [f32; N_ACTIONS]) -> Self {
        Self {
            action: argmax(&q),
            q,
        }
    }
}

/// Index of the largest value, the first one on ties. A NaN never replaces the current best, so
/// the result is always in `0..N`.
pub fn argmax<const N: usize>(values: &[f32; N]) -> usize {
    let mut best = 0;
    for (i, v) in values.iter().enumerate().skip(1) {
        if *v > values[best] {
            best = i;
        }
    }
    best
}

/// The dueling combination of paper Eq. 3: `Q = V + A - mean(A)`.
pub fn dueling_q(value: f32, advantage: &[f32; N_ACTIONS]) -> [f32; N_ACTIONS] {
    let mean = advantage.iter().sum::<f32>() / N_ACTIONS as f32;
    core::array::from_fn(|k| value + advantage[k] - mean)
}

/// `w x + b` for one f32 dense layer, weights `(OUT, IN)`.
fn dense<const IN: usize, const OUT: usize>(
    w: &[[f32; IN]; OUT],
    b: &[f32; OUT],
    x: &[f32; IN],
) -> [f32; OUT] {
    core::array::from_fn(|o| b[o] + w[o].iter().zip(x).map(|(w, x)| w * x).sum::<f32>())
}

fn relu<const N: usize>(mut x: [f32; N]) -> [f32; N] {
    for v in &mut x {
        *v = v.max(0.0);
    }
    x
}

/// The inputs of each layer of a [`FloatNetwork`] for one state (used to calibrate the int8 path).
#[cfg(feature = "writer")]
#[derive(Clone, Copy, Debug)]
pub(crate) struct Activations<const N: usize> {
    /// Normalised state (input of layer 1).
    pub input: [f32; N],
    /// ReLU output of layer 1.
    pub hidden1: [f32; HIDDEN1],
    /// ReLU output of layer 2 (input of the head).
    pub hidden2: [f32; HIDDEN2],
}

impl<const N: usize> FloatNetwork<N> {
    /// A network whose weights and biases are all zero, with the given head; a trainer fills it.
    pub fn zeroed(kind: HeadKind) -> Self {
        let head = match kind {
            HeadKind::Dueling => FloatHead::Dueling {
                wv: [0.0; HIDDEN2],
                bv: 0.0,
                wa: [[0.0; HIDDEN2]; N_ACTIONS],
                ba: [0.0; N_ACTIONS],
            },
            HeadKind::Plain => FloatHead::Plain {
                wq: [[0.0; HIDDEN2]; N_ACTIONS],
                bq: [0.0; N_ACTIONS],
            },
        };
        Self {
            w1: [[0.0; N]; HIDDEN1],
            b1: [0.0; HIDDEN1],
            w2: [[0.0; HIDDEN1]; HIDDEN2],
            b2: [0.0; HIDDEN2],
            head,
        }
    }

    #[cfg(feature = "writer")]
    pub(crate) fn activations(&self, norm: &Normalisation<N>, state: &[f32; N]) -> Activations<N> {
        let input = norm.apply(state);
        let hidden1 = relu(dense(&self.w1, &self.b1, &input));
        let hidden2 = relu(dense(&self.w2, &self.b2, &hidden1));
        Activations {
            input,
            hidden1,
            hidden2,
        }
    }

    /// Q values of the 5 actions for a raw (unnormalised) state; `norm` is applied first.
    pub fn forward(&self, norm: &Normalisation<N>, state: &[f32; N]) -> [f32; N_ACTIONS] {
        let h1 = relu(dense(&self.w1, &self.b1, &norm.apply(state)));
        let h = relu(dense(&self.w2, &self.b2, &h1));
        match &self.head {
            FloatHead::Dueling { wv, bv, wa, ba } => {
                let value = bv + wv.iter().zip(&h).map(|(w, x)| w * x).sum::<f32>();
                dueling_q(value, &dense(wa, ba, &h))
            }
            FloatHead::Plain { wq, bq } => dense(wq, bq, &h),
        }
    }

    /// Greedy action and Q values for a raw state (see [`Self::forward`]).
    pub fn infer(&self, norm: &Normalisation<N>, state: &[f32; N]) -> Inference {
        Inference::from_q(self.forward(norm, state))
    }

    /// Whether every weight and bias is finite.
    pub fn is_finite(&self) -> bool {
        let mut trunk = self
            .w1
            .iter()
            .flatten()
            .chain(&self.b1)
            .chain(self.w2.iter().flatten())
            .chain(&self.b2);
        let head_ok = match &self.head {
            FloatHead::Dueling { wv, bv, wa, ba } => wv
                .iter()
                .chain(core::iter::once(bv))
                .chain(wa.iter().flatten())
                .chain(ba)
                .all(|v| v.is_finite()),
            FloatHead::Plain { wq, bq } => wq.iter().flatten().chain(bq).all(|v| v.is_finite()),
        };
        head_ok && trunk.all(|v| v.is_finite())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_normalisation_keeps_the_commands_as_they_are() {
        use crate::state::{MOTION_STATE_LEN, STATE_LEN};
        let n = Normalisation::<MOTION_COMMANDS_STATE_LEN>::default_for_lds01();
        assert!(
            n.scale[STATE_LEN..MOTION_STATE_LEN]
                .iter()
                .all(|&s| s == 2.0)
        );
        assert!(n.scale[IDX_LAST_COMMAND..].iter().all(|&s| s == 1.0));
        let motion = Normalisation::<MOTION_STATE_LEN>::default_for_lds01();
        assert_eq!(n.scale[..MOTION_STATE_LEN], motion.scale[..]);
    }

    #[test]
    fn argmax_takes_first_on_ties_and_ignores_nan() {
        assert_eq!(argmax(&[1.0, 3.0, 3.0, 0.0, 2.0]), 1);
        assert_eq!(argmax(&[0.0; 5]), 0);
        assert_eq!(argmax(&[f32::NAN, 1.0, 2.0, 0.0, 0.0]), 0);
        assert_eq!(argmax(&[0.0, f32::NAN, 2.0, 0.0, 0.0]), 2);
        assert_eq!(argmax(&[-1.0, -2.0, -0.5, -3.0, -0.5]), 2);
    }

    #[test]
    fn dueling_is_eq3() {
        let q = dueling_q(10.0, &[1.0, 2.0, 3.0, 4.0, 5.0]);
        assert_eq!(q, [8.0, 9.0, 10.0, 11.0, 12.0]);
    }

    #[test]
    fn lds01_normalisation_maps_extremes_into_unit_range() {
        let n = Normalisation::default_for_lds01();
        let mut s = [3.5f32; STATE_LEN];
        s[IDX_GOAL_DISTANCE] = 7.0;
        s[IDX_GOAL_BEARING] = core::f32::consts::PI;
        s[IDX_MIN_INDEX] = 23.0;
        let x = n.apply(&s);
        for v in x {
            assert!((v - 1.0).abs() < 1e-6, "{v}");
        }
        s[IDX_GOAL_BEARING] = -1.0;
        assert!((n.apply(&s)[IDX_GOAL_BEARING] + 1.0 / core::f32::consts::PI).abs() < 1e-6);
        // The state with motion: the 28 as above, the changes into [-1, 1].
        let h = Normalisation::<{ crate::state::HISTORY_STATE_LEN }>::default_for_lds01();
        assert_eq!(h.scale[..STATE_LEN], n.scale[..]);
        assert!(
            h.scale[STATE_LEN..]
                .iter()
                .all(|&s| s * HISTORY_CHANGE_MAX == 1.0)
        );
    }

    #[test]
    fn normalisation_encodes_as_n_floats_back_to_back() {
        let n = Normalisation::<36>::default_for_lds01();
        let mut buf = [0u8; 400];
        let bytes = postcard::to_slice(&n, &mut buf).unwrap().to_vec();
        assert_eq!(bytes.len(), 2 * 36 * 4);
        assert_eq!(
            postcard::from_bytes::<Normalisation<36>>(&bytes).unwrap(),
            n
        );
        let paper = Normalisation::<28>::default_for_lds01();
        assert_eq!(
            postcard::to_slice(&paper, &mut buf).unwrap().len(),
            2 * 28 * 4
        );
        assert!(postcard::from_bytes::<Normalisation<36>>(&bytes[..100]).is_err());
    }

    #[test]
    fn forward_matches_hand_computation() {
        // One active path: input 0 -> hidden1 unit 0 -> hidden2 unit 0 -> heads.
        let mut net: FloatNetwork = FloatNetwork::zeroed(HeadKind::Dueling);
        net.w1[0][0] = 2.0;
        net.b1[0] = -1.0;
        net.b1[1] = -5.0; // stays at zero after ReLU
        net.w1[1][0] = 1.0;
        net.w2[0][0] = 3.0;
        net.b2[0] = 0.5;
        if let FloatHead::Dueling { wv, bv, wa, ba } = &mut net.head {
            wv[0] = 1.0;
            *bv = 0.25;
            wa[4][0] = 1.0;
            ba[0] = 1.0;
        }
        let mut s = [0.0f32; STATE_LEN];
        s[0] = 2.0; // h1[0] = 3, h1[1] = 0, h2[0] = 9.5
        let q = net.forward(&Normalisation::IDENTITY, &s);
        // V = 9.75, A = [1, 0, 0, 0, 9.5], mean(A) = 2.1.
        let expect = [
            9.75 + 1.0 - 2.1,
            9.75 - 2.1,
            9.75 - 2.1,
            9.75 - 2.1,
            9.75 + 9.5 - 2.1,
        ];
        for (a, b) in q.iter().zip(expect) {
            assert!((a - b).abs() < 1e-5, "{q:?}");
        }
        assert_eq!(net.infer(&Normalisation::IDENTITY, &s).action, 4);
        // Normalisation is applied before layer 1: halving the input halves h1[0]'s drive.
        let mut half = Normalisation::IDENTITY;
        half.scale[0] = 0.5; // h1[0] = 1, h2[0] = 3.5, V = 3.75, mean(A) = 0.9
        let q = net.forward(&half, &s);
        assert!((q[4] - (3.75 + 3.5 - 0.9)).abs() < 1e-5, "{q:?}");
    }

    #[test]
    fn plain_head_is_linear() {
        let mut net: FloatNetwork = FloatNetwork::zeroed(HeadKind::Plain);
        net.b2[3] = 2.0;
        if let FloatHead::Plain { wq, bq } = &mut net.head {
            wq[1][3] = -1.0;
            bq[2] = 0.5;
        }
        let q = net.forward(&Normalisation::IDENTITY, &[0.0; STATE_LEN]);
        assert_eq!(q, [0.0, -2.0, 0.5, 0.0, 0.0]);
        assert_eq!(net.head.kind(), HeadKind::Plain);
        assert!(net.is_finite());
        net.b1[7] = f32::NAN;
        assert!(!net.is_finite());
    }
}
