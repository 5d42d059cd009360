//! `compare`'s arguments ([`CompareArgs`]) and errors ([`CompareError`]): the bottom layer, used
//! by every other file of [`crate::compare`].

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::config::{Algo, TrainConfig};
use crate::eval::EvalError;
use crate::export::ExportError;
use crate::plot::PlotError;
use crate::run::RunError;
use crate::train::TrainError;

/// `compare`'s arguments.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, clap::Args)]
pub struct CompareArgs {
    /// Algorithms, comma-separated. Default all four of docs/SPEC.md section 6.
    #[arg(
        long,
        value_enum,
        value_delimiter = ',',
        default_value = "dqn,duel-dqn,pmr-dqn,per-d2mqn"
    )]
    pub algos: Vec<Algo>,
    /// Scenarios (names or scenario TOML paths), comma-separated. Default the paper's (a), (b),
    /// (c): `static,dynamic,complex` (docs/SPEC.md section 5).
    #[arg(long, value_delimiter = ',', default_value = "static,dynamic,complex")]
    pub scenarios: Vec<String>,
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
    /// Calibration episodes of the int8 export. Default 10: `export`'s default.
    #[arg(long, default_value_t = 10)]
    pub calibration_episodes: u32,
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
    /// The configuration every run of the matrix starts from: any `train` option (e.g.
    /// `--episodes`, `--max-steps`, `--reward-scale`, `--n-step`, `--state`) or `--config FILE`;
    /// each run then takes its scenario, algorithm and seed from the matrix. Default
    /// `TrainConfig`'s defaults (docs/SPEC.md section 6, the paper's Table 2). `--max-steps` also
    /// limits the evaluation episodes.
    #[command(
        flatten,
        next_help_heading = "The matrix's base configuration (train's options)"
    )]
    pub base: TrainConfig,
    /// TOML file of the base configuration (`train --config`'s format; flags given here override
    /// it). Default none.
    #[arg(long, value_name = "FILE")]
    #[serde(skip)]
    pub config: Option<PathBuf>,
}

/// The matrix's own options, which the base configuration may not set.
pub const MATRIX_FIELDS: [(&str, &str); 3] = [
    ("scenario", "--scenarios"),
    ("algo", "--algos"),
    ("seed", "--seeds"),
];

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

impl CompareArgs {
    /// Resolves the base configuration as `train` does (flags beat `--config`'s file, the file
    /// beats the defaults) and refuses the matrix's own fields in it. `matches` are `compare`'s.
    pub fn resolve_base(mut self, matches: &clap::ArgMatches) -> Result<Self, CompareError> {
        for (field, matrix_flag) in MATRIX_FIELDS {
            if matches.value_source(field) == Some(clap::parser::ValueSource::CommandLine) {
                return Err(CompareError::Args(format!(
                    "--{field} is the matrix's: use {matrix_flag}"
                )));
            }
        }
        let file = match &self.config {
            Some(path) => {
                let text = std::fs::read_to_string(path).map_err(|e| file_err(path, e))?;
                let config = TrainConfig::from_toml_str(&text, &path.display().to_string())
                    .map_err(|e| CompareError::Args(e.to_string()))?;
                let set = crate::run::changed_fields(&TrainConfig::default(), &config);
                for (field, matrix_flag) in MATRIX_FIELDS {
                    if set.iter().any(|c| c.field == field) {
                        return Err(CompareError::Args(format!(
                            "{}: `{field}` is the matrix's: use {matrix_flag}",
                            path.display()
                        )));
                    }
                }
                config
            }
            None => TrainConfig::default(),
        };
        self.base = TrainConfig::merge_cli(&file, &self.base, matches)
            .map_err(|e| CompareError::Args(e.to_string()))?;
        Ok(self)
    }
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
        source: StageError,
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

/// What failed in one run of the comparison (or one figure).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum StageError {
    /// Training.
    #[error(transparent)]
    Train(#[from] TrainError),
    /// Reading the run folder.
    #[error(transparent)]
    Run(#[from] RunError),
    /// The export.
    #[error(transparent)]
    Export(#[from] ExportError),
    /// An evaluation.
    #[error(transparent)]
    Eval(#[from] EvalError),
    /// A figure.
    #[error(transparent)]
    Plot(#[from] PlotError),
}

/// [`CompareError::Run`] of the run (or figure) `run`.
pub(super) fn run_err<E: Into<StageError>>(run: &Path) -> impl FnOnce(E) -> CompareError + '_ {
    move |source| CompareError::Run {
        run: run.display().to_string(),
        source: source.into(),
    }
}
