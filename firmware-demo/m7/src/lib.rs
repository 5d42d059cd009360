#![doc = include_str!("../README.md")]
//!
//! The library holds what is not bare-metal glue, so that the host generator (`gen/`) runs the
//! very same replay: the vector formats ([`vectors`]), the in-memory bus ([`memcan`]), the replay
//! ([`replay`]) and [`full_inference`].
#![no_std]
#![deny(missing_docs)]
#![forbid(unsafe_code)]

/// The in-memory bus, from firmware-demo (where its host tests use it too).
pub use firmware_demo::memcan;
pub mod replay;
pub mod vectors;

use policy_core::{
    Inference, LidarLimits, Model, ModelError, N_RAYS, Pose, StateHistory, assemble_state,
};

/// One full inference, as the controller runs it for every scan: state assembly from raw ranges,
/// pose and goal (docs/SPEC.md section 2), the state with motion from `history` where the model
/// takes it (`history` is of the model's layout), normalisation, the int8 network and argmax. Never
/// inlined, so the firmware's instruction counter (tools/qemu/insn-count.c) can find its address
/// range.
#[inline(never)]
pub fn full_inference(
    model: &Model<'_>,
    history: &mut StateHistory,
    ranges: &[f32; N_RAYS],
    pose: Pose,
    goal: (f32, f32),
) -> Result<Inference, ModelError> {
    let state = assemble_state(ranges, pose, goal, &LidarLimits::LDS01);
    model.infer(history.push(&state, pose))
}
