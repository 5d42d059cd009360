//! One run of the comparison brought to finished ([`run_one`]: train, export, evaluate, write
//! `compare.json`), what every executor runs for each run, and the progress line `compare`
//! prints for it ([`Progress`]).
//!
//! Resuming: `compare.json` is written (atomically) only once a run is trained, exported and
//! evaluated, so a run that has it is finished and is never touched again. A run directory with a
//! checkpoint but no `compare.json` was killed: it goes on with the trainer's `--resume` (exact
//! resume from the last checkpoint; a no-op if training had finished), then is exported and
//! evaluated. A directory killed before its first checkpoint holds nothing to resume and starts
//! again.

use std::time::Instant;

use super::args::{CompareArgs, CompareError, file_err, run_err};
use super::runs::{EvalFigures, MODEL_FILE, RunResult, RunSpec, finished_result, write_result};
use crate::checkpoint::{CHECKPOINT_FILE, write_atomically};
use crate::config::TrainConfig;
use crate::eval::EvalOptions;
use crate::train::{
    CONFIG_FILE, METRICS_FILE, ProgressMode, TrainOptions, read_metrics, read_run_config,
};

/// The configuration of a run of the comparison: `TrainConfig`'s defaults (SPEC section 6) but
/// for the scenario, algorithm, seed, episodes, step limit and checkpoint interval.
pub fn run_config(args: &CompareArgs, spec: &RunSpec) -> TrainConfig {
    TrainConfig {
        scenario: spec.scenario.clone(),
        algo: spec.algo,
        seed: spec.seed,
        episodes: args.episodes,
        max_steps: args.max_steps,
        checkpoint_every: args.checkpoint_every,
        threads: 1,
        ..TrainConfig::default()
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
    if let Some(result) = finished_result(&spec.dir, args.episodes) {
        return Ok((result, RunStart::Skipped));
    }
    let failed = || run_err(&spec.dir);
    let config = run_config(args, spec);
    let ckpt = spec.dir.join(CHECKPOINT_FILE);
    let start = if ckpt.exists() {
        let existing = read_run_config(&spec.dir).map_err(failed())?;
        if existing != config {
            let extended = TrainConfig {
                episodes: existing.episodes,
                ..config.clone()
            };
            if extended != existing || existing.episodes > config.episodes {
                return Err(CompareError::Args(format!(
                    "{} holds a run with another configuration; move it away or choose another \
                     --out",
                    spec.dir.display()
                )));
            }
            // A shorter run of the same configuration: extend it, as `train --resume
            // --episodes N` does.
            let path = spec.dir.join(CONFIG_FILE);
            write_atomically(&path, config.to_toml().as_bytes()).map_err(|e| file_err(&path, e))?;
        }
        let (state, _) = crate::train::read_checkpoint(&spec.dir).map_err(failed())?;
        RunStart::Resumed(state.episodes_done)
    } else {
        // Killed before its first checkpoint: nothing to resume.
        for name in [METRICS_FILE, CONFIG_FILE] {
            let path = spec.dir.join(name);
            if path.exists() {
                std::fs::remove_file(&path).map_err(|e| file_err(&path, e))?;
            }
        }
        RunStart::Fresh
    };
    let options = TrainOptions {
        out: spec.dir.clone(),
        resume: matches!(start, RunStart::Resumed(_)),
        init_from: match (&start, &spec.transfer_from) {
            (RunStart::Fresh, Some((_, from))) => Some(from.clone()),
            _ => None,
        },
        progress: ProgressMode::Quiet,
    };
    crate::train::train(&config, &options).map_err(failed())?;
    let after_train = Instant::now();
    let model = spec.dir.join(MODEL_FILE);
    crate::export::export(&spec.dir, &model, args.calibration_episodes).map_err(failed())?;
    let eval = |float: bool| {
        crate::eval::eval(&EvalOptions {
            model: model.clone(),
            scenario: spec.scenario.clone(),
            episodes: args.eval_episodes,
            float,
            seed: spec.seed,
            max_steps: args.max_steps,
            trajectory: None,
            bus_codec: false,
        })
        .map_err(failed())
    };
    let int8 = eval(false)?;
    let f32 = eval(true)?;
    let episodes = read_metrics(&spec.dir).map_err(failed())?;
    let result = RunResult {
        scenario: spec.scenario.clone(),
        algo: spec.algo.name().to_string(),
        seed: spec.seed,
        episodes: args.episodes,
        transfer_from: spec.transfer_from.as_ref().map(|(s, _)| s.clone()),
        train_wall_s: episodes.last().map_or(0.0, |e| e.wall_s),
        export_eval_wall_s: after_train.elapsed().as_secs_f64(),
        eval_int8: EvalFigures::from(&int8),
        eval_f32: EvalFigures::from(&f32),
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
