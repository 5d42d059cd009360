//! Throughput measurement behind `sim-host bench`: env steps per second per scenario on one core,
//! and [`VecEnv`] scaling with threads. Timings belong here, never in tests.

use std::time::Instant;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::env::{Env, EnvParams};
use crate::scenario::Scenario;
use crate::vec_env::VecEnv;

/// One measured row.
#[derive(Clone, Debug)]
pub struct BenchRow {
    /// Scenario name.
    pub scenario: String,
    /// Number of environments.
    pub envs: usize,
    /// Threads used.
    pub threads: usize,
    /// Environment steps taken (all environments together).
    pub steps: u64,
    /// Wall-clock seconds.
    pub seconds: f64,
    /// Episodes finished (collision or truncation), all environments together.
    pub episodes: u64,
}

impl BenchRow {
    /// Environment steps per second.
    pub fn steps_per_second(&self) -> f64 {
        self.steps as f64 / self.seconds
    }
}

/// Steps one [`Env`] `steps` times with uniformly random actions (resetting after each episode).
/// Actions are drawn before the clock starts.
pub fn bench_env(scenario: &Scenario, params: &EnvParams, steps: u64) -> BenchRow {
    let mut env = Env::new(scenario.clone(), params.clone());
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let actions: Vec<usize> = (0..steps.min(1 << 20))
        .map(|_| rng.random_range(0..5))
        .collect();
    let mut seed = 0;
    let mut episodes = 0;
    env.reset(seed);
    let start = Instant::now();
    for k in 0..steps {
        let s = env.step(actions[(k as usize) % actions.len()]);
        if s.terminated || s.truncated {
            seed += 1;
            episodes += 1;
            env.reset(seed);
        }
    }
    BenchRow {
        scenario: scenario.name().to_string(),
        envs: 1,
        threads: 1,
        steps,
        seconds: start.elapsed().as_secs_f64(),
        episodes,
    }
}

/// Steps a [`VecEnv`] of `n` environments on `threads` threads for `batches` batch steps.
pub fn bench_vec_env(
    scenario: &Scenario,
    params: &EnvParams,
    n: usize,
    threads: usize,
    batches: u64,
) -> BenchRow {
    let mut venv = VecEnv::new(scenario.clone(), params.clone(), n, threads);
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let actions: Vec<Vec<usize>> = (0..64)
        .map(|_| (0..n).map(|_| rng.random_range(0..5)).collect())
        .collect();
    let mut seed = n as u64;
    let mut episodes = 0;
    let start = Instant::now();
    for b in 0..batches {
        let steps = venv.step(&actions[(b as usize) % actions.len()]);
        for (i, s) in steps.iter().enumerate() {
            if s.terminated || s.truncated {
                episodes += 1;
                seed += 1;
                venv.reset_one(i, seed);
            }
        }
    }
    BenchRow {
        scenario: scenario.name().to_string(),
        envs: n,
        threads,
        steps: batches * n as u64,
        seconds: start.elapsed().as_secs_f64(),
        episodes,
    }
}

/// Formats rows as a Markdown table.
pub fn table(rows: &[BenchRow]) -> String {
    let mut out = String::from(
        "| scenario | envs | threads | steps | seconds | episodes | env steps/s |\n|---|---:|---:|---:|---:|---:|---:|\n",
    );
    for r in rows {
        out.push_str(&format!(
            "| {} | {} | {} | {} | {:.3} | {} | {:.0} |\n",
            r.scenario,
            r.envs,
            r.threads,
            r.steps,
            r.seconds,
            r.episodes,
            r.steps_per_second()
        ));
    }
    out
}
