//! The report's CSVs, one serde schema each: `episodes.csv` ([`EpisodeRecord`], every training
//! episode of every finished run) and `runs.csv` ([`RunRecord`], every figure of the report's
//! tables for one run, before averaging over seeds). `docs/results/check_report.py` recomputes
//! the report's tables from them.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::args::{CompareError, file_err};
use super::runs::{FinishedRun, scenario_stem};
use crate::checkpoint::write_atomically;
use crate::csvio::{self, fixed, fixed_opt};
use crate::metrics::EpisodeMetrics;

/// Name of the episodes table in `--out`.
pub const EPISODES_FILE: &str = "episodes.csv";
/// Name of the runs table in `--out`.
pub const RUNS_FILE: &str = "runs.csv";

/// One row of `episodes.csv`: a run's identity and one of its `metrics.csv` rows (the columns
/// the report uses, named and formatted as there).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct EpisodeRecord {
    /// Scenario (stem).
    pub scenario: String,
    /// Algorithm name.
    pub algo: String,
    /// Seed.
    pub seed: u64,
    /// Source scenario (stem) of a transfer run; empty for a matrix run.
    pub transfer_from: Option<String>,
    /// Episode index (0-based).
    pub episode: u32,
    /// Steps in the episode.
    #[serde(rename = "train/steps")]
    pub steps: u32,
    /// Sum of rewards.
    #[serde(rename = "train/reward", serialize_with = "fixed::<4, _>")]
    pub reward: f64,
    /// Goals reached.
    #[serde(rename = "train/goals")]
    pub goals: u32,
    /// Ended by a collision.
    #[serde(rename = "train/collision", with = "csvio::bit")]
    pub collision: bool,
    /// Cumulative training wall time at the episode's end, seconds.
    #[serde(rename = "time/wall_s", serialize_with = "fixed::<3, _>")]
    pub wall_s: f64,
}

/// One row of `runs.csv`: a finished run's training statistics, wall times and greedy
/// evaluations.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RunRecord {
    /// Scenario (stem).
    pub scenario: String,
    /// Algorithm name.
    pub algo: String,
    /// Seed.
    pub seed: u64,
    /// Source scenario (stem) of a transfer run; empty for a matrix run.
    pub transfer_from: Option<String>,
    /// Training episodes.
    pub episodes: usize,
    /// Share of training episodes without a collision.
    #[serde(rename = "train/success_rate", serialize_with = "fixed::<4, _>")]
    pub train_success_rate: f64,
    /// Goals per training episode.
    #[serde(rename = "train/goals_per_episode", serialize_with = "fixed::<4, _>")]
    pub train_goals_per_episode: f64,
    /// Steps per goal in training (empty: no goal).
    #[serde(rename = "train/steps_per_goal", serialize_with = "fixed_opt::<4, _>")]
    pub train_steps_per_goal: Option<f64>,
    /// Mean training episode reward.
    #[serde(rename = "train/mean_reward", serialize_with = "fixed::<4, _>")]
    pub train_mean_reward: f64,
    /// Mean reward of the last 100 training episodes.
    #[serde(rename = "train/mean_reward_last100", serialize_with = "fixed::<4, _>")]
    pub train_mean_reward_last100: f64,
    /// Convergence episode (empty: none).
    #[serde(rename = "train/convergence_episode")]
    pub train_convergence_episode: Option<usize>,
    /// Training wall time, seconds.
    #[serde(rename = "time/train_wall_s", serialize_with = "fixed::<3, _>")]
    pub train_wall_s: f64,
    /// Export and evaluation wall time, seconds.
    #[serde(rename = "time/export_eval_wall_s", serialize_with = "fixed::<3, _>")]
    pub export_eval_wall_s: f64,
    /// Greedy int8 success rate.
    #[serde(rename = "eval_int8/success_rate", serialize_with = "fixed::<4, _>")]
    pub int8_success_rate: f64,
    /// Greedy int8 goals per episode.
    #[serde(
        rename = "eval_int8/goals_per_episode",
        serialize_with = "fixed::<4, _>"
    )]
    pub int8_goals_per_episode: f64,
    /// Greedy int8 steps per goal (empty: no goal).
    #[serde(
        rename = "eval_int8/steps_per_goal",
        serialize_with = "fixed_opt::<4, _>"
    )]
    pub int8_steps_per_goal: Option<f64>,
    /// Greedy int8 mean episode reward.
    #[serde(rename = "eval_int8/mean_reward", serialize_with = "fixed::<4, _>")]
    pub int8_mean_reward: f64,
    /// Greedy f32 success rate.
    #[serde(rename = "eval_f32/success_rate", serialize_with = "fixed::<4, _>")]
    pub f32_success_rate: f64,
    /// Greedy f32 goals per episode.
    #[serde(
        rename = "eval_f32/goals_per_episode",
        serialize_with = "fixed::<4, _>"
    )]
    pub f32_goals_per_episode: f64,
    /// Greedy f32 steps per goal (empty: no goal).
    #[serde(
        rename = "eval_f32/steps_per_goal",
        serialize_with = "fixed_opt::<4, _>"
    )]
    pub f32_steps_per_goal: Option<f64>,
    /// Greedy f32 mean episode reward.
    #[serde(rename = "eval_f32/mean_reward", serialize_with = "fixed::<4, _>")]
    pub f32_mean_reward: f64,
    /// Goals a completed episode needs (the scenario's `completion_goals`; empty in runs
    /// finished before `completion_goals` existed).
    #[serde(rename = "eval_int8/completion_goals")]
    pub int8_completion_goals: Option<u32>,
    /// Greedy int8 share of episodes collision-free with at least that many goals.
    #[serde(
        rename = "eval_int8/completion_rate",
        serialize_with = "fixed_opt::<4, _>"
    )]
    pub int8_completion_rate: Option<f64>,
    /// Greedy int8 share of episodes collision-free with fewer goals (stalled).
    #[serde(rename = "eval_int8/stall_rate", serialize_with = "fixed_opt::<4, _>")]
    pub int8_stall_rate: Option<f64>,
}

/// The run's scenario and transfer source, as stems.
fn stems(run: &FinishedRun) -> (String, Option<String>) {
    let from = run.spec.transfer_from.as_ref();
    (
        scenario_stem(&run.spec.scenario),
        from.map(|(s, _)| scenario_stem(s)),
    )
}

impl EpisodeRecord {
    /// The row of `run`'s episode `e`.
    pub fn new(run: &FinishedRun, e: &EpisodeMetrics) -> Self {
        let (scenario, transfer_from) = stems(run);
        Self {
            scenario,
            algo: run.spec.algo.name().to_string(),
            seed: run.spec.seed,
            transfer_from,
            episode: e.episode,
            steps: e.steps,
            reward: e.reward,
            goals: e.goals,
            collision: e.collision,
            wall_s: e.wall_s,
        }
    }
}

impl From<&FinishedRun> for RunRecord {
    fn from(run: &FinishedRun) -> Self {
        let (scenario, transfer_from) = stems(run);
        let (s, i, f) = (&run.stats, &run.result.eval_int8, &run.result.eval_f32);
        Self {
            scenario,
            algo: run.spec.algo.name().to_string(),
            seed: run.spec.seed,
            transfer_from,
            episodes: s.episodes,
            train_success_rate: s.success_rate,
            train_goals_per_episode: s.goals_per_episode,
            train_steps_per_goal: s.steps_per_goal,
            train_mean_reward: s.mean_reward,
            train_mean_reward_last100: s.mean_reward_last,
            train_convergence_episode: s.convergence,
            train_wall_s: run.result.train_wall_s,
            export_eval_wall_s: run.result.export_eval_wall_s,
            int8_success_rate: i.success_rate,
            int8_goals_per_episode: i.goals_per_episode,
            int8_steps_per_goal: i.steps_per_goal,
            int8_mean_reward: i.mean_reward,
            f32_success_rate: f.success_rate,
            f32_goals_per_episode: f.goals_per_episode,
            f32_steps_per_goal: f.steps_per_goal,
            f32_mean_reward: f.mean_reward,
            int8_completion_goals: i.completion.map(|c| c.completion_goals),
            int8_completion_rate: i.completion.map(|c| c.completion_rate),
            int8_stall_rate: i.completion.map(|c| c.stall_rate),
        }
    }
}

/// Writes `episodes.csv` and `runs.csv` of `runs` into `out`; returns their paths.
pub fn write_tables(out: &Path, runs: &[&FinishedRun]) -> Result<(PathBuf, PathBuf), CompareError> {
    let episodes: Vec<EpisodeRecord> = runs
        .iter()
        .flat_map(|r| r.episodes.iter().map(|e| EpisodeRecord::new(r, e)))
        .collect();
    let table: Vec<RunRecord> = runs.iter().map(|r| RunRecord::from(*r)).collect();
    let ep = out.join(EPISODES_FILE);
    let rs = out.join(RUNS_FILE);
    write_atomically(&ep, &csvio::file(&episodes)).map_err(|e| file_err(&ep, e))?;
    write_atomically(&rs, &csvio::file(&table)).map_err(|e| file_err(&rs, e))?;
    Ok((ep, rs))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse<T: serde::de::DeserializeOwned>(bytes: &[u8]) -> Vec<T> {
        csv::Reader::from_reader(bytes)
            .deserialize()
            .collect::<Result<_, _>>()
            .unwrap()
    }

    #[test]
    fn episodes_csv_bytes_and_round_trip() {
        let row = EpisodeRecord {
            scenario: "static".into(),
            algo: "dqn".into(),
            seed: 1,
            transfer_from: None,
            episode: 0,
            steps: 89,
            reward: -776.51606,
            goals: 1,
            collision: true,
            wall_s: 0.0125,
        };
        let transfer = EpisodeRecord {
            transfer_from: Some("static".into()),
            scenario: "dynamic".into(),
            reward: 12.5,
            collision: false,
            wall_s: 3.0,
            ..row.clone()
        };
        let bytes = csvio::file([&row, &transfer]);
        assert_eq!(
            String::from_utf8(bytes.clone()).unwrap(),
            "scenario,algo,seed,transfer_from,episode,train/steps,train/reward,train/goals,\
             train/collision,time/wall_s\n\
             static,dqn,1,,0,89,-776.5161,1,1,0.013\n\
             dynamic,dqn,1,static,0,89,12.5000,1,0,3.000\n"
        );
        let back: Vec<EpisodeRecord> = parse(&bytes);
        assert_eq!(back[1], transfer);
        assert_eq!(back[0].transfer_from, None);
        assert_eq!((back[0].reward, back[0].wall_s), (-776.5161, 0.013));
    }

    #[test]
    fn runs_csv_bytes_and_round_trip() {
        let row = RunRecord {
            scenario: "static".into(),
            algo: "per-d2mqn".into(),
            seed: 3,
            transfer_from: None,
            episodes: 500,
            train_success_rate: 0.574,
            train_goals_per_episode: 3.49,
            train_steps_per_goal: Some(92.102),
            train_mean_reward: 1151.7172,
            train_mean_reward_last100: 3458.1723,
            train_convergence_episode: Some(416),
            train_wall_s: 35.249,
            export_eval_wall_s: 1.083,
            int8_success_rate: 0.99,
            int8_goals_per_episode: 6.81,
            int8_steps_per_goal: None,
            int8_mean_reward: 3630.7762,
            f32_success_rate: 1.0,
            f32_goals_per_episode: 6.76,
            f32_steps_per_goal: Some(66.5074),
            f32_mean_reward: -3582.8466,
            int8_completion_goals: Some(4),
            int8_completion_rate: Some(0.93),
            int8_stall_rate: Some(0.06),
        };
        let no_convergence = RunRecord {
            train_convergence_episode: None,
            int8_completion_goals: None,
            int8_completion_rate: None,
            int8_stall_rate: None,
            transfer_from: Some("static".into()),
            ..row.clone()
        };
        let bytes = csvio::file([&row, &no_convergence]);
        assert_eq!(
            String::from_utf8(bytes.clone()).unwrap(),
            "scenario,algo,seed,transfer_from,episodes,train/success_rate,\
             train/goals_per_episode,train/steps_per_goal,train/mean_reward,\
             train/mean_reward_last100,train/convergence_episode,time/train_wall_s,\
             time/export_eval_wall_s,eval_int8/success_rate,eval_int8/goals_per_episode,\
             eval_int8/steps_per_goal,eval_int8/mean_reward,eval_f32/success_rate,\
             eval_f32/goals_per_episode,eval_f32/steps_per_goal,eval_f32/mean_reward,\
             eval_int8/completion_goals,eval_int8/completion_rate,eval_int8/stall_rate\n\
             static,per-d2mqn,3,,500,0.5740,3.4900,92.1020,1151.7172,3458.1723,416,35.249,1.083,\
             0.9900,6.8100,,3630.7762,1.0000,6.7600,66.5074,-3582.8466,4,0.9300,0.0600\n\
             static,per-d2mqn,3,static,500,0.5740,3.4900,92.1020,1151.7172,3458.1723,,35.249,\
             1.083,0.9900,6.8100,,3630.7762,1.0000,6.7600,66.5074,-3582.8466,,,\n"
        );
        let back: Vec<RunRecord> = parse(&bytes);
        assert_eq!(back, [row, no_convergence]);
    }
}
