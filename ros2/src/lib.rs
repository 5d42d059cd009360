#![doc = include_str!("../README.md")]
#![deny(missing_docs)]
#![forbid(unsafe_code)]

pub mod action_server;
pub mod dds;
pub mod follow_path;
pub mod msgs;
pub mod nav2;
pub mod policy_node;
pub mod run;
pub mod tf;

pub use policy_node::{Decision, NodeSettings, PolicyNode, StopReason};
