//! One run of the comparison brought to finished ([`run_one`]: train, export, evaluate, write
//! `compare.json`), what every executor runs for each run, and the progress line `compare`
//! prints for it ([`Progress`]).
//!
//! Resuming: `compare.json` is written (atomically) only once a run is trained, exported and
//! evaluated, so a run that has it is finished and is never touched again. Any other run folder
//! is opened by the run folder's own rules ([`crate::run`], create or resume): killed after a
//! checkpoint it resumes exactly (a no-op if training had finished), killed before one it starts
//! again, and a folder holding a run of another configuration is refused by name. Then it is
//! exported and evaluated.

use std::time::Instant;

use super::args::{CompareArgs, CompareError, run_err};
use super::runs::{EvalFigures, MODEL_FILE, RunResult, RunSpec, finished_result, write_result};
use crate::config::TrainConfig;
use crate::eval::EvalOptions;
use crate::progress::ProgressMode;
use crate::run::{OpenMode, read_metrics};
use crate::train::TrainOptions;

/// The configuration of a run of the comparison: the matrix's base configuration
/// (`CompareArgs::base`) with the run's scenario, algorithm and seed.
pub fn run_config(args: &CompareArgs, spec: &RunSpec) -> TrainConfig {
    TrainConfig {
        scenario: spec.scenario.clone(),
        algo: spec.algo,
        seed: spec.seed,
        ..args.base.clone()
    }
}

/// How a run was handled.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum RunStart {
    /// Finished before: nothing done.
    Skipped,
    /// Trained from the start.
    Fresh,
    /// Resumed from a checkpoint at this episode.
    Resumed(u32),
    /// Brought to finished by this Slurm task (`JOB_INDEX`; fresh or resumed, its log says).
    OnSlurm(String),
}

/// Brings one run to finished: trains (fresh or resumed), exports, evaluates int8 and f32, and
/// writes `compare.json`. A run that has `compare.json` is left as it is.
pub fn run_one(args: &CompareArgs, spec: &RunSpec) -> Result<(RunResult, RunStart), CompareError> {
    if let Some(result) = finished_result(&spec.dir, args.base.episodes) {
        return Ok((result, RunStart::Skipped));
    }
    let config = run_config(args, spec);
    let options = TrainOptions {
        out: spec.dir.clone(),
        mode: OpenMode::CreateOrResume,
        init_from: spec.transfer_from.as_ref().map(|(_, from)| from.clone()),
        progress: ProgressMode::Quiet,
    };
    let trained = crate::train::train(&config, &options).map_err(run_err(&spec.dir))?;
    let start = match trained.resumed_at {
        Some(episode) => RunStart::Resumed(episode),
        None => RunStart::Fresh,
    };
    let after_train = Instant::now();
    let model = spec.dir.join(MODEL_FILE);
    crate::export::export(&spec.dir, &model, args.calibration_episodes)
        .map_err(run_err(&spec.dir))?;
    let eval = |float: bool| {
        crate::eval::eval(&EvalOptions {
            model: model.clone(),
            scenario: spec.scenario.clone(),
            episodes: args.eval_episodes,
            float,
            seed: spec.seed,
            max_steps: args.base.max_steps,
            scan: args.base.scan,
            drive: args.base.drive,
            trajectory: None,
            mcap: None,
            bus_codec: false,
        })
        .map_err(run_err(&spec.dir))
    };
    let int8 = eval(false)?;
    let f32 = eval(true)?;
    let episodes = read_metrics(&spec.dir).map_err(run_err(&spec.dir))?;
    let result = RunResult {
        scenario: spec.scenario.clone(),
        algo: spec.algo.name().to_string(),
        seed: spec.seed,
        episodes: args.base.episodes,
        transfer_from: spec.transfer_from.as_ref().map(|(s, _)| s.clone()),
        train_wall_s: episodes.last().map_or(0.0, |e| e.wall_s),
        export_eval_wall_s: after_train.elapsed().as_secs_f64(),
        eval_int8: EvalFigures::from(int8.figures),
        eval_f32: EvalFigures::from(f32.figures),
    };
    write_result(&spec.dir, &result)?;
    Ok((result, start))
}

/// `3h02m07s`.
pub fn hms(s: f64) -> String {
    let s = s.max(0.0).round() as u64;
    format!("{}h{:02}m{:02}s", s / 3600, (s / 60) % 60, s % 60)
}

/// What `compare` prints as runs finish, whichever executor ran them: one line per run with
/// the elapsed time and an ETA; failures are kept for the summary.
#[derive(Debug)]
pub struct Progress {
    /// Runs reported so far.
    pub done: usize,
    /// Runs in the plan.
    pub total: usize,
    /// Runs at a time (for the ETA).
    pub jobs: usize,
    /// One line per failed run.
    pub failures: Vec<String>,
    started: Instant,
    worked: Vec<f64>,
}

impl Progress {
    /// Nothing reported yet, of `total` runs run `jobs` at a time.
    pub fn new(total: usize, jobs: usize, started: Instant) -> Self {
        Self {
            done: 0,
            total,
            jobs: jobs.max(1),
            failures: Vec::new(),
            started,
            worked: Vec::new(),
        }
    }

    /// Prints the line of a run that took `wall` seconds.
    pub fn record(
        &mut self,
        spec: &RunSpec,
        result: Result<(RunResult, RunStart), CompareError>,
        wall: f64,
    ) {
        self.done += 1;
        let line = match result {
            Ok((_, RunStart::Skipped)) => "finished before, skipped".to_string(),
            Ok((r, start)) => {
                self.worked.push(wall);
                let how = match start {
                    RunStart::Resumed(e) => format!("resumed at episode {e}, "),
                    RunStart::OnSlurm(task) => format!("Slurm task {task}, "),
                    _ => String::new(),
                };
                format!(
                    "{how}{wall:.1} s (train {:.1} s total), greedy success int8 {:.0}% f32 \
                     {:.0}%",
                    r.train_wall_s,
                    100.0 * r.eval_int8.success_rate,
                    100.0 * r.eval_f32.success_rate
                )
            }
            Err(e) => {
                let msg = format!("{}: {e}", spec.label());
                self.failures.push(crate::config::one_line(&msg));
                format!("FAILED: {}", crate::config::one_line(&e.to_string()))
            }
        };
        // Runs still to do, at the mean wall time of the runs this call has done.
        let eta = if self.worked.is_empty() {
            "?".to_string()
        } else {
            let mean = self.worked.iter().sum::<f64>() / self.worked.len() as f64;
            hms(mean * (self.total - self.done) as f64 / self.jobs as f64)
        };
        println!(
            "[compare] {}/{} {}: {line}; elapsed {}, ETA {eta}",
            self.done,
            self.total,
            spec.label(),
            hms(self.started.elapsed().as_secs_f64())
        );
    }
}
