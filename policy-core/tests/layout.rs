//! The state with motion end to end in policy-core: a 36-input model is written as format
//! version 3 with its layout, loads, agrees with its f32 network on states built by
//! `StateHistory`, and every model refuses a state of the other layout.

mod common;

use common::{Rng, history_model_file, history_states, rollout, torch_default};
use policy_core::model::{CRC_LEN, FORMAT_VERSION, FORMAT_VERSION_PAPER, HEADER_LEN, crc32};
use policy_core::net::{HeadKind, Normalisation};
use policy_core::writer::{ModelMeta, write_model};
use policy_core::{ActionTable, HISTORY_STATE_LEN, Model, ModelError, STATE_LEN, StateLayout};

const META: ModelMeta<'static> = ModelMeta {
    actions: ActionTable::PAPER,
    control_period: 0.2,
    provenance: "layout",
};

fn history_model() -> (Vec<u8>, policy_core::FloatNetwork<HISTORY_STATE_LEN>) {
    let bytes = history_model_file(HeadKind::Dueling, META.provenance);
    let net = torch_default::<HISTORY_STATE_LEN>(&mut Rng::new(5), HeadKind::Dueling);
    (bytes, net)
}

#[test]
fn the_state_with_motion_is_written_as_version_3_and_runs() {
    let (bytes, net) = history_model();
    assert_eq!(u16::from_le_bytes([bytes[4], bytes[5]]), FORMAT_VERSION);
    let model = Model::from_bytes(&bytes).unwrap();
    assert_eq!(model.layout(), StateLayout::History);
    assert_eq!(model.normalisation().0.len(), HISTORY_STATE_LEN);
    let norm = Normalisation::default_for_lds01();
    let states = history_states(7, 300);
    assert!(
        states
            .iter()
            .any(|s| s[STATE_LEN..].iter().any(|&c| c != 0.0))
    );
    let mut agree = 0;
    for s in &states {
        let f = net.infer(&norm, s);
        let i = model.infer(s).unwrap();
        agree += usize::from(f.action == i.action);
        for (a, b) in f.q.iter().zip(i.q) {
            assert!((a - b).abs() < 0.05, "{:?} vs {:?}", f.q, i.q);
        }
    }
    assert!(agree * 100 >= states.len() * 95, "{agree}/{}", states.len());
}

#[test]
fn a_state_of_the_other_layout_is_refused() {
    let (bytes, _) = history_model();
    let history = Model::from_bytes(&bytes).unwrap();
    let paper_state = rollout(8, 1)[0];
    let err = history.infer(&paper_state).unwrap_err();
    assert_eq!(
        err,
        ModelError::StateLayoutMismatch {
            expected: StateLayout::History,
            found: STATE_LEN
        }
    );
    assert_eq!(
        err.to_string(),
        "the model expects the history (36 values) state, got 28 values (train and run with the \
         same --state)"
    );
    let net = torch_default::<STATE_LEN>(&mut Rng::new(9), HeadKind::Plain);
    let paper_bytes = write_model(
        &net,
        &Normalisation::default_for_lds01(),
        &rollout(10, 50),
        &META,
    )
    .unwrap();
    assert_eq!(
        u16::from_le_bytes([paper_bytes[4], paper_bytes[5]]),
        FORMAT_VERSION_PAPER
    );
    let paper = Model::from_bytes(&paper_bytes).unwrap();
    assert_eq!(paper.layout(), StateLayout::Paper);
    assert_eq!(
        paper.infer(&history_states(11, 1)[0]).unwrap_err(),
        ModelError::StateLayoutMismatch {
            expected: StateLayout::Paper,
            found: HISTORY_STATE_LEN
        }
    );
    assert!(paper.infer(&[0.0; 3]).is_err());
}

#[test]
fn an_unknown_or_paper_layout_tag_is_a_malformed_body() {
    let (bytes, _) = history_model();
    // Provenance (length byte + 6), control period (4), action table (6 f32): then the layout.
    let at = HEADER_LEN + 1 + META.provenance.len() + 4 + 6 * 4;
    assert_eq!(bytes[at], 1, "the history layout's tag");
    let refit = |tag: u8| {
        let mut bad = bytes.clone();
        bad[at] = tag;
        let n = bad.len() - CRC_LEN;
        let crc = crc32(&bad[..n]);
        bad[n..].copy_from_slice(&crc.to_le_bytes());
        bad
    };
    assert_eq!(
        Model::from_bytes(&refit(2)).unwrap_err(),
        ModelError::BodyMalformed
    );
    // Tagged as the paper's: a version 3 file never says so (the paper's layout is version 2).
    assert_eq!(
        Model::from_bytes(&refit(0)).unwrap_err(),
        ModelError::BodyMalformed
    );
}
