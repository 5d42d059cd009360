//! `compare`: the paper's experiment matrix (algorithms x scenarios x seeds), run through the
//! library's own [`train`](crate::train::train), [`export`](crate::export::export),
//! [`eval`](crate::eval::eval) and [`plot`](crate::plot::plot), then summarised in `report.md`.
//!
//! Layout of `--out`: `runs/SCENARIO/ALGO/seed-N/` (one training run each, plus its exported
//! `policy.postcard`/`policy.safetensors` and `compare.json`, the run's figures), with
//! `--transfer-from` also `transfer/SRC-to-DST/ALGO/seed-N/`; `report.md`, the PNGs,
//! `episodes.csv` (every training episode of every run), `runs.csv` (one row per run) and
//! `calls.csv` (one row per call of `compare`).
//!
//! The files, bottom layer first; each uses only those above it, and only [`compare`] here
//! uses [`report`]:
//!
//! | file | job |
//! |---|---|
//! | [`args`] | the arguments and errors |
//! | [`paper`] | the paper's figures and our targets (docs/SPEC.md section 20) |
//! | [`stats`] | statistics: the paper's training figures, convergence, mean +- std |
//! | [`runs`] | the runs: plan, directories, `compare.json`, finished runs loaded |
//! | [`calls`] | `calls.csv`, the log of `compare` calls |
//! | [`job`] | one run brought to finished (train, export, evaluate) and its progress line |
//! | [`local`] | the local executor: the runs on worker threads |
//! | [`slurm`] | the Slurm executor: the runs as job arrays, and the task each array runs |
//! | [`setup`] | the report's prose on the set-up's differences from the paper |
//! | [`figures`] | the report's PNGs |
//! | [`tables`] | the report's CSVs, `episodes.csv` and `runs.csv` |
//! | [`report`] | `report.md` |
//!
//! Resuming is [`job`]'s: a run with `compare.json` is finished and never touched again; one
//! with a checkpoint resumes from it.

pub mod args;
pub mod calls;
pub mod figures;
pub mod job;
pub mod local;
pub mod paper;
pub mod report;
pub mod runs;
pub mod setup;
pub mod slurm;
pub mod stats;
pub mod tables;

use std::path::PathBuf;
use std::time::Instant;

pub use args::{CompareArgs, CompareError, Executor, SlurmArgs};
pub use runs::{RunResult, RunSpec, plan};

use args::file_err;
use calls::{CallRecord, log_call, utc_now};
use job::{Progress, hms};
use runs::{finished_result, matrix_scenarios};

/// What `compare` did.
#[derive(Clone, Debug)]
pub struct CompareSummary {
    /// Runs in the plan.
    pub total: usize,
    /// Runs finished (now or before).
    pub finished: usize,
    /// Runs done by this call (trained or completed).
    pub done_now: usize,
    /// Wall time of this call, s.
    pub wall_s: f64,
    /// The report.
    pub report: PathBuf,
}

/// File in `--out` that a running `compare` holds locked (released when it ends, however).
pub const LOCK_FILE: &str = "compare.lock";

/// Locks `out` for this call: two calls into one directory would train the same runs at once.
fn lock_out(out: &std::path::Path) -> Result<std::fs::File, CompareError> {
    let path = out.join(LOCK_FILE);
    let file = std::fs::File::create(&path).map_err(|e| file_err(&path, e))?;
    match file.try_lock() {
        Ok(()) => Ok(file),
        Err(std::fs::TryLockError::WouldBlock) => Err(CompareError::Args(format!(
            "another compare is running into {} (it holds {}): wait for it, or choose another \
             --out",
            out.display(),
            path.display()
        ))),
        Err(std::fs::TryLockError::Error(e)) => Err(file_err(&path, e)),
    }
}

/// Refuses an empty matrix, zero episodes and a scenario that does not load, before anything
/// is written.
fn check_args(args: &CompareArgs) -> Result<(), CompareError> {
    if args.algos.is_empty() || args.scenarios.is_empty() || args.seeds.is_empty() {
        return Err(CompareError::Args(
            "--algos, --scenarios and --seeds each need at least one value".into(),
        ));
    }
    if args.base.episodes == 0 || args.eval_episodes == 0 {
        return Err(CompareError::Args(
            "--episodes and --eval-episodes must be >= 1".into(),
        ));
    }
    for s in matrix_scenarios(args) {
        sim_host::load_scenario(&s).map_err(|e| {
            CompareError::Args(format!(
                "scenario {s}: {}",
                crate::config::one_line(&e.to_string())
            ))
        })?;
    }
    Ok(())
}

/// Brings the runs to finished on `args.executor`; `before` of them already were.
fn run_executor(
    args: &CompareArgs,
    matrix: &[RunSpec],
    transfer: &[RunSpec],
    jobs: usize,
    before: usize,
    progress: &mut Progress,
) -> Result<(), CompareError> {
    let total = matrix.len() + transfer.len();
    // Transfer runs start from matrix runs: the matrix first.
    match args.executor {
        Executor::Local => {
            println!(
                "[compare] {total} runs ({before} finished before), {jobs} at a time, into {}",
                args.out.display()
            );
            local::run_pool(args, matrix, jobs, progress);
            local::run_pool(args, transfer, jobs, progress);
        }
        Executor::Slurm => {
            println!(
                "[compare] {total} runs ({before} finished before) on Slurm, into {}",
                args.out.display()
            );
            slurm::run(args, matrix, transfer, progress)?;
        }
    }
    Ok(())
}

/// Runs the comparison and writes the report. `command` is the command line, for the report.
pub fn compare(args: &CompareArgs, command: &str) -> Result<CompareSummary, CompareError> {
    check_args(args)?;
    let started = Instant::now();
    let started_utc = utc_now();
    let jobs = args
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .max(1);
    let (matrix, transfer) = plan(args);
    let total = matrix.len() + transfer.len();
    let count_finished = || {
        matrix
            .iter()
            .chain(&transfer)
            .filter(|s| finished_result(&s.dir, args.base.episodes).is_some())
            .count()
    };
    let before = count_finished();
    if args.dry_run && !args.report_only {
        match args.executor {
            Executor::Local => local::dry_run(args, &matrix, &transfer),
            Executor::Slurm => slurm::dry_run(args, &matrix, &transfer)?,
        }
        return Ok(CompareSummary {
            total,
            finished: before,
            done_now: 0,
            wall_s: started.elapsed().as_secs_f64(),
            report: args.out.join(report::REPORT_FILE),
        });
    }
    std::fs::create_dir_all(&args.out).map_err(|e| file_err(&args.out, e))?;
    let _lock = lock_out(&args.out)?;
    let mut progress = Progress::new(total, jobs, started);
    if !args.report_only {
        run_executor(args, &matrix, &transfer, jobs, before, &mut progress)?;
    }
    let finished = count_finished();
    let wall_s = started.elapsed().as_secs_f64();
    if !args.report_only {
        let call = CallRecord {
            started_utc,
            wall_s,
            runs_finished: finished - before,
            command: command.to_string(),
        };
        log_call(&args.out, &call)?;
    }
    let report = report::write_report(args, command, &matrix, &transfer, wall_s)?;
    println!(
        "[compare] {finished}/{total} runs finished; report {} ({})",
        report.display(),
        hms(wall_s)
    );
    if let Some(first) = progress.failures.first() {
        return Err(CompareError::Failed {
            failed: progress.failures.len(),
            total,
            first: first.clone(),
        });
    }
    Ok(CompareSummary {
        total,
        finished,
        done_now: finished.saturating_sub(before),
        wall_s,
        report,
    })
}
