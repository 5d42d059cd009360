//! Any bytes: `Model::from_bytes` returns, and a model it accepts infers an in-range action with
//! finite Q values for a state read from the same input.
#![no_main]

use libfuzzer_sys::fuzz_target;
use policy_core::{Model, N_ACTIONS, STATE_LEN};

fuzz_target!(|data: &[u8]| {
    if let Ok(model) = Model::from_bytes(data) {
        let mut state = [0.0f32; STATE_LEN];
        for (v, chunk) in state.iter_mut().zip(data.chunks_exact(4)) {
            *v = f32::from_le_bytes([chunk[0], chunk[1], chunk[2], chunk[3]]);
        }
        let out = model.infer(&state);
        assert!(out.action < N_ACTIONS);
        assert!(out.q.iter().all(|q| q.is_finite()));
    }
});
