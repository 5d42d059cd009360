#![doc = include_str!("../README.md")]
#![cfg_attr(not(any(test, feature = "std")), no_std)]
#![deny(missing_docs)]
#![forbid(unsafe_code)]

pub mod action;
pub mod state;

pub use action::{ActionTable, N_ACTIONS, RobotLimits, WheelCommand};
pub use state::{LidarLimits, Pose, STATE_LEN, N_RAYS, assemble_state};
