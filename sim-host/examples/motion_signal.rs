//! How much of a state's motion values the robot's own motion makes (docs/SPEC.md sections 10 and
//! 24): under uniformly random actions, the mean |value| per value and period of the state with
//! motion (`history`, 8 sector changes, the earlier scan turned by the yaw change), of the same
//! sectors compared in the robot's frame (`history-robot-frame`, the first definition, which the
//! turn replaced), and of the state with others' motion (`motion`, 24 per-ray values), in a world
//! where nothing but the robot moves (`static`) and in ones where cylinders or people do. The
//! ratio of a world's mean to `static`'s is how far the values rise above the robot's own motion;
//! the state with others' motion was chosen to reach 3 on `crowd`.
//!
//! ```text
//! cargo run --release -p sim-host --no-default-features --example motion_signal -- \
//!     [--drive '{ odom_noise_trans = 0.02, odom_noise_rot = 0.02 }'] [--csv FILE]
//! ```
//!
//! The CSV has one row per sensor, drive, scenario and layout ([`Row`]):
//! `scan,drive,scenario,layout,values,mean_abs,share_over_5cm,ratio_to_static`.

use std::path::PathBuf;

use clap::Parser;
use policy_core::state::{HISTORY_CHANGE_MAX, HISTORY_SECTORS, sector_minima};
use policy_core::{STATE_LEN, StateHistory, StateLayout};
use rand::{RngExt, SeedableRng};
use serde::Serialize;

const SCENARIOS: [&str; 5] = ["static", "dynamic-robotis", "crowd", "people", "drawn"];
/// The definitions measured, by the name the tables give them.
const DEFINITIONS: [&str; 3] = ["history", "history-robot-frame", "motion"];

#[derive(Parser)]
#[command(about = "How much of the motion states' values the robot's own motion makes")]
struct Args {
    /// The drive (`none` or a TOML inline table of `DriveModel` fields).
    #[arg(long, default_value = "none")]
    drive: String,
    /// Also write the rows as CSV here.
    #[arg(long)]
    csv: Option<PathBuf>,
}

/// One CSV row.
#[derive(Serialize)]
struct Row<'a> {
    scan: &'a str,
    drive: &'a str,
    scenario: &'a str,
    layout: &'a str,
    values: usize,
    mean_abs: String,
    share_over_5cm: String,
    ratio_to_static: String,
}

/// Sum of |value|, values over 5 cm, values.
#[derive(Clone, Copy, Default)]
struct Tally(f64, usize, usize);

impl Tally {
    fn add(&mut self, v: f32) {
        self.0 += f64::from(v.abs());
        self.1 += usize::from(v.abs() > 0.05);
        self.2 += 1;
    }

    fn mean(self) -> f64 {
        self.0 / self.2 as f64
    }
}

/// The tallies of each definition over 20 random-action episodes of 300 steps.
fn measure(scenario: &str, scan: &str, drive: sim_host::DriveModel) -> [Tally; 3] {
    let params = sim_host::EnvParams {
        scan: sim_host::ScanModel::preset(scan).expect("a preset"),
        drive,
        ..sim_host::EnvParams::default()
    };
    let mut env = sim_host::Env::new(sim_host::load_scenario(scenario).unwrap(), params);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let [mut history, mut robot_frame, mut motion] = [Tally::default(); 3];
    for episode in 0..20 {
        let mut obs = env.reset(9000 + episode);
        // The state is built from the pose the robot senses (odometry), as on a robot.
        let mut histories = [StateLayout::History, StateLayout::Motion].map(StateHistory::new);
        for h in &mut histories {
            h.push(&obs.state, obs.odom);
        }
        for _ in 0..300 {
            let step = env.step(rng.random_range(0..5));
            if step.terminated || step.truncated {
                break;
            }
            let [h, m] = &mut histories;
            h.push(&step.obs.state, step.obs.odom)[STATE_LEN..]
                .iter()
                .for_each(|&v| history.add(v));
            m.push(&step.obs.state, step.obs.odom)[STATE_LEN..]
                .iter()
                .for_each(|&v| motion.add(v));
            let (before, now) = (sector_minima(&obs.state), sector_minima(&step.obs.state));
            for k in 0..HISTORY_SECTORS {
                robot_frame
                    .add((now[k] - before[k]).clamp(-HISTORY_CHANGE_MAX, HISTORY_CHANGE_MAX));
            }
            obs = step.obs;
        }
    }
    [history, robot_frame, motion]
}

fn main() -> Result<(), String> {
    let args = Args::parse();
    let drive = sim_host::DriveModel::parse_arg(&args.drive)?;
    let mut csv = match &args.csv {
        Some(path) => {
            Some(csv::Writer::from_path(path).map_err(|e| format!("{}: {e}", path.display()))?)
        }
        None => None,
    };
    for scan in ["paper", "lds02"] {
        println!("\n## scan {scan}, drive {}\n", args.drive);
        println!("| scenario | layout | mean abs value (m) | share > 5 cm | ratio to static |");
        println!("|---|---|---|---|---|");
        let rows: Vec<(&str, [Tally; 3])> = SCENARIOS
            .iter()
            .map(|&s| (s, measure(s, scan, drive)))
            .collect();
        for (scenario, tallies) in &rows {
            for (k, layout) in DEFINITIONS.iter().enumerate() {
                let t = tallies[k];
                let ratio = t.mean() / rows[0].1[k].mean();
                let share = t.1 as f64 / t.2 as f64;
                println!(
                    "| {scenario} | {layout} | {:.4} | {:.1}% | {ratio:.2} |",
                    t.mean(),
                    100.0 * share
                );
                if let Some(csv) = &mut csv {
                    csv.serialize(Row {
                        scan,
                        drive: &args.drive,
                        scenario,
                        layout,
                        values: t.2,
                        mean_abs: format!("{:.6}", t.mean()),
                        share_over_5cm: format!("{share:.6}"),
                        ratio_to_static: format!("{ratio:.4}"),
                    })
                    .map_err(|e| e.to_string())?;
                }
            }
        }
    }
    if let Some(mut csv) = csv {
        csv.flush().map_err(|e| e.to_string())?;
    }
    Ok(())
}
