#![doc = include_str!("../README.md")]
#![cfg_attr(not(any(test, feature = "std")), no_std)]
#![deny(missing_docs)]
// One `#[allow(unsafe_code)]`: the SMLAD kernel's inline assembly (`quant::dsp`), Arm DSP
// targets only. Everything else stays safe.
#![deny(unsafe_code)]

pub mod action;
pub mod can;
pub mod model;
pub mod net;
pub mod quant;
pub mod state;
#[cfg(feature = "writer")]
pub mod writer;

pub use action::{ActionTable, N_ACTIONS, RobotLimits, WheelCommand};
pub use model::{Model, ModelError};
pub use net::{FloatHead, FloatNetwork, HeadKind, Inference, Normalisation};
pub use state::{LidarLimits, N_RAYS, Pose, STATE_LEN, assemble_state};
