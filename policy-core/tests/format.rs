//! The model file format, tested in one place: golden bytes (the writer's committed file, and
//! files built byte by byte from the format's description, independent of the writer), writer ->
//! reader round trip, and the error returned for every kind of corrupted input.

mod common;

use common::{Rng, norm, random_states, torch_default};
use policy_core::model::{
    CRC_LEN, FORMAT_VERSION, FORMAT_VERSION_PAPER, HEAD_ROWS, HEADER_LEN, LayerId, MAGIC, Shape,
    crc32,
};
use policy_core::net::{FloatHead, FloatNetwork, HeadKind, Normalisation};
use policy_core::quant::WeightWidth;
use policy_core::writer::{
    ModelMeta, QuantiseError, QuantisedLayer, QuantisedNetwork, WriteError, encode, quantise,
    write_model,
};
use policy_core::{ActionTable, Model, ModelError, STATE_LEN, StateLayout};

const META: ModelMeta<'static> = ModelMeta {
    actions: ActionTable::PAPER,
    control_period: 0.2,
    provenance: "golden",
};

/// A network whose weights follow a formula (no generator), so the golden file can be rebuilt
/// from this source alone.
fn formula_net(kind: HeadKind) -> FloatNetwork {
    let f = |a: usize, b: usize, m: usize| ((a * 31 + b * 17) % m) as f32 / m as f32 - 0.5;
    let mut net = FloatNetwork::zeroed(kind);
    for (o, row) in net.w1.iter_mut().enumerate() {
        for (i, v) in row.iter_mut().enumerate() {
            *v = 0.4 * f(o, i, 23);
        }
        net.b1[o] = 0.1 * f(o, 1, 7);
    }
    for (o, row) in net.w2.iter_mut().enumerate() {
        for (i, v) in row.iter_mut().enumerate() {
            *v = 0.25 * f(o, i, 29);
        }
        net.b2[o] = 0.1 * f(o, 2, 11);
    }
    match &mut net.head {
        FloatHead::Dueling { wv, bv, wa, ba } => {
            for (i, v) in wv.iter_mut().enumerate() {
                *v = 0.2 * f(i, 3, 13);
            }
            *bv = 0.5;
            for (k, row) in wa.iter_mut().enumerate() {
                for (i, v) in row.iter_mut().enumerate() {
                    *v = 0.2 * f(k, i, 19);
                }
                ba[k] = 0.1 * k as f32;
            }
        }
        FloatHead::Plain { wq, bq } => {
            for (k, row) in wq.iter_mut().enumerate() {
                for (i, v) in row.iter_mut().enumerate() {
                    *v = 0.2 * f(k, i, 19);
                }
                bq[k] = 0.1 * k as f32;
            }
        }
    }
    net
}

fn golden_calibration() -> Vec<[f32; STATE_LEN]> {
    (0..4)
        .map(|i| {
            core::array::from_fn(|j| {
                if j < 24 {
                    0.5 + 0.1 * ((i + j) % 30) as f32
                } else {
                    [2.0, 1.0, 0.5, 3.0][j - 24] - 0.3 * i as f32
                }
            })
        })
        .collect()
}

/// The normalisation the golden file stores: the writer maps every input that the calibration
/// never drives negative from `[0, m]` to `[-m, m]` (`m` the largest normalised input magnitude)
/// and keeps the others. In the golden calibration only `d_o` (index 26) goes negative.
fn golden_norm() -> Normalisation {
    let base = norm();
    let cal = golden_calibration();
    let m = cal
        .iter()
        .flat_map(|s| base.apply(s))
        .fold(0.0f32, |m, x| m.max(x.abs()));
    let mut out = base;
    for i in 0..STATE_LEN {
        if cal.iter().all(|s| base.apply(s)[i] >= 0.0) {
            out.scale[i] = 2.0 * base.scale[i];
            out.offset[i] = 2.0 * base.offset[i] - m;
        }
    }
    assert_eq!(out.offset[26], 0.0);
    assert_eq!(out.scale[0], 2.0 / 3.5);
    out
}

fn golden_bytes() -> Vec<u8> {
    write_model(
        &formula_net(HeadKind::Dueling),
        &norm(),
        &golden_calibration(),
        &META,
    )
    .unwrap()
}

/// The golden file. After an intended format change (bump `FORMAT_VERSION`), regenerate it with
/// `POLICY_CORE_BLESS=1 cargo test -p policy-core --test format`, run the tests again (the first run
/// still compares against the old bytes) and review the change.
const GOLDEN: &[u8] = include_bytes!("golden/dueling_v2.tb3q");

#[test]
fn writer_output_matches_golden_file_byte_for_byte() {
    let bytes = golden_bytes();
    if std::env::var_os("POLICY_CORE_BLESS").is_some() {
        std::fs::write(
            concat!(env!("CARGO_MANIFEST_DIR"), "/tests/golden/dueling_v2.tb3q"),
            &bytes,
        )
        .unwrap();
    }
    assert_eq!(bytes.len(), GOLDEN.len());
    let first = bytes.iter().zip(GOLDEN).position(|(a, b)| a != b);
    assert_eq!(first, None, "first differing byte");
}

#[test]
fn golden_header_and_metadata_bytes() {
    // Header: magic, version 2, body length; then the body's first fields in postcard.
    let body_len = (GOLDEN.len() - HEADER_LEN - CRC_LEN) as u32;
    let mut expect = b"TB3Q".to_vec();
    expect.extend_from_slice(&[2, 0]);
    expect.extend_from_slice(&body_len.to_le_bytes());
    expect.push(6); // provenance: varint length, UTF-8
    expect.extend_from_slice(b"golden");
    expect.extend_from_slice(&0.2f32.to_le_bytes()); // control period
    expect.extend_from_slice(&0.15f32.to_le_bytes()); // action table: linear, then 5 angular
    for w in [-1.5f32, -0.75, 0.0, 0.75, 1.5] {
        expect.extend_from_slice(&w.to_le_bytes());
    }
    // The stored normalisation is the trainer's, re-centred by the writer (see `golden_norm`).
    let stored = golden_norm();
    for v in stored.scale {
        expect.extend_from_slice(&v.to_le_bytes());
    }
    for v in stored.offset {
        expect.extend_from_slice(&v.to_le_bytes());
    }
    assert_eq!(&GOLDEN[..expect.len()], &expect[..]);
    // Input scale (f32), head kind 0 (dueling), then hidden1: outputs 64, inputs 28, 2 bytes per
    // weight, padding (varint length p, p zero bytes), packed bytes as a 4096-byte string
    // (varint 0x80 0x20) starting at a multiple of 4.
    let model = Model::from_bytes(GOLDEN).unwrap();
    let at = expect.len();
    assert_eq!(&GOLDEN[at..at + 4], &model.input_scale().to_le_bytes());
    assert_eq!(&GOLDEN[at + 4..at + 8], &[0, 64, 28, 2]);
    let pad = usize::from(GOLDEN[at + 8]);
    assert!(pad <= 3 && GOLDEN[at + 9..at + 9 + pad].iter().all(|&b| b == 0));
    let data = at + 9 + pad + 2;
    assert_eq!(&GOLDEN[data - 2..data], &[0x80, 0x20]);
    assert_eq!(data % 4, 0);
    assert_eq!(&GOLDEN[data..data + 4096], model.hidden1_blob());
    // The trailing CRC covers everything before it.
    let (framed, crc) = GOLDEN.split_at(GOLDEN.len() - CRC_LEN);
    assert_eq!(crc, crc32(framed).to_le_bytes());
}

#[test]
fn golden_file_loads_and_matches_its_f32_network() {
    let model = Model::from_bytes(GOLDEN).unwrap();
    assert_eq!(model.provenance(), "golden");
    assert_eq!(model.control_period(), 0.2);
    assert_eq!(*model.action_table(), ActionTable::PAPER);
    let golden = golden_norm();
    assert_eq!(
        model.normalisation(),
        (&golden.scale[..], &golden.offset[..])
    );
    assert_eq!(model.layout(), StateLayout::Paper);
    assert_eq!(model.head_kind(), HeadKind::Dueling);
    let net = formula_net(HeadKind::Dueling);
    for s in golden_calibration() {
        let q = net.forward(&norm(), &s);
        let qi = model.infer(&s).unwrap().q;
        for (a, b) in q.iter().zip(qi) {
            assert!((a - b).abs() < 0.05, "{q:?} vs {qi:?}");
        }
    }
}

#[test]
fn round_trip_keeps_metadata_and_quantised_network() {
    for kind in [HeadKind::Dueling, HeadKind::Plain] {
        let net = torch_default(&mut Rng::new(11), kind);
        let cal = random_states(12, 200);
        let meta = ModelMeta {
            actions: ActionTable {
                linear: 0.1,
                angular: [-1.0, -0.5, 0.0, 0.5, 1.0],
            },
            control_period: 0.25,
            provenance: "runs/test-42 @ abc123 — ünïcode",
        };
        let q = quantise(&net, &norm(), &cal).unwrap();
        let bytes = encode(&q, &meta).unwrap();
        assert_eq!(bytes, write_model(&net, &norm(), &cal, &meta).unwrap());
        let model = Model::from_bytes(&bytes).unwrap();
        assert_eq!(model.provenance(), meta.provenance);
        assert_eq!(model.control_period(), 0.25);
        assert_eq!(*model.action_table(), meta.actions);
        assert_eq!(model.input_scale(), q.input_scale);
        assert_eq!(model.hidden1_blob(), &q.hidden1.pack()[..]);
        assert_eq!(model.hidden2().blob(), &q.hidden2.pack()[..]);
        assert_eq!(model.head().blob(), &q.head.pack()[..]);
        assert_eq!(model.head_kind(), kind);
        // Zero-copy: the provenance string points into the file's bytes.
        let range = bytes.as_ptr_range();
        assert!(range.contains(&model.provenance().as_ptr()));
    }
}

/// A valid dueling model: the quantised network and its file.
fn valid() -> (QuantisedNetwork, Vec<u8>) {
    let q = quantise(
        &formula_net(HeadKind::Dueling),
        &norm(),
        &golden_calibration(),
    )
    .unwrap();
    let bytes = encode(&q, &META).unwrap();
    (q, bytes)
}

fn refit_crc(bytes: &mut [u8]) {
    let n = bytes.len() - CRC_LEN;
    let crc = crc32(&bytes[..n]);
    bytes[n..].copy_from_slice(&crc.to_le_bytes());
}

/// The two files the refusal tests run on: the golden file (format version 2, the paper's state)
/// and a model on the state with motion (version 3).
fn both_versions() -> [Vec<u8>; 2] {
    [
        valid().1,
        common::history_model_file(HeadKind::Dueling, "golden"),
    ]
}

#[test]
fn every_single_byte_flip_is_refused_with_the_right_error() {
    for bytes in both_versions() {
        every_flip_of(&bytes);
    }
}

fn every_flip_of(bytes: &[u8]) {
    let n = bytes.len();
    for at in 0..n {
        for mask in [0x01u8, 0x80, 0xFF] {
            let mut bad = bytes.to_vec();
            bad[at] ^= mask;
            let err = Model::from_bytes(&bad).unwrap_err();
            let ok = match at {
                0..4 => err == ModelError::BadMagic,
                // A flip to the other version this runtime reads fails the checksum.
                4..6 => match err {
                    ModelError::UnsupportedVersion { found } => {
                        found != FORMAT_VERSION && found != FORMAT_VERSION_PAPER
                    }
                    ModelError::ChecksumMismatch { .. } => matches!(
                        u16::from_le_bytes([bad[4], bad[5]]),
                        FORMAT_VERSION | FORMAT_VERSION_PAPER
                    ),
                    _ => false,
                },
                // A longer declared body runs past the end, a shorter one leaves bytes over.
                6..10 => {
                    let declared = u32::from_le_bytes(bad[6..10].try_into().unwrap()) as usize;
                    let expect = if declared > n - HEADER_LEN - CRC_LEN {
                        ModelError::Truncated
                    } else {
                        ModelError::TrailingBytes
                    };
                    err == expect
                }
                _ => {
                    matches!(err, ModelError::ChecksumMismatch { stored, computed } if stored != computed)
                }
            };
            assert!(ok, "flip {mask:#04x} at byte {at} of {n}: {err:?}");
        }
    }
}

#[test]
fn every_truncation_is_refused_as_truncated() {
    for bytes in both_versions() {
        for len in 0..bytes.len() {
            assert_eq!(
                Model::from_bytes(&bytes[..len]).unwrap_err(),
                ModelError::Truncated,
                "length {len}"
            );
        }
        let mut long = bytes.clone();
        long.push(0);
        assert_eq!(
            Model::from_bytes(&long).unwrap_err(),
            ModelError::TrailingBytes
        );
    }
}

#[test]
fn other_versions_and_magic_are_refused() {
    let (_, bytes) = valid();
    for version in [0u16, 1, 4, 0x0100, u16::MAX] {
        let mut bad = bytes.clone();
        bad[4..6].copy_from_slice(&version.to_le_bytes());
        refit_crc(&mut bad);
        assert_eq!(
            Model::from_bytes(&bad).unwrap_err(),
            ModelError::UnsupportedVersion { found: version }
        );
    }
    let mut bad = bytes.clone();
    bad[..4].copy_from_slice(b"TB3R");
    refit_crc(&mut bad);
    assert_eq!(Model::from_bytes(&bad).unwrap_err(), ModelError::BadMagic);
    assert_eq!(Model::from_bytes(b"").unwrap_err(), ModelError::Truncated);
    assert_eq!(Model::from_bytes(b"TB").unwrap_err(), ModelError::Truncated);
    assert_eq!(
        Model::from_bytes(b"PK\x03\x04").unwrap_err(),
        ModelError::BadMagic
    );
    assert_eq!(MAGIC, *b"TB3Q");
}

#[test]
fn a_well_framed_body_that_does_not_decode_is_malformed() {
    for body in [
        &b""[..],
        &[0xFF; 40][..],
        &bytes_of_valid_body_plus_one()[..],
    ] {
        let mut file = MAGIC.to_vec();
        file.extend_from_slice(&FORMAT_VERSION_PAPER.to_le_bytes());
        file.extend_from_slice(&(body.len() as u32).to_le_bytes());
        file.extend_from_slice(body);
        file.extend_from_slice(&crc32(&file).to_le_bytes());
        assert_eq!(
            Model::from_bytes(&file).unwrap_err(),
            ModelError::BodyMalformed
        );
    }
}

/// The valid body with one byte appended (decodes, but leaves a byte over).
fn bytes_of_valid_body_plus_one() -> Vec<u8> {
    let (_, bytes) = valid();
    let mut body = bytes[HEADER_LEN..bytes.len() - CRC_LEN].to_vec();
    body.push(0);
    body
}

fn refused(q: &QuantisedNetwork, meta: &ModelMeta<'_>) -> ModelError {
    Model::from_bytes(&encode(q, meta).unwrap()).unwrap_err()
}

#[test]
fn wrong_shapes_are_refused_naming_the_layer() {
    let (q, _) = valid();
    let mut bad = q.clone();
    bad.hidden2.inputs = 63;
    bad.hidden2.weights.truncate(128 * 63);
    assert_eq!(
        refused(&bad, &META),
        ModelError::ShapeMismatch {
            layer: LayerId::Hidden2,
            expected: Shape {
                outputs: 128,
                inputs: 64
            },
            found: Shape {
                outputs: 128,
                inputs: 63
            },
        }
    );
    let mut bad = q.clone();
    bad.hidden1.outputs = 65;
    assert!(matches!(
        refused(&bad, &META),
        ModelError::ShapeMismatch {
            layer: LayerId::Hidden1,
            ..
        }
    ));
    // A plain head without its padding row.
    let mut bad = q.clone();
    bad.head.outputs = HEAD_ROWS - 1;
    assert!(matches!(
        refused(&bad, &META),
        ModelError::ShapeMismatch {
            layer: LayerId::Head,
            ..
        }
    ));
    // Right shape, wrong packed lengths.
    for cut in 0..3 {
        let mut bad = q.clone();
        let layer = match cut {
            0 => {
                bad.hidden1.weights.pop();
                LayerId::Hidden1
            }
            1 => {
                bad.hidden2.post.pop();
                LayerId::Hidden2
            }
            _ => {
                bad.head.bias.pop();
                LayerId::Head
            }
        };
        assert_eq!(
            refused(&bad, &META),
            ModelError::TensorLengthMismatch { layer },
            "cut {cut}"
        );
    }
}

/// Where hidden1's layer record starts in a valid file: the bytes `64, 28, 2` (outputs, inputs,
/// bytes per weight), then the padding's length.
fn hidden1_record(bytes: &[u8]) -> usize {
    bytes
        .windows(3)
        .position(|w| w == [64, 28, 2])
        .expect("hidden1 record")
}

/// Re-frames `bytes` after its body was edited in place or resized.
fn reframe(bytes: &mut [u8]) {
    let body_len = (bytes.len() - HEADER_LEN - CRC_LEN) as u32;
    bytes[6..10].copy_from_slice(&body_len.to_le_bytes());
    refit_crc(bytes);
}

#[test]
fn bad_widths_and_misaligned_layers_are_refused() {
    let (_, bytes) = valid();
    let at = hidden1_record(&bytes);
    for (width, want) in [
        (
            3u8,
            ModelError::InvalidWeightWidth {
                layer: LayerId::Hidden1,
                found: 3,
            },
        ),
        (
            0,
            ModelError::InvalidWeightWidth {
                layer: LayerId::Hidden1,
                found: 0,
            },
        ),
        // int8 would need half the bytes.
        (
            1,
            ModelError::TensorLengthMismatch {
                layer: LayerId::Hidden1,
            },
        ),
    ] {
        let mut bad = bytes.clone();
        bad[at + 2] = width;
        refit_crc(&mut bad);
        assert_eq!(Model::from_bytes(&bad).unwrap_err(), want);
    }
    let misaligned = |mut bad: Vec<u8>| {
        reframe(&mut bad);
        assert_eq!(
            Model::from_bytes(&bad).unwrap_err(),
            ModelError::Misaligned {
                layer: LayerId::Hidden1
            }
        );
    };
    // One more padding byte moves the packed bytes off the 4-byte grid (or past 3 bytes).
    let mut bad = bytes.clone();
    bad[at + 3] += 1;
    bad.insert(at + 4, 0);
    misaligned(bad);
    // Nonzero padding.
    let pad = usize::from(bytes[at + 3]);
    let mut bad = bytes.clone();
    if pad > 0 {
        bad[at + 4] = 1;
    } else {
        // No padding byte to spoil: grow the padding by 4 (aligned, but over 3 bytes).
        bad[at + 3] = 4;
        for _ in 0..4 {
            bad.insert(at + 4, 0);
        }
    }
    misaligned(bad);
}

#[test]
fn out_of_range_numbers_are_refused() {
    let (q, _) = valid();
    for m in [0, -1, i32::MIN] {
        let mut bad = q.clone();
        bad.hidden2.post[5] = m.to_le_bytes();
        assert_eq!(
            refused(&bad, &META),
            ModelError::InvalidScale {
                layer: LayerId::Hidden2
            }
        );
    }
    for s in [0.0, -1.0, f32::NAN, f32::INFINITY, 1e30] {
        let mut bad = q.clone();
        bad.head.post[0] = s.to_le_bytes();
        assert_eq!(
            refused(&bad, &META),
            ModelError::InvalidScale {
                layer: LayerId::Head
            }
        );
    }
    for s in [0.0, -1.0, f32::NAN, f32::INFINITY, 1e-40] {
        let mut bad = q.clone();
        bad.input_scale = s; // 1e-40 is subnormal: 1 / s overflows
        assert_eq!(refused(&bad, &META), ModelError::InvalidInputScale, "{s:e}");
    }
    for (layer, code) in [
        (LayerId::Hidden1, 2048i16),
        (LayerId::Hidden1, -2048),
        (LayerId::Hidden2, -128),
    ] {
        let mut bad = q.clone();
        match layer {
            LayerId::Hidden1 => bad.hidden1.weights[100] = code,
            _ => bad.hidden2.weights[4097] = code,
        }
        assert_eq!(
            refused(&bad, &META),
            ModelError::WeightOutOfRange { layer },
            "{code}"
        );
    }
    // The largest codes are fine.
    let mut edge = q.clone();
    edge.hidden1.weights[100] = -2047;
    edge.hidden2.weights[4097] = -127;
    assert!(Model::from_bytes(&encode(&edge, &META).unwrap()).is_ok());
    let mut bad = q.clone();
    bad.hidden1.bias[3] = i32::MIN;
    assert_eq!(
        refused(&bad, &META),
        ModelError::BiasOutOfRange {
            layer: LayerId::Hidden1
        }
    );
    let mut bad = q.clone();
    bad.normalisation.offset[27] = f32::NAN;
    assert_eq!(refused(&bad, &META), ModelError::InvalidNormalisation);
    let mut meta = META;
    meta.actions.angular[2] = f32::INFINITY;
    assert_eq!(refused(&q, &meta), ModelError::InvalidActionTable);
    for period in [0.0, -0.2, f32::NAN] {
        let mut meta = META;
        meta.control_period = period;
        assert_eq!(refused(&q, &meta), ModelError::InvalidControlPeriod);
    }
}

#[test]
fn writer_refuses_what_it_cannot_write() {
    let net = formula_net(HeadKind::Plain);
    assert_eq!(
        write_model(&net, &norm(), &[], &META),
        Err(WriteError::Quantise(QuantiseError::CalibrationEmpty))
    );
    let mut nan = net.clone();
    nan.w2[3][3] = f32::NAN;
    assert_eq!(
        write_model(&nan, &norm(), &golden_calibration(), &META),
        Err(WriteError::Quantise(QuantiseError::NonFiniteWeights))
    );
    let mut meta = META;
    meta.control_period = f32::NAN;
    assert_eq!(
        write_model(&net, &norm(), &golden_calibration(), &meta),
        Err(WriteError::Refused(ModelError::InvalidControlPeriod))
    );
}

// Independent goldens: model files built byte by byte from the format's description (the module
// docs of `policy_core::model` and `policy_core::quant`), with none of the crate's writing code
// (`encode`, `QuantisedLayer::pack`, `quant::pack_layer`, `model::crc32`). They pin the reader
// and the writer to the description rather than to each other.

/// A test-local builder and reader of the documented layout.
mod by_hand {
    /// One layer as the format describes it.
    #[derive(Clone, Debug, PartialEq)]
    pub struct Layer {
        pub outputs: usize,
        pub inputs: usize,
        /// Bytes per weight: 1 (int8) or 2 (12-bit codes as i16).
        pub width: u8,
        /// Codes, row-major `(outputs, inputs)`.
        pub codes: Vec<i32>,
        pub bias: Vec<i32>,
        /// The word after each row: a multiplier (i32 LE) or a head scale (f32 LE).
        pub post: Vec<[u8; 4]>,
    }

    impl Layer {
        /// An all-zero layer with multipliers 1 (the smallest the reader accepts).
        pub fn zero(outputs: usize, inputs: usize, width: u8) -> Self {
            Self {
                outputs,
                inputs,
                width,
                codes: vec![0; outputs * inputs],
                bias: vec![0; outputs],
                post: vec![1i32.to_le_bytes(); outputs],
            }
        }

        /// Sets `w[o][i]`.
        pub fn w(&mut self, o: usize, i: usize, code: i32) -> &mut Self {
            self.codes[o * self.inputs + i] = code;
            self
        }
    }

    /// Everything a file holds.
    #[derive(Clone, Debug, PartialEq)]
    pub struct File {
        pub version: u16,
        pub provenance: String,
        pub control_period: f32,
        pub linear: f32,
        pub angular: [f32; 5],
        /// Version 3 only.
        pub layout: Option<u32>,
        pub scale: Vec<f32>,
        pub offset: Vec<f32>,
        pub input_scale: f32,
        /// 0 dueling, 1 plain.
        pub head_kind: u32,
        pub layers: [Layer; 3],
    }

    /// Unsigned LEB128.
    fn varint(out: &mut Vec<u8>, mut v: usize) {
        while v >= 0x80 {
            out.push(v as u8 | 0x80);
            v >>= 7;
        }
        out.push(v as u8);
    }

    fn f32s(out: &mut Vec<u8>, values: &[f32]) {
        for v in values {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }

    /// CRC-32/ISO-HDLC one bit at a time: reflected polynomial 0xEDB88320, initial value and
    /// final xor 0xFFFFFFFF.
    pub fn crc32(bytes: &[u8]) -> u32 {
        let mut crc = !0u32;
        for &b in bytes {
            crc ^= u32::from(b);
            for _ in 0..8 {
                crc = if crc & 1 == 1 {
                    (crc >> 1) ^ 0xEDB8_8320
                } else {
                    crc >> 1
                };
            }
        }
        !crc
    }

    /// Byte `b` of an int8 group of four holds input `[0, 2, 1, 3][b]`.
    const I8_BYTES: [usize; 4] = [0, 2, 1, 3];

    /// The row-pair layout: per pair both biases, per group of four inputs row 2p's codes then
    /// row 2p+1's, then both post words.
    fn packed(l: &Layer) -> Vec<u8> {
        let mut out = Vec::new();
        for p in 0..l.outputs / 2 {
            let rows = [2 * p, 2 * p + 1];
            for o in rows {
                out.extend_from_slice(&l.bias[o].to_le_bytes());
            }
            for g in 0..l.inputs / 4 {
                for o in rows {
                    let code = |k: usize| l.codes[o * l.inputs + 4 * g + k];
                    match l.width {
                        1 => out.extend(I8_BYTES.map(|k| code(k) as i8 as u8)),
                        _ => (0..4).for_each(|k| out.extend((code(k) as i16).to_le_bytes())),
                    }
                }
            }
            for o in rows {
                out.extend_from_slice(&l.post[o]);
            }
        }
        out
    }

    pub fn build(f: &File) -> Vec<u8> {
        const HEADER: usize = 10;
        let mut body = Vec::new();
        varint(&mut body, f.provenance.len());
        body.extend_from_slice(f.provenance.as_bytes());
        f32s(&mut body, &[f.control_period, f.linear]);
        f32s(&mut body, &f.angular);
        if let Some(layout) = f.layout {
            varint(&mut body, layout as usize);
        }
        f32s(&mut body, &f.scale);
        f32s(&mut body, &f.offset);
        f32s(&mut body, &[f.input_scale]);
        varint(&mut body, f.head_kind as usize);
        for l in &f.layers {
            varint(&mut body, l.outputs);
            varint(&mut body, l.inputs);
            body.push(l.width);
            let data = packed(l);
            let mut len = Vec::new();
            varint(&mut len, data.len());
            // The padding's length byte and the data's length come before the data.
            let pad = (0..4)
                .find(|p| (HEADER + body.len() + 1 + p + len.len()).is_multiple_of(4))
                .unwrap();
            body.push(pad as u8);
            body.extend(std::iter::repeat_n(0, pad));
            body.extend(len);
            body.extend(data);
        }
        let mut file = b"TB3Q".to_vec();
        file.extend_from_slice(&f.version.to_le_bytes());
        file.extend_from_slice(&(body.len() as u32).to_le_bytes());
        file.extend(body);
        let crc = crc32(&file);
        file.extend_from_slice(&crc.to_le_bytes());
        file
    }

    /// Reads a file field by field as the description says (panics where it does not follow it).
    pub fn parse(bytes: &[u8]) -> File {
        let mut at = 0;
        let mut take = |n: usize| {
            at += n;
            &bytes[at - n..at]
        };
        assert_eq!(take(4), b"TB3Q");
        let version = u16::from_le_bytes(take(2).try_into().unwrap());
        let body_len = u32::from_le_bytes(take(4).try_into().unwrap()) as usize;
        assert_eq!(bytes.len(), 10 + body_len + 4);
        let crc = u32::from_le_bytes(bytes[10 + body_len..].try_into().unwrap());
        assert_eq!(crc, crc32(&bytes[..10 + body_len]));
        let mut r = Reader { bytes, at: 10 };
        let provenance = String::from_utf8(r.bytes_field().to_vec()).unwrap();
        let control_period = r.f32();
        let linear = r.f32();
        let angular = std::array::from_fn(|_| r.f32());
        let layout = (version == 3).then(|| r.varint() as u32);
        let n = if layout == Some(1) { 36 } else { 28 };
        let scale = (0..n).map(|_| r.f32()).collect();
        let offset = (0..n).map(|_| r.f32()).collect();
        let input_scale = r.f32();
        let head_kind = r.varint() as u32;
        let layers = std::array::from_fn(|_| r.layer());
        assert_eq!(r.at, 10 + body_len, "the body ends after the head");
        File {
            version,
            provenance,
            control_period,
            linear,
            angular,
            layout,
            scale,
            offset,
            input_scale,
            head_kind,
            layers,
        }
    }

    struct Reader<'a> {
        bytes: &'a [u8],
        at: usize,
    }

    impl<'a> Reader<'a> {
        fn byte(&mut self) -> u8 {
            self.at += 1;
            self.bytes[self.at - 1]
        }
        fn varint(&mut self) -> usize {
            let (mut v, mut shift) = (0, 0);
            loop {
                let b = self.byte();
                v |= usize::from(b & 0x7F) << shift;
                shift += 7;
                if b & 0x80 == 0 {
                    return v;
                }
            }
        }
        fn bytes_field(&mut self) -> &'a [u8] {
            let n = self.varint();
            self.at += n;
            &self.bytes[self.at - n..self.at]
        }
        fn f32(&mut self) -> f32 {
            self.at += 4;
            f32::from_le_bytes(self.bytes[self.at - 4..self.at].try_into().unwrap())
        }
        fn layer(&mut self) -> Layer {
            let (outputs, inputs, width) = (self.varint(), self.varint(), self.byte());
            let padding = self.bytes_field();
            assert!(padding.len() <= 3 && padding.iter().all(|&b| b == 0));
            let data = self.bytes_field();
            let start = data.as_ptr() as usize - self.bytes.as_ptr() as usize;
            assert!(start.is_multiple_of(4), "packed bytes at a multiple of 4");
            let w = usize::from(width);
            let stride = 16 + 2 * inputs * w;
            assert_eq!(data.len(), outputs / 2 * stride);
            let mut l = Layer::zero(outputs, inputs, width);
            for (p, pair) in data.chunks_exact(stride).enumerate() {
                let word = |at: usize| <[u8; 4]>::try_from(&pair[at..at + 4]).unwrap();
                for r in 0..2 {
                    let o = 2 * p + r;
                    l.bias[o] = i32::from_le_bytes(word(4 * r));
                    l.post[o] = word(stride - 8 + 4 * r);
                    for g in 0..inputs / 4 {
                        let group = &pair[8 + (2 * g + r) * 4 * w..][..4 * w];
                        for b in 0..4 {
                            let code = match width {
                                1 => i32::from(group[b] as i8),
                                _ => {
                                    i32::from(i16::from_le_bytes([group[2 * b], group[2 * b + 1]]))
                                }
                            };
                            let i = if width == 1 { I8_BYTES[b] } else { b };
                            l.codes[o * inputs + 4 * g + i] = code;
                        }
                    }
                }
            }
            l
        }
    }
}

fn m(v: i32) -> [u8; 4] {
    v.to_le_bytes()
}

fn s(v: f32) -> [u8; 4] {
    v.to_le_bytes()
}

/// A version 2 file (the paper's 28 values, dueling head, widths 2, 1, 2) whose integer network
/// can be run by hand; the working is beside each row. Few weights are nonzero, placed to catch
/// a wrong group order, a wrong int8 byte order, a wrong row pair and rounding at the halves.
fn hand_v2() -> (by_hand::File, [f32; STATE_LEN], [f32; 5], usize) {
    use by_hand::Layer;
    // Raw state s and normalisation x = s * scale + offset: scale 1 and offset 0 but
    // scale[2] = 0.5 and offset[5] = 1. s_in = 0.5, so q = round(2 x), halves away from zero:
    // s[0] = 2 -> q 4, s[1] = 1 -> 2, s[2] = 4 -> x 2 -> 4, s[5] = -3 -> x -2 -> -4,
    // s[9] = 0.75 -> 1.5 -> 2.
    let mut state = [0.0; STATE_LEN];
    state[0] = 2.0;
    state[1] = 1.0;
    state[2] = 4.0;
    state[5] = -3.0;
    state[9] = 0.75;
    let mut scale = vec![1.0; STATE_LEN];
    scale[2] = 0.5;
    let mut offset = vec![0.0; STATE_LEN];
    offset[5] = 1.0;
    // hidden1, 12-bit codes; h = (acc m + 2^31) >> 32, clamped to [0, 4095].
    let mut h1 = Layer::zero(64, STATE_LEN, 2);
    // acc = 1 + 3*4 - 2*2 + 5*4 = 29; m = 2^30 (1/4): 7.25 + 0.5 -> 7.
    h1.w(0, 0, 3).w(0, 1, -2).w(0, 2, 5);
    (h1.bias[0], h1.post[0]) = (1, m(1 << 30));
    // acc = -2 + 4 + 28 + 2047*2 = 4124; m = 2^31 - 1 (1/2 - 2^-32): 2062.5 - eps -> 2062.
    h1.w(1, 0, 1).w(1, 5, -7).w(1, 9, 2047);
    (h1.bias[1], h1.post[1]) = (-2, m(i32::MAX));
    // acc = 100 - 4 = 96; m = 2^29 (1/8): 12 + 0.5 -> 12.
    h1.w(2, 2, -1);
    (h1.bias[2], h1.post[2]) = (100, m(1 << 29));
    // acc = -2047*4 < 0 -> 0.
    h1.w(3, 0, -2047);
    // h1 = [7, 2062, 12, 0, ...]. hidden2, int8 codes.
    let mut h2 = Layer::zero(128, 64, 1);
    // acc = 5 + 2*7 + 2062 + 3*12 = 2117; m = 2^30: 529.25 + 0.5 -> 529.
    h2.w(0, 0, 2).w(0, 1, 1).w(0, 2, 3);
    (h2.bias[0], h2.post[0]) = (5, m(1 << 30));
    // acc = 3000 - 2062 + 2*12 + 0 = 962; m = 2^31 - 1: 481.5 - eps -> 481.
    h2.w(1, 1, -1).w(1, 2, 2).w(1, 3, 127);
    (h2.bias[1], h2.post[1]) = (3000, m(i32::MAX));
    // acc = -127*7 + 100*12 = 311; m = 2^28 (1/16): 19.4375 + 0.5 -> 19.
    h2.w(5, 0, -127).w(5, 2, 100);
    h2.post[5] = m(1 << 28);
    // acc = 127*2062 = 261874; m = 2^31 - 1: 130937 -> saturates at 4095.
    h2.w(6, 1, 127);
    h2.post[6] = m(i32::MAX);
    // h2 = [529, 481, 0, 0, 0, 19, 4095, 0, ...]. Head, 12-bit codes, out = acc * scale.
    let mut head = Layer::zero(6, 128, 2);
    head.w(0, 0, 10); // V: 4 + 5290 = 5294, * 0.5 = 2647
    (head.bias[0], head.post[0]) = (4, s(0.5));
    head.w(1, 5, 3); // A0: 57, * 1 = 57
    head.post[1] = s(1.0);
    head.w(2, 5, 2); // A1: -20 + 38 = 18, * 0.25 = 4.5
    (head.bias[2], head.post[2]) = (-20, s(0.25));
    head.w(3, 0, -1); // A2: -529, * 1 = -529
    head.post[3] = s(1.0);
    head.w(4, 6, 1); // A3: 5 + 4095 = 4100, * 0.25 = 1025
    (head.bias[4], head.post[4]) = (5, s(0.25));
    head.w(5, 0, 1).w(5, 5, 1); // A4: -3 + 529 + 19 = 545, * 0.5 = 272.5
    (head.bias[5], head.post[5]) = (-3, s(0.5));
    // mean(A) = (57 + 4.5 - 529 + 1025 + 272.5) / 5 = 830 / 5 = 166; Q = 2647 + A - 166.
    let q = [2538.0, 2485.5, 1952.0, 3506.0, 2753.5];
    let file = by_hand::File {
        version: 2,
        provenance: "by hand v2".into(),
        control_period: 0.2,
        linear: 0.15,
        angular: [-1.5, -0.75, 0.0, 0.75, 1.5],
        layout: None,
        scale,
        offset,
        input_scale: 0.5,
        head_kind: 0,
        layers: [h1, h2, head],
    };
    (file, state, q, 3)
}

/// A version 3 file (the 36 values with motion, plain head, widths 1, 2, 1), worked like
/// [`hand_v2`].
fn hand_v3() -> (by_hand::File, [f32; 36], [f32; 5], usize) {
    use by_hand::Layer;
    // scale 1 and offset 0 but scale[30] = 2 and offset[35] = -0.25; s_in = 0.25 (q = 4 x):
    // s[0] = 1 -> q 4; s[30] = 0.375 -> x 0.75 -> 3; s[33] = -0.125 -> -0.5 -> -1 (half away
    // from zero); s[35] = 1 -> x 0.75 -> 3.
    let mut state = [0.0; 36];
    state[0] = 1.0;
    state[30] = 0.375;
    state[33] = -0.125;
    state[35] = 1.0;
    let mut scale = vec![1.0; 36];
    scale[30] = 2.0;
    let mut offset = vec![0.0; 36];
    offset[35] = -0.25;
    // hidden1, int8 codes.
    let mut h1 = Layer::zero(64, 36, 1);
    // acc = 10*3 - 20*(-1) = 50; m = 2^31 - 1: 25.5 - eps -> 25.
    h1.w(0, 30, 10).w(0, 33, -20);
    h1.post[0] = m(i32::MAX);
    // acc = 7 + 100*4 - 127*3 = 26; m = 2^30: 6.5 + 0.5 -> 7 (the half rounds up).
    h1.w(1, 0, 100).w(1, 35, -127);
    (h1.bias[1], h1.post[1]) = (7, m(1 << 30));
    // h1 = [25, 7, 0, ...]. hidden2, 12-bit codes.
    let mut h2 = Layer::zero(128, 64, 2);
    // acc = 4*25 - 3*7 = 79; m = 2^31 - 1: 39.5 - eps -> 39.
    h2.w(0, 0, 4).w(0, 1, -3);
    h2.post[0] = m(i32::MAX);
    // acc = -329 + 2047*7 = 14000; m = 2^29: 1750 + 0.5 -> 1750.
    h2.w(3, 1, 2047);
    (h2.bias[3], h2.post[3]) = (-329, m(1 << 29));
    // h2 = [39, 0, 0, 1750, 0, ...]. Plain head, int8 codes: Q = out[0..5].
    let mut head = Layer::zero(6, 128, 1);
    head.w(0, 0, 1); // 39 * 0.5 = 19.5
    head.post[0] = s(0.5);
    head.w(1, 3, 1); // (-1000 + 1750) * 0.25 = 187.5
    (head.bias[1], head.post[1]) = (-1000, s(0.25));
    head.w(2, 3, -1); // -1750 * 1
    head.post[2] = s(1.0);
    head.post[3] = s(2.0); // bias 5 * 2 = 10
    head.bias[3] = 5;
    head.w(4, 0, 100); // 3900 * 0.0625 = 243.75
    head.post[4] = s(0.0625);
    head.post[5] = s(1.0); // the padding row: zeros, scale 1
    let q = [19.5, 187.5, -1750.0, 10.0, 243.75];
    let file = by_hand::File {
        version: 3,
        provenance: "by hand v3, with motion".into(),
        control_period: 0.25,
        linear: 0.1,
        angular: [-1.0, -0.5, 0.0, 0.5, 1.0],
        layout: Some(1),
        scale,
        offset,
        input_scale: 0.25,
        head_kind: 1,
        layers: [h1, h2, head],
    };
    (file, state, q, 4)
}

#[test]
fn hand_crc_is_the_standard_crc32() {
    assert_eq!(by_hand::crc32(b"123456789"), 0xCBF4_3926);
}

#[test]
fn hand_built_version_2_file_loads_and_infers_the_hand_computed_q() {
    let (file, state, q, action) = hand_v2();
    let bytes = by_hand::build(&file);
    let model = Model::from_bytes(&bytes).unwrap();
    assert_eq!(model.layout(), StateLayout::Paper);
    assert_eq!(model.head_kind(), HeadKind::Dueling);
    assert_eq!(model.provenance(), "by hand v2");
    assert_eq!(*model.action_table(), ActionTable::PAPER);
    assert_eq!(model.input_scale(), 0.5);
    let out = model.infer(&state).unwrap();
    assert_eq!((out.q, out.action), (q, action));
    // The test-local reader gives back what was built.
    assert_eq!(by_hand::parse(&bytes), file);
}

#[test]
fn hand_built_version_3_file_loads_and_infers_the_hand_computed_q() {
    let (file, state, q, action) = hand_v3();
    let bytes = by_hand::build(&file);
    let model = Model::from_bytes(&bytes).unwrap();
    assert_eq!(model.layout(), StateLayout::History);
    assert_eq!(model.head_kind(), HeadKind::Plain);
    assert_eq!(model.control_period(), 0.25);
    let out = model.infer(&state).unwrap();
    assert_eq!((out.q, out.action), (q, action));
    assert_eq!(by_hand::parse(&bytes), file);
    // The paper's state is refused by this model, and a version 3 file of the paper's layout
    // (tag 0) is refused outright.
    assert!(matches!(
        model.infer(&[0.0; STATE_LEN]),
        Err(ModelError::StateLayoutMismatch { .. })
    ));
    let (mut paper, ..) = hand_v2();
    paper.version = 3;
    paper.layout = Some(0);
    assert_eq!(
        Model::from_bytes(&by_hand::build(&paper)).unwrap_err(),
        ModelError::BodyMalformed
    );
}

/// The writer's form of a hand-built layer.
fn quantised(l: &by_hand::Layer) -> QuantisedLayer {
    QuantisedLayer {
        outputs: l.outputs,
        inputs: l.inputs,
        width: WeightWidth::from_bytes(l.width).unwrap(),
        weights: l.codes.iter().map(|&c| c as i16).collect(),
        bias: l.bias.clone(),
        post: l.post.clone(),
    }
}

/// The writer's form of a hand-built file.
fn quantised_network<const N: usize>(f: &by_hand::File) -> (QuantisedNetwork<N>, ModelMeta<'_>) {
    let [hidden1, hidden2, head] = f.layers.each_ref().map(quantised);
    let net = QuantisedNetwork {
        normalisation: Normalisation {
            scale: f.scale.clone().try_into().unwrap(),
            offset: f.offset.clone().try_into().unwrap(),
        },
        input_scale: f.input_scale,
        head_kind: [HeadKind::Dueling, HeadKind::Plain][f.head_kind as usize],
        hidden1,
        hidden2,
        head,
    };
    let meta = ModelMeta {
        actions: ActionTable {
            linear: f.linear,
            angular: f.angular,
        },
        control_period: f.control_period,
        provenance: &f.provenance,
    };
    (net, meta)
}

#[test]
fn writer_encodes_the_hand_built_networks_to_the_hand_built_bytes() {
    let (v2, ..) = hand_v2();
    let (net, meta) = quantised_network::<STATE_LEN>(&v2);
    assert_eq!(encode(&net, &meta).unwrap(), by_hand::build(&v2));
    let (v3, ..) = hand_v3();
    let (net, meta) = quantised_network::<36>(&v3);
    assert_eq!(encode(&net, &meta).unwrap(), by_hand::build(&v3));
}

#[test]
fn golden_file_follows_the_description_field_by_field() {
    // Read with the test-local reader (which checks magic, length, CRC, padding and alignment as
    // it goes) and rebuilt by the test-local builder: the same bytes.
    let file = by_hand::parse(GOLDEN);
    assert_eq!((file.version, file.layout, file.head_kind), (2, None, 0));
    assert_eq!(file.provenance, "golden");
    assert_eq!(by_hand::build(&file), GOLDEN);
    // And the reader sees the codes the description puts there.
    let model = Model::from_bytes(GOLDEN).unwrap();
    let hidden1 = model.hidden1().unwrap();
    for o in 0..64 {
        assert_eq!(hidden1.bias(o), file.layers[0].bias[o]);
        for i in 0..STATE_LEN {
            assert_eq!(
                hidden1.weight(o, i),
                file.layers[0].codes[o * STATE_LEN + i]
            );
        }
    }
    for o in 0..128 {
        assert_eq!(model.hidden2().post(o), file.layers[1].post[o]);
        for i in 0..64 {
            assert_eq!(
                model.hidden2().weight(o, i),
                file.layers[1].codes[o * 64 + i]
            );
        }
    }
}
