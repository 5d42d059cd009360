//! Timing of one gradient step (`trainer-host bench`): the learner's update on a replay buffer
//! filled with random transitions, so it measures the update alone (sampling, target, loss,
//! backward, Adam, priority write-back), not the simulator. `tools/bench/update_bench.sh` runs it
//! beside the same update in PyTorch eager.

use std::time::Instant;

use rand::{RngExt, SeedableRng};

use crate::config::{Algo, TrainConfig};
use crate::learner::Learner;
use crate::nets::{N_ACTIONS, STATE_LEN};

/// The timing of a benchmark run.
#[derive(Clone, Debug, PartialEq)]
pub struct BenchReport {
    /// Algorithm.
    pub algo: Algo,
    /// Batch size.
    pub batch_size: usize,
    /// libtorch threads.
    pub threads: u32,
    /// Timed updates.
    pub updates: u32,
    /// Median over repeats of the mean time per update, microseconds.
    pub us_per_update: f64,
    /// Fastest repeat's mean, microseconds.
    pub best_us_per_update: f64,
    /// Median over repeats of the process CPU time per update (user + system), microseconds;
    /// on a shared machine it is steadier than wall time. NaN where `/proc` is not readable.
    pub cpu_us_per_update: f64,
}

/// CPU time (user + system) of this process so far, seconds, from `/proc/self/stat` (clock
/// ticks of 10 ms).
fn cpu_seconds() -> f64 {
    let Ok(stat) = std::fs::read_to_string("/proc/self/stat") else {
        return f64::NAN;
    };
    // Fields after the parenthesised command name; utime and stime are fields 14 and 15.
    let Some(rest) = stat.rsplit(')').next() else {
        return f64::NAN;
    };
    let fields: Vec<&str> = rest.split_whitespace().collect();
    let ticks = |i: usize| fields.get(i).and_then(|f| f.parse::<f64>().ok());
    match (ticks(11), ticks(12)) {
        (Some(u), Some(s)) => (u + s) / 100.0,
        _ => f64::NAN,
    }
}

/// Runs `repeats` rounds of `updates` updates after a warm-up, on `fill` random transitions.
pub fn bench(algo: Algo, threads: u32, updates: u32, repeats: u32, fill: usize) -> BenchReport {
    let config = TrainConfig {
        algo,
        threads,
        ..TrainConfig::default()
    };
    tch::set_num_threads(threads as i32);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let mut learner = Learner::new(&config, &mut rng);
    let random_state = |rng: &mut rand_chacha::ChaCha8Rng| -> [f32; STATE_LEN] {
        core::array::from_fn(|_| rng.random::<f32>())
    };
    for _ in 0..fill {
        let s = random_state(&mut rng);
        let n = random_state(&mut rng);
        let a = rng.random_range(0..N_ACTIONS);
        let r = rng.random_range(-5.0f32..5.0);
        let d = if rng.random::<f64>() < 0.01 {
            0.0
        } else {
            0.99
        };
        learner.remember(&s, a, r, d, &n);
    }
    for _ in 0..200 {
        learner.update(0.5, &mut rng);
    }
    let mut means = Vec::new();
    let mut cpu = Vec::new();
    for _ in 0..repeats.max(1) {
        let t = Instant::now();
        let c = cpu_seconds();
        for _ in 0..updates {
            learner.update(0.5, &mut rng);
        }
        means.push(t.elapsed().as_secs_f64() * 1e6 / f64::from(updates.max(1)));
        cpu.push((cpu_seconds() - c) * 1e6 / f64::from(updates.max(1)));
    }
    means.sort_by(f64::total_cmp);
    cpu.sort_by(f64::total_cmp);
    BenchReport {
        algo,
        batch_size: config.batch_size,
        threads,
        updates,
        us_per_update: means[means.len() / 2],
        best_us_per_update: means[0],
        cpu_us_per_update: cpu[cpu.len() / 2],
    }
}
