//! No input makes `Model::from_bytes` or `Model::infer` panic (property tests; the fuzz target in
//! `fuzz/` explores the same decoder).

mod common;

use common::{Rng, history_model_file, norm, random_states, torch_default};
use policy_core::model::{CRC_LEN, crc32};
use policy_core::net::HeadKind;
use policy_core::writer::{ModelMeta, write_model};
use policy_core::{ActionTable, MAX_STATE_LEN, Model, N_ACTIONS, STATE_LEN};
use proptest::prelude::*;

fn valid_file(kind: HeadKind) -> Vec<u8> {
    let meta = ModelMeta {
        actions: ActionTable::PAPER,
        control_period: 0.2,
        provenance: "proptest",
    };
    write_model(
        &torch_default(&mut Rng::new(5), kind),
        &norm(),
        &random_states(6, 100),
        &meta,
    )
    .unwrap()
}

/// Inference on a loaded model always yields an action in range and finite Q values, for `state`
/// and, on the state with motion, `state`'s first 8 values as the range changes.
fn check_inference(model: &Model<'_>, state: &[f32; STATE_LEN]) {
    let mut full = [0.0f32; MAX_STATE_LEN];
    full[..STATE_LEN].copy_from_slice(state);
    full[STATE_LEN..].copy_from_slice(&state[..MAX_STATE_LEN - STATE_LEN]);
    let out = model.infer(&full[..model.layout().state_len()]).unwrap();
    assert!(out.action < N_ACTIONS);
    assert!(out.q.iter().all(|q| q.is_finite()), "{:?}", out.q);
}

proptest! {
    #[test]
    fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..4096)) {
        if let Ok(model) = Model::from_bytes(&bytes) {
            check_inference(&model, &[1.0; STATE_LEN]);
        }
    }

    #[test]
    fn corrupted_bodies_with_a_valid_checksum_never_panic(
        dueling in any::<bool>(),
        history in any::<bool>(),
        edits in proptest::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..16),
        state in prop::array::uniform28(any::<f32>()),
    ) {
        let kind = if dueling { HeadKind::Dueling } else { HeadKind::Plain };
        let mut bytes = if history {
            history_model_file(kind, "proptest")
        } else {
            valid_file(kind)
        };
        let n = bytes.len() - CRC_LEN;
        // Edit the body only (the header checks are covered by the format tests), then refit the CRC
        // so the decoder and the validation behind it see the bytes.
        for (at, value) in edits {
            bytes[10 + at.index(n - 10)] = value;
        }
        let crc = crc32(&bytes[..n]);
        bytes[n..].copy_from_slice(&crc.to_le_bytes());
        if let Ok(model) = Model::from_bytes(&bytes) {
            check_inference(&model, &state);
        }
    }

    #[test]
    fn any_state_gives_an_action_and_finite_q(state in prop::array::uniform28(any::<f32>())) {
        for kind in [HeadKind::Dueling, HeadKind::Plain] {
            let bytes = valid_file(kind);
            let model = Model::from_bytes(&bytes).unwrap();
            check_inference(&model, &state);
        }
    }
}
