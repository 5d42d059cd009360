//! The model file format, tested in one place: golden bytes, writer -> reader round trip, and the
//! error returned for every kind of corrupted input.

mod common;

use common::{Rng, norm, random_states, torch_default};
use policy_core::model::{
    CRC_LEN, FORMAT_VERSION, FORMAT_VERSION_PAPER, HEAD_ROWS, HEADER_LEN, LayerId, MAGIC, Shape,
    crc32,
};
use policy_core::net::{FloatHead, FloatNetwork, HeadKind, Normalisation};
use policy_core::writer::{ModelMeta, QuantisedNetwork, WriteError, encode, quantise, write_model};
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
        Err(WriteError::CalibrationEmpty)
    );
    let mut nan = net.clone();
    nan.w2[3][3] = f32::NAN;
    assert_eq!(
        write_model(&nan, &norm(), &golden_calibration(), &META),
        Err(WriteError::NonFiniteWeights)
    );
    let mut meta = META;
    meta.control_period = f32::NAN;
    assert_eq!(
        write_model(&net, &norm(), &golden_calibration(), &meta),
        Err(WriteError::Refused(ModelError::InvalidControlPeriod))
    );
}
