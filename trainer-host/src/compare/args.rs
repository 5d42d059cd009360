//! `compare`'s arguments ([`CompareArgs`]) and errors ([`CompareError`]): the bottom layer, used
//! by every other file of [`crate::compare`].

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::config::Algo;
use crate::train::TrainError;

/// `compare`'s arguments.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, clap::Args)]
pub struct CompareArgs {
    /// Algorithms, comma-separated. Default all four of SPEC section 6.
    #[arg(
        long,
        value_enum,
        value_delimiter = ',',
        default_value = "dqn,duel-dqn,pmr-dqn,per-d2mqn"
    )]
    pub algos: Vec<Algo>,
    /// Scenarios (names or scenario TOML paths), comma-separated. Default the paper's (a), (b),
    /// (c): `static,dynamic,complex` (SPEC section 5).
    #[arg(long, value_delimiter = ',', default_value = "static,dynamic,complex")]
    pub scenarios: Vec<String>,
    /// Training episodes per run. Default 500: paper Sec. 4 (its tables and curves).
    #[arg(long, default_value_t = 500)]
    pub episodes: u32,
    /// Seeds, comma-separated; figures are mean +- std over them. Default 1,2,3.
    #[arg(long, value_delimiter = ',', default_value = "1,2,3")]
    pub seeds: Vec<u64>,
    /// Output directory (runs, report.md, figures, CSVs). Default `runs/compare`.
    #[arg(long, default_value = "runs/compare")]
    pub out: PathBuf,
    /// Runs trained at the same time, each on one libtorch thread. Default: the available cores.
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Knowledge transfer (paper Fig. 12): after the matrix, train each algorithm and seed in
    /// every `--transfer-to` scenario starting from its run in this scenario (`--init-from`).
    /// Default none.
    #[arg(long, value_name = "SCENARIO")]
    pub transfer_from: Option<String>,
    /// Target scenarios of `--transfer-from`, comma-separated. Default `dynamic`: the paper's
    /// (a) -> (b).
    #[arg(long, value_delimiter = ',', default_value = "dynamic")]
    pub transfer_to: Vec<String>,
    /// Greedy evaluation episodes of each final policy, int8 and f32 each. Default 100.
    #[arg(long, default_value_t = 100)]
    pub eval_episodes: u32,
    /// Steps per episode (training and evaluation). Default 500: SPEC section 4.
    #[arg(long, default_value_t = 500)]
    pub max_steps: u32,
    /// Calibration episodes of the int8 export. Default 10: `export`'s default.
    #[arg(long, default_value_t = 10)]
    pub calibration_episodes: u32,
    /// Checkpoint every this many episodes. Default 25: `TrainConfig`'s default.
    #[arg(long, default_value_t = 25)]
    pub checkpoint_every: u32,
    /// Moving-average window of the figures and of the convergence rule, episodes. Default 20:
    /// `plot`'s default.
    #[arg(long, default_value_t = 20)]
    pub window: usize,
    /// Train nothing: write the report from the runs already finished.
    #[arg(long)]
    pub report_only: bool,
}

impl Default for CompareArgs {
    fn default() -> Self {
        use clap::Parser;
        #[derive(Parser)]
        struct Defaults {
            #[command(flatten)]
            args: CompareArgs,
        }
        Defaults::parse_from(["defaults"]).args
    }
}

/// A comparison that could not run.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CompareError {
    /// A bad argument.
    #[error("compare: {0}")]
    Args(String),
    /// Training, export or evaluation failed.
    #[error("{run}: {source}")]
    Run {
        /// The run directory.
        run: String,
        /// What failed.
        source: TrainError,
    },
    /// A file could not be read or written.
    #[error("{path}: {reason}")]
    File {
        /// The file.
        path: String,
        /// What went wrong.
        reason: String,
    },
    /// Some runs failed (the report covers the others).
    #[error("compare: {failed} of {total} runs failed (first: {first})")]
    Failed {
        /// Runs that failed.
        failed: usize,
        /// Runs in all.
        total: usize,
        /// The first failure.
        first: String,
    },
}

/// [`CompareError::File`] of `path`.
pub(super) fn file_err(path: &Path, e: impl std::fmt::Display) -> CompareError {
    CompareError::File {
        path: path.display().to_string(),
        reason: e.to_string(),
    }
}

/// [`CompareError::Run`] of the run (or figure) `run`.
pub(super) fn run_err(run: &Path) -> impl FnOnce(TrainError) -> CompareError + '_ {
    move |source| CompareError::Run {
        run: run.display().to_string(),
        source,
    }
}
