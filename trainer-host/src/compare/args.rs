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
    /// Where the runs run: `local` (this machine, `--jobs` at a time) or `slurm` (one
    /// `sbatch --array` job of the unfinished runs, transfer runs as a second array after it;
    /// `--out` must be on a file system the nodes share). Default `local`.
    #[arg(long, value_enum, default_value_t = Executor::Local)]
    pub executor: Executor,
    /// Print what would run (the runs; with `--executor slurm` the batch scripts and `sbatch`
    /// calls) and change nothing.
    #[arg(long)]
    pub dry_run: bool,
    /// Slurm options (`--executor slurm`).
    #[command(flatten)]
    pub slurm: SlurmArgs,
}

/// Where `compare` runs its runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Executor {
    /// Worker threads on this machine ([`super::local`]).
    Local,
    /// Job arrays on a Slurm cluster ([`super::slurm`]).
    Slurm,
}

/// `compare --executor slurm`'s options.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, clap::Args)]
pub struct SlurmArgs {
    /// Slurm partition of the jobs (`sbatch --partition`). Default: the cluster's default.
    #[arg(long)]
    pub partition: Option<String>,
    /// More `sbatch` options, split at whitespace (e.g. `"--time=2:00:00 --mem=2G"`). Default
    /// none.
    #[arg(long, value_name = "OPTIONS", allow_hyphen_values = true)]
    pub slurm_args: Option<String>,
    /// The `trainer-host` binary the tasks run, as the nodes see it. Default: this binary.
    #[arg(long, value_name = "PATH")]
    pub slurm_bin: Option<PathBuf>,
    /// Seconds between two `squeue` polls. Default 10.
    #[arg(long, default_value_t = 10.0)]
    pub poll_s: f64,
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
    /// A Slurm command failed or refused (the message names the command and why).
    #[error("compare --executor slurm: {0}")]
    Slurm(String),
    /// A Slurm task ended without finishing its run.
    #[error("Slurm task {task} ended {state} without finishing the run; log {log}{detail}")]
    Task {
        /// `JOB_INDEX`.
        task: String,
        /// Its last state in `squeue` (`FAILED`, `CANCELLED`, ...).
        state: String,
        /// Its log file.
        log: String,
        /// `: ` and the log's last line, if it has one.
        detail: String,
    },
    /// Ctrl-C (or SIGTERM) while waiting for Slurm: the submitted jobs were cancelled.
    #[error(
        "compare: interrupted; cancelled Slurm job(s) {jobs}; the same command resumes (finished \
         runs are kept, the others resume from their checkpoints)"
    )]
    Interrupted {
        /// The cancelled job ids, comma-separated.
        jobs: String,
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
