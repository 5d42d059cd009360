#![doc = include_str!("../README.md")]
#![deny(missing_docs)]

pub mod adam;
pub mod algos;
pub mod bench;
pub mod checkpoint;
pub mod compare;
pub mod config;
pub mod csvio;
pub mod demonstrations;
pub mod eval;
pub mod export;
pub mod imitate;
pub mod input;
pub mod learner;
pub mod machine;
pub mod metrics;
pub mod nets;
pub mod nstep;
pub mod plot;
pub mod progress;
pub mod replay;
pub mod run;
pub mod schedules;
pub mod tensorboard;
pub mod timing;
pub mod train;
