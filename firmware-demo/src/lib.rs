#![doc = include_str!("../README.md")]
#![cfg_attr(not(any(test, feature = "std")), no_std)]
#![deny(missing_docs)]
#![forbid(unsafe_code)]

pub mod assembler;
pub mod bus;
pub mod controller;
#[cfg(feature = "std")]
pub mod demo;
#[cfg(feature = "std")]
pub mod host;
pub mod memcan;

pub use assembler::{Scan, ScanAssembler};
pub use bus::{BusObserver, Clock, spin_once};
pub use controller::{Controller, ControllerConfig, Policy, Reply, RxId};
