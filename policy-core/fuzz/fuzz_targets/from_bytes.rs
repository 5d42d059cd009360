//! Any bytes: `Model::from_bytes` returns, and a model it accepts infers an in-range action with
//! finite Q values for a state read from the same input. Each input is decoded twice: as given
//! (the CRC check itself), and with its last 4 bytes replaced by the CRC-32 of the bytes before
//! them, so that mutated headers and bodies get past the CRC to the checks behind it (a mutated
//! file almost never carries a matching CRC; a seed that is a whole model file stays itself).
#![no_main]

use libfuzzer_sys::fuzz_target;
use policy_core::model::{CRC_LEN, crc32};
use policy_core::{MAX_STATE_LEN, Model, N_ACTIONS};

/// Decodes `bytes`; a model it accepts must infer an in-range action with finite Q values for a
/// state of its layout read from `bytes` (28, 36, 52 or 56 little-endian f32, zeros past the end:
/// NaN and infinities included), and refuse a state of any other length.
fn check(bytes: &[u8]) {
    if let Ok(model) = Model::from_bytes(bytes) {
        let mut state = [0.0f32; MAX_STATE_LEN];
        for (v, chunk) in state.iter_mut().zip(bytes.chunks_exact(4)) {
            *v = f32::from_le_bytes([chunk[0], chunk[1], chunk[2], chunk[3]]);
        }
        let n = model.layout().state_len();
        let out = model
            .infer(&state[..n])
            .expect("a state of the model's layout");
        assert!(out.action < N_ACTIONS);
        assert!(out.q.iter().all(|q| q.is_finite()));
        assert!(model.infer(&state[..n - 1]).is_err());
    }
}

fuzz_target!(|data: &[u8]| {
    check(data);
    if let Some(body_end) = data.len().checked_sub(CRC_LEN) {
        let mut fixed = data.to_vec();
        fixed[body_end..].copy_from_slice(&crc32(&data[..body_end]).to_le_bytes());
        check(&fixed);
    }
});
