//! `compare`: the paper's experiment matrix (algorithms x scenarios x seeds), run through the
//! library's own [`train`](crate::train::train), [`export`](crate::export::export),
//! [`eval`](crate::eval::eval) and [`plot`](crate::plot::plot), then summarised in `report.md`
//! ([`crate::compare_report`]).
//!
//! Layout of `--out`: `runs/SCENARIO/ALGO/seed-N/` (one training run each, plus its exported
//! `policy.postcard`/`policy.safetensors` and `compare.json`, the run's figures), with
//! `--transfer-from` also `transfer/SRC-to-DST/ALGO/seed-N/`; `report.md`, the PNGs,
//! `episodes.csv` (every training episode of every run) and `runs.csv` (one row per run).
//!
//! Resuming: `compare.json` is written (atomically) only once a run is trained, exported and
//! evaluated, so a run that has it is finished and is never touched again. A run directory with a
//! checkpoint but no `compare.json` was killed: it goes on with the trainer's `--resume` (exact
//! resume from the last checkpoint; a no-op if training had finished), then is exported and
//! evaluated. A directory killed before its first checkpoint holds nothing to resume and starts
//! again.

use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::sync::{Mutex, mpsc};
use std::time::Instant;

use serde::{Deserialize, Serialize};

use crate::checkpoint::{CHECKPOINT_FILE, write_atomically};
use crate::config::{Algo, TrainConfig};
use crate::eval::{EvalOptions, EvalReport};
use crate::train::{
    CONFIG_FILE, METRICS_FILE, ProgressMode, TrainError, TrainOptions, read_run_config,
};

/// File a finished run's figures are written to, last: its presence marks the run finished.
pub const RESULT_FILE: &str = "compare.json";
/// Name of the exported model inside each run directory.
pub const MODEL_FILE: &str = "policy.postcard";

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

/// The short name of a scenario argument: `static`, or a TOML path's file stem.
pub fn scenario_stem(scenario: &str) -> String {
    Path::new(scenario)
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| scenario.to_string())
}

/// One run of the comparison.
#[derive(Clone, Debug, PartialEq)]
pub struct RunSpec {
    /// Scenario as given (name or path).
    pub scenario: String,
    /// Algorithm.
    pub algo: Algo,
    /// Seed.
    pub seed: u64,
    /// The run directory.
    pub dir: PathBuf,
    /// For a transfer run: the scenario (as given) and run directory it starts from.
    pub transfer_from: Option<(String, PathBuf)>,
}

impl RunSpec {
    /// `static/per-d2mqn/seed-1` or `static-to-dynamic/per-d2mqn/seed-1`.
    pub fn label(&self) -> String {
        let scenario = match &self.transfer_from {
            Some((from, _)) => format!(
                "{}-to-{}",
                scenario_stem(from),
                scenario_stem(&self.scenario)
            ),
            None => scenario_stem(&self.scenario),
        };
        format!("{scenario}/{}/seed-{}", self.algo, self.seed)
    }
}

/// The matrix run directory of a scenario, algorithm and seed.
pub fn run_dir(out: &Path, scenario: &str, algo: Algo, seed: u64) -> PathBuf {
    out.join("runs")
        .join(scenario_stem(scenario))
        .join(algo.name())
        .join(format!("seed-{seed}"))
}

/// The transfer run directory.
pub fn transfer_dir(out: &Path, from: &str, to: &str, algo: Algo, seed: u64) -> PathBuf {
    out.join("transfer")
        .join(format!("{}-to-{}", scenario_stem(from), scenario_stem(to)))
        .join(algo.name())
        .join(format!("seed-{seed}"))
}

/// The scenarios the matrix trains: `--scenarios`, plus the source and targets of a transfer.
pub fn matrix_scenarios(args: &CompareArgs) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    let extra = args.transfer_from.iter().chain(
        args.transfer_from
            .iter()
            .flat_map(|_| args.transfer_to.iter()),
    );
    for s in args.scenarios.iter().chain(extra) {
        if !out.iter().any(|o| scenario_stem(o) == scenario_stem(s)) {
            out.push(s.clone());
        }
    }
    out
}

/// The runs, in order: the matrix seed by seed (so that a stopped comparison has every
/// algorithm and scenario for its first seeds), then the transfer runs.
pub fn plan(args: &CompareArgs) -> (Vec<RunSpec>, Vec<RunSpec>) {
    let scenarios = matrix_scenarios(args);
    let mut matrix = Vec::new();
    for &seed in &args.seeds {
        for scenario in &scenarios {
            for &algo in &args.algos {
                matrix.push(RunSpec {
                    scenario: scenario.clone(),
                    algo,
                    seed,
                    dir: run_dir(&args.out, scenario, algo, seed),
                    transfer_from: None,
                });
            }
        }
    }
    let mut transfer = Vec::new();
    if let Some(from) = &args.transfer_from {
        for &seed in &args.seeds {
            for to in &args.transfer_to {
                if scenario_stem(to) == scenario_stem(from) {
                    continue;
                }
                for &algo in &args.algos {
                    transfer.push(RunSpec {
                        scenario: to.clone(),
                        algo,
                        seed,
                        dir: transfer_dir(&args.out, from, to, algo, seed),
                        transfer_from: Some((from.clone(), run_dir(&args.out, from, algo, seed))),
                    });
                }
            }
        }
    }
    (matrix, transfer)
}

/// A greedy evaluation's figures (from [`EvalReport`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EvalFigures {
    /// Episodes.
    pub episodes: u32,
    /// Share of episodes without a collision.
    pub success_rate: f64,
    /// Goals per episode.
    pub goals_per_episode: f64,
    /// Mean steps per goal reached (null with no goal).
    pub steps_per_goal: Option<f64>,
    /// Mean simulated seconds per goal reached (null with no goal).
    pub seconds_per_goal: Option<f64>,
    /// Mean episode reward.
    pub mean_reward: f64,
}

impl From<&EvalReport> for EvalFigures {
    fn from(r: &EvalReport) -> Self {
        let finite = |x: f64| x.is_finite().then_some(x);
        Self {
            episodes: r.episodes,
            success_rate: r.success_rate,
            goals_per_episode: r.goals_per_episode,
            steps_per_goal: finite(r.steps_per_goal),
            seconds_per_goal: finite(r.seconds_per_goal),
            mean_reward: r.mean_reward,
        }
    }
}

/// What `compare.json` holds: a finished run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunResult {
    /// Scenario as given.
    pub scenario: String,
    /// Algorithm name.
    pub algo: String,
    /// Seed.
    pub seed: u64,
    /// Training episodes.
    pub episodes: u32,
    /// Source scenario of a transfer run.
    pub transfer_from: Option<String>,
    /// Training wall time, seconds (cumulative over resumes, from `metrics.csv`).
    pub train_wall_s: f64,
    /// Export and both evaluations, wall seconds (of the call that finished the run).
    pub export_eval_wall_s: f64,
    /// Greedy evaluation through policy-core's int8 runtime.
    pub eval_int8: EvalFigures,
    /// Greedy evaluation through the f32 network.
    pub eval_f32: EvalFigures,
}

/// One row of `metrics.csv`, the columns the report uses.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EpisodeRow {
    /// Episode index (0-based).
    pub episode: u32,
    /// Steps.
    pub steps: u32,
    /// Episode reward (sum of step rewards).
    pub reward: f64,
    /// Goals reached.
    pub goals: u32,
    /// Ended by a collision.
    pub collision: bool,
    /// Cumulative training wall time, s.
    pub wall_s: f64,
}

/// Reads a run's `metrics.csv`.
pub fn read_metrics(run: &Path) -> Result<Vec<EpisodeRow>, CompareError> {
    let path = run.join(METRICS_FILE);
    let bad = |reason: String| CompareError::File {
        path: path.display().to_string(),
        reason,
    };
    let mut reader = csv::Reader::from_path(&path).map_err(|e| bad(e.to_string()))?;
    let headers = reader.headers().map_err(|e| bad(e.to_string()))?.clone();
    let col = |name: &str| {
        headers
            .iter()
            .position(|h| h == name)
            .ok_or_else(|| bad(format!("no {name} column")))
    };
    let (c_ep, c_steps, c_reward, c_goals, c_coll, c_wall) = (
        col("episode")?,
        col("train/steps")?,
        col("train/reward")?,
        col("train/goals")?,
        col("train/collision")?,
        col("time/wall_s")?,
    );
    let mut rows = Vec::new();
    for (i, record) in reader.records().enumerate() {
        let record = record.map_err(|e| bad(crate::config::one_line(&e.to_string())))?;
        let field = |c: usize| -> Result<f64, CompareError> {
            record
                .get(c)
                .and_then(|v| v.parse::<f64>().ok())
                .ok_or_else(|| {
                    bad(format!(
                        "row {}: bad column {}",
                        i + 1,
                        headers[c].to_owned()
                    ))
                })
        };
        rows.push(EpisodeRow {
            episode: field(c_ep)? as u32,
            steps: field(c_steps)? as u32,
            reward: field(c_reward)?,
            goals: field(c_goals)? as u32,
            collision: field(c_coll)? != 0.0,
            wall_s: field(c_wall)?,
        });
    }
    Ok(rows)
}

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

/// Reads a finished run's `compare.json` (None: not finished).
pub fn read_result(dir: &Path) -> Option<RunResult> {
    let text = std::fs::read_to_string(dir.join(RESULT_FILE)).ok()?;
    serde_json::from_str(&text).ok()
}

/// How a run was handled.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RunStart {
    /// Finished before: nothing done.
    Skipped,
    /// Trained from the start.
    Fresh,
    /// Resumed from a checkpoint at this episode.
    Resumed(u32),
}

fn run_err(spec: &RunSpec) -> impl FnOnce(TrainError) -> CompareError + '_ {
    move |source| CompareError::Run {
        run: spec.dir.display().to_string(),
        source,
    }
}

fn file_err(path: &Path, e: impl std::fmt::Display) -> CompareError {
    CompareError::File {
        path: path.display().to_string(),
        reason: e.to_string(),
    }
}

/// Brings one run to finished: trains (fresh or resumed), exports, evaluates int8 and f32, and
/// writes `compare.json`. A run that has `compare.json` is left as it is.
pub fn run_one(args: &CompareArgs, spec: &RunSpec) -> Result<(RunResult, RunStart), CompareError> {
    if let Some(result) = read_result(&spec.dir).filter(|r| r.episodes == args.episodes) {
        return Ok((result, RunStart::Skipped));
    }
    let config = run_config(args, spec);
    let ckpt = spec.dir.join(CHECKPOINT_FILE);
    let start = if ckpt.exists() {
        let existing = read_run_config(&spec.dir).map_err(run_err(spec))?;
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
        let (state, _) = crate::train::read_checkpoint(&spec.dir).map_err(run_err(spec))?;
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
    crate::train::train(&config, &options).map_err(run_err(spec))?;
    let after_train = Instant::now();
    let model = spec.dir.join(MODEL_FILE);
    crate::export::export(&spec.dir, &model, args.calibration_episodes).map_err(run_err(spec))?;
    let eval = |float: bool| {
        crate::eval::eval(&EvalOptions {
            model: model.clone(),
            scenario: spec.scenario.clone(),
            episodes: args.eval_episodes,
            float,
            seed: spec.seed,
            max_steps: args.max_steps,
            trajectory: None,
        })
        .map_err(run_err(spec))
    };
    let int8 = eval(false)?;
    let f32 = eval(true)?;
    let metrics = read_metrics(&spec.dir)?;
    let result = RunResult {
        scenario: spec.scenario.clone(),
        algo: spec.algo.name().to_string(),
        seed: spec.seed,
        episodes: args.episodes,
        transfer_from: spec.transfer_from.as_ref().map(|(s, _)| s.clone()),
        train_wall_s: metrics.last().map_or(0.0, |r| r.wall_s),
        export_eval_wall_s: after_train.elapsed().as_secs_f64(),
        eval_int8: EvalFigures::from(&int8),
        eval_f32: EvalFigures::from(&f32),
    };
    let path = spec.dir.join(RESULT_FILE);
    let json = serde_json::to_string_pretty(&result).expect("a RunResult serialises");
    write_atomically(&path, json.as_bytes()).map_err(|e| file_err(&path, e))?;
    Ok((result, start))
}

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

fn hms(s: f64) -> String {
    let s = s.max(0.0).round() as u64;
    format!("{}h{:02}m{:02}s", s / 3600, (s / 60) % 60, s % 60)
}

/// Runs `specs` on `jobs` worker threads, printing one line per finished run.
fn run_pool(
    args: &CompareArgs,
    specs: &[RunSpec],
    jobs: usize,
    counter: &mut (usize, usize),
    failures: &mut Vec<String>,
    started: Instant,
) {
    let total = counter.1;
    let queue = Mutex::new(specs.iter().cloned().collect::<VecDeque<_>>());
    let (tx, rx) = mpsc::channel();
    std::thread::scope(|scope| {
        for _ in 0..jobs.min(specs.len()).max(1) {
            let tx = tx.clone();
            let queue = &queue;
            scope.spawn(move || {
                loop {
                    let Some(spec) = queue.lock().expect("queue lock").pop_front() else {
                        break;
                    };
                    let t = Instant::now();
                    let result = run_one(args, &spec);
                    if tx.send((spec, result, t.elapsed().as_secs_f64())).is_err() {
                        break;
                    }
                }
            });
        }
        drop(tx);
        let mut worked: Vec<f64> = Vec::new();
        for (spec, result, wall) in rx {
            counter.0 += 1;
            let line = match result {
                Ok((_, RunStart::Skipped)) => "finished before, skipped".to_string(),
                Ok((r, start)) => {
                    worked.push(wall);
                    let how = match start {
                        RunStart::Resumed(e) => format!("resumed at episode {e}, "),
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
                    failures.push(crate::config::one_line(&msg));
                    format!("FAILED: {}", crate::config::one_line(&e.to_string()))
                }
            };
            // Runs still to do, at the mean wall time of the runs this call has done.
            let eta = if worked.is_empty() {
                "?".to_string()
            } else {
                let mean = worked.iter().sum::<f64>() / worked.len() as f64;
                hms(mean * (total - counter.0) as f64 / jobs as f64)
            };
            println!(
                "[compare] {}/{total} {}: {line}; elapsed {}, ETA {eta}",
                counter.0,
                spec.label(),
                hms(started.elapsed().as_secs_f64())
            );
        }
    });
}

/// File in `--out` with one line per `compare` call that ran to its end: start (UTC), wall
/// seconds, runs it finished, command.
pub const CALLS_FILE: &str = "calls.csv";

/// The current time as `YYYY-MM-DDTHH:MM:SSZ`.
pub fn utc_now() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let (days, rem) = ((secs / 86_400) as i64, secs % 86_400);
    // Civil date from days since 1970-01-01 (H. Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}-{month:02}-{day:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        (rem / 60) % 60,
        rem % 60
    )
}

fn log_call(
    out: &Path,
    started_at: String,
    wall_s: f64,
    runs: usize,
    command: &str,
) -> Result<(), CompareError> {
    use std::io::Write;
    let path = out.join(CALLS_FILE);
    let new = !path.exists();
    let mut f = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&path)
        .map_err(|e| file_err(&path, e))?;
    let mut line = String::new();
    if new {
        line.push_str("started_utc,wall_s,runs_finished,command\n");
    }
    line.push_str(&format!(
        "{started_at},{wall_s:.1},{runs},\"{}\"\n",
        command.replace('"', "'")
    ));
    f.write_all(line.as_bytes()).map_err(|e| file_err(&path, e))
}

/// Reads `calls.csv`: (start, wall seconds, runs finished, command) per call.
pub fn read_calls(out: &Path) -> Vec<(String, f64, usize, String)> {
    let Ok(mut reader) = csv::Reader::from_path(out.join(CALLS_FILE)) else {
        return Vec::new();
    };
    reader
        .records()
        .filter_map(|r| {
            let r = r.ok()?;
            Some((
                r.get(0)?.to_string(),
                r.get(1)?.parse().ok()?,
                r.get(2)?.parse().ok()?,
                r.get(3)?.to_string(),
            ))
        })
        .collect()
}

/// Runs the comparison and writes the report. `command` is the command line, for the report.
pub fn compare(args: &CompareArgs, command: &str) -> Result<CompareSummary, CompareError> {
    if args.algos.is_empty() || args.scenarios.is_empty() || args.seeds.is_empty() {
        return Err(CompareError::Args(
            "--algos, --scenarios and --seeds each need at least one value".into(),
        ));
    }
    if args.episodes == 0 || args.eval_episodes == 0 {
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
    let started = Instant::now();
    let started_at = utc_now();
    let jobs = args
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .max(1);
    let (matrix, transfer) = plan(args);
    let total = matrix.len() + transfer.len();
    let mut failures = Vec::new();
    let before = matrix
        .iter()
        .chain(&transfer)
        .filter(|s| read_result(&s.dir).is_some_and(|r| r.episodes == args.episodes))
        .count();
    if !args.report_only {
        std::fs::create_dir_all(&args.out).map_err(|e| file_err(&args.out, e))?;
        println!(
            "[compare] {total} runs ({before} finished before), {jobs} at a time, into {}",
            args.out.display()
        );
        let mut counter = (0usize, total);
        run_pool(args, &matrix, jobs, &mut counter, &mut failures, started);
        run_pool(args, &transfer, jobs, &mut counter, &mut failures, started);
    }
    let finished = matrix
        .iter()
        .chain(&transfer)
        .filter(|s| read_result(&s.dir).is_some_and(|r| r.episodes == args.episodes))
        .count();
    let wall_s = started.elapsed().as_secs_f64();
    if !args.report_only {
        log_call(&args.out, started_at, wall_s, finished - before, command)?;
    }
    let report = crate::compare_report::write_report(args, command, &matrix, &transfer, wall_s)?;
    println!(
        "[compare] {finished}/{total} runs finished; report {} ({})",
        report.display(),
        hms(wall_s)
    );
    if let Some(first) = failures.first() {
        return Err(CompareError::Failed {
            failed: failures.len(),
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plan_orders_seed_by_seed_and_adds_transfer_scenarios() {
        let args = CompareArgs {
            algos: vec![Algo::Dqn, Algo::PerD2mqn],
            scenarios: vec!["dynamic".into()],
            seeds: vec![1, 2],
            transfer_from: Some("static".into()),
            ..CompareArgs::default()
        };
        let (matrix, transfer) = plan(&args);
        assert_eq!(matrix.len(), 2 * 2 * 2);
        assert_eq!(matrix[0].label(), "dynamic/dqn/seed-1");
        assert_eq!(matrix[3].label(), "static/per-d2mqn/seed-1");
        assert_eq!(matrix[4].seed, 2);
        assert_eq!(transfer.len(), 2 * 2);
        assert_eq!(transfer[0].label(), "static-to-dynamic/dqn/seed-1");
        assert_eq!(
            transfer[0].transfer_from.as_ref().unwrap().1,
            run_dir(&args.out, "static", Algo::Dqn, 1)
        );
    }

    #[test]
    fn utc_now_is_an_iso_date() {
        let now = utc_now();
        assert_eq!(now.len(), 20, "{now}");
        assert!(now.starts_with("20") && now.ends_with('Z'), "{now}");
    }

    #[test]
    fn scenario_stem_of_a_path_is_its_file_stem() {
        assert_eq!(scenario_stem("static"), "static");
        assert_eq!(scenario_stem("tests/data/easy.toml"), "easy");
    }
}
