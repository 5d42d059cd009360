#![doc = include_str!("../README.md")]
#![cfg_attr(not(any(test, feature = "std")), no_std)]
#![deny(missing_docs)]
// `unsafe` is denied everywhere but in the three kernel modules, one per architecture, each with
// its own `allow(unsafe_code)` and the reason: the SMLAD kernel's inline assembly (`quant::dsp`,
// Arm DSP targets only), the AVX2 kernel's intrinsics (`quant::avx2`, x86_64 only: loads and
// stores through pointers, and calls into `#[target_feature]` code after the CPU check) and the
// NEON kernel's (`quant::neon`, aarch64 only, the same reasons). Not
// `forbid`, which no module could lift. Everything else stays safe.
#![deny(unsafe_code)]

pub mod action;
pub mod can;
pub mod frame;
pub mod model;
pub mod motion;
pub mod net;
pub mod quant;
pub mod scan;
pub mod splitmix;
pub mod state;
#[cfg(feature = "writer")]
pub mod writer;

pub use action::{ActionTable, N_ACTIONS, RobotLimits, WheelCommand};
pub use model::{Model, ModelError};
pub use net::{FloatHead, FloatNetwork, HeadKind, Inference, Normalisation};
pub use scan::{ScanError, ScanGeometry, pool_sectors};
pub use state::{
    HISTORY_STATE_LEN, LidarLimits, MAX_STATE_LEN, MOTION_COMMANDS_STATE_LEN, MOTION_STATE_LEN,
    N_RAYS, Pose, STATE_LEN, StateHistory, StateLayout, assemble_state,
};
