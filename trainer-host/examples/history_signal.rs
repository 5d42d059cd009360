//! How much of the state with motion's range change is the robot's own motion (docs/SPEC.md
//! section 10): mean
//! |change| per sector and share of changes above 5 cm, under uniformly random actions, in a world
//! where nothing else moves (`static`) and in ones where cylinders do. Two definitions side by
//! side: the sector changes compared in the robot's frame (the first definition, commit 2ea496e),
//! and policy-core's `StateHistory`, which turns the previous scan by the robot's yaw change
//! (rounded to whole 15-degree rays) before comparing.
//!
//! ```text
//! cargo run --release -p trainer-host --example history_signal
//! ```

use policy_core::state::{HISTORY_CHANGE_MAX, HISTORY_SECTORS, sector_minima};
use policy_core::{STATE_LEN, StateHistory, StateLayout};
use rand::{RngExt, SeedableRng};

fn main() {
    println!("| scenario | definition | mean abs change (m) | share > 5 cm |");
    println!("|---|---|---|---|");
    for scenario in ["static", "dynamic-robotis", "crowd"] {
        let mut env = sim_host::Env::new(
            sim_host::load_scenario(scenario).unwrap(),
            sim_host::EnvParams::default(),
        );
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        // [robot frame, StateHistory]: (sum of |change|, changes over 5 cm, count)
        let mut sums = [(0.0f64, 0usize, 0usize); 2];
        let mut add = |d: usize, c: f32| {
            sums[d].0 += f64::from(c.abs());
            sums[d].1 += usize::from(c.abs() > 0.05);
            sums[d].2 += 1;
        };
        for episode in 0..20 {
            let mut obs = env.reset(9000 + episode);
            let mut history = StateHistory::new(StateLayout::History);
            history.push(&obs.state, obs.pose);
            for _ in 0..300 {
                let step = env.step(rng.random_range(0..5));
                if step.terminated || step.truncated {
                    break;
                }
                let (before, now) = (sector_minima(&obs.state), sector_minima(&step.obs.state));
                for k in 0..HISTORY_SECTORS {
                    add(
                        0,
                        (now[k] - before[k]).clamp(-HISTORY_CHANGE_MAX, HISTORY_CHANGE_MAX),
                    );
                }
                for &c in &history.push(&step.obs.state, step.obs.pose)[STATE_LEN..] {
                    add(1, c);
                }
                obs = step.obs;
            }
        }
        for (d, name) in [
            (0, "robot frame"),
            (1, "turned by the yaw change (StateHistory)"),
        ] {
            let (sum, big, n) = sums[d];
            println!(
                "| {scenario} | {name} | {:.4} | {:.1}% |",
                sum / n as f64,
                100.0 * big as f64 / n as f64
            );
        }
    }
}
