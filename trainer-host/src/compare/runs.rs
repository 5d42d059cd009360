//! The runs of a comparison and their records on disk: which runs, in which order ([`plan`]) and
//! where ([`run_dir`], [`transfer_dir`]); a finished run's `compare.json` ([`RunResult`]); the
//! finished runs as the report reads them ([`load_finished`]).

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use sim_host::rollout::{Completion, Figures};

use super::args::{CompareArgs, CompareError, file_err, run_err};
use super::stats::{TrainStats, train_stats};
use crate::checkpoint::write_atomically;
use crate::config::Algo;
use crate::metrics::EpisodeMetrics;
use crate::run::read_metrics;

/// File a finished run's figures are written to, last: its presence marks the run finished.
pub const RESULT_FILE: &str = "compare.json";
/// Name of the exported model inside each run directory.
pub const MODEL_FILE: &str = "policy.postcard";

/// The short name of a scenario argument: `static`, or a TOML path's file stem.
pub fn scenario_stem(scenario: &str) -> String {
    Path::new(scenario)
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| scenario.to_string())
}

/// One run of the comparison (serialised into the plans of [`super::slurm`]'s tasks).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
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

/// A greedy evaluation's figures as `compare.json` keeps them: [`crate::eval::EvalReport`]'s, whose
/// completion figures are absent in runs finished before they existed.
pub type EvalFigures = Figures<Option<Completion>>;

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

/// Reads a run's `compare.json` (None: not finished).
pub fn read_result(dir: &Path) -> Option<RunResult> {
    let text = std::fs::read_to_string(dir.join(RESULT_FILE)).ok()?;
    serde_json::from_str(&text).ok()
}

/// [`read_result`] of a run finished with `episodes` training episodes (None: not finished, or
/// finished with another budget).
pub fn finished_result(dir: &Path, episodes: u32) -> Option<RunResult> {
    read_result(dir).filter(|r| r.episodes == episodes)
}

/// Writes a run's `compare.json` (atomically: a run that has it is finished).
pub fn write_result(dir: &Path, result: &RunResult) -> Result<(), CompareError> {
    let path = dir.join(RESULT_FILE);
    let json = serde_json::to_string_pretty(result).expect("a RunResult serialises");
    write_atomically(&path, json.as_bytes()).map_err(|e| file_err(&path, e))
}

/// A finished run as the report reads it: its plan entry, `compare.json`, `metrics.csv` and the
/// statistics of its episodes.
#[derive(Clone, Debug)]
pub struct FinishedRun {
    /// The run.
    pub spec: RunSpec,
    /// Its `compare.json`.
    pub result: RunResult,
    /// Its `metrics.csv`.
    pub episodes: Vec<EpisodeMetrics>,
    /// [`train_stats`] of the episodes.
    pub stats: TrainStats,
}

impl FinishedRun {
    /// The reward of each episode, in order.
    pub fn rewards(&self) -> Vec<f64> {
        self.episodes.iter().map(|e| e.reward).collect()
    }
}

/// The finished runs among `specs` and the labels of the others.
pub fn load_finished(
    args: &CompareArgs,
    specs: &[RunSpec],
) -> Result<(Vec<FinishedRun>, Vec<String>), CompareError> {
    let mut done = Vec::new();
    let mut missing = Vec::new();
    for spec in specs {
        match finished_result(&spec.dir, args.base.episodes) {
            Some(result) => {
                let episodes = read_metrics(&spec.dir).map_err(run_err(&spec.dir))?;
                let stats = train_stats(&episodes, args.window);
                done.push(FinishedRun {
                    spec: spec.clone(),
                    result,
                    episodes,
                    stats,
                });
            }
            None => missing.push(spec.label()),
        }
    }
    Ok((done, missing))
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
    fn scenario_stem_of_a_path_is_its_file_stem() {
        assert_eq!(scenario_stem("static"), "static");
        assert_eq!(scenario_stem("tests/data/easy.toml"), "easy");
    }
}
