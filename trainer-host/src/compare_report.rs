//! `compare`'s report: `report.md` (the paper's Tables 3-5 next to ours, greedy int8/f32
//! evaluations, transfer), its figures (Figs. 8-12 style PNGs) and the CSVs behind them.
//!
//! Every figure of the report is computed here from the runs' `metrics.csv` and `compare.json`;
//! the paper's figures are the one table [`PAPER`] (SPEC section 7).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::compare::{
    CompareArgs, CompareError, EpisodeRow, RunResult, RunSpec, read_metrics, read_result,
    scenario_stem,
};
use crate::config::{Algo, TrainConfig};
use crate::plot::{ChartStyle, Curve, draw_curves, moving_average};

/// One cell of the paper's Tables 3, 4 and 5 (SPEC section 7): success rate over the 500
/// training episodes (%), mean steps and mean seconds per goal reached (None: the paper gives
/// "-").
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PaperRow {
    /// Scenario name (`static` = (a), `dynamic` = (b), `complex` = (c)).
    pub scenario: &'static str,
    /// Algorithm.
    pub algo: Algo,
    /// Success rate, percent.
    pub success_pct: f64,
    /// Mean steps per goal.
    pub steps: Option<f64>,
    /// Mean seconds per goal.
    pub seconds: Option<f64>,
}

const fn row(
    scenario: &'static str,
    algo: Algo,
    success_pct: f64,
    steps: Option<f64>,
    seconds: Option<f64>,
) -> PaperRow {
    PaperRow {
        scenario,
        algo,
        success_pct,
        steps,
        seconds,
    }
}

/// The paper's Tables 3 (a), 4 (b) and 5 (c), as SPEC section 7 copies them.
pub const PAPER: [PaperRow; 12] = [
    row("static", Algo::Dqn, 13.6, Some(161.0), Some(78.0)),
    row("static", Algo::DuelDqn, 36.2, Some(94.0), Some(45.0)),
    row("static", Algo::PmrDqn, 57.6, Some(74.0), Some(38.0)),
    row("static", Algo::PerD2mqn, 65.8, Some(64.0), Some(31.0)),
    row("dynamic", Algo::Dqn, 9.5, Some(357.0), Some(174.0)),
    row("dynamic", Algo::DuelDqn, 27.7, Some(144.0), Some(70.0)),
    row("dynamic", Algo::PmrDqn, 46.3, Some(88.0), Some(43.0)),
    row("dynamic", Algo::PerD2mqn, 52.7, Some(77.0), Some(38.0)),
    row("complex", Algo::Dqn, 0.2, None, None),
    row("complex", Algo::DuelDqn, 12.2, Some(238.0), Some(116.0)),
    row("complex", Algo::PmrDqn, 23.8, Some(167.0), Some(81.0)),
    row("complex", Algo::PerD2mqn, 44.6, Some(91.0), Some(44.0)),
];

/// The paper's average episode reward of PER-D2MQN after convergence (SPEC section 7).
pub const PAPER_REWARD: [(&str, &str); 3] = [
    ("static", "~7500"),
    ("dynamic", "~6200"),
    ("complex", "4800-6000"),
];

/// The paper's transfer result (a) -> (b) (SPEC section 7, Fig. 12).
pub const PAPER_TRANSFER: &str = "episode reward converges to ~8000 after ~130 episodes with \
transfer, unstable between 4000 and 8000 without";

/// Issue 7's targets for PER-D2MQN's greedy final policy through policy-core int8: share of
/// collision-free evaluation episodes (%), per scenario; int8 within this many points of f32.
pub const TARGETS: [(&str, f64); 3] = [("static", 90.0), ("dynamic", 85.0), ("complex", 75.0)];
/// Issue 7: int8 success within this many percentage points of f32.
pub const TARGET_INT8_GAP: f64 = 2.0;

/// The paper's label of a scenario.
fn paper_label(stem: &str) -> &'static str {
    match stem {
        "static" => "(a) static, Table 3, Fig. 8",
        "dynamic" => "(b) dynamic, Table 4, Fig. 9",
        "complex" => "(c) complex, Table 5, Fig. 10",
        _ => "not in the paper",
    }
}

/// The paper's row for a scenario and algorithm.
pub fn paper_row(stem: &str, algo: Algo) -> Option<&'static PaperRow> {
    PAPER.iter().find(|r| r.scenario == stem && r.algo == algo)
}

/// The first episode (1-based) from which the `window`-episode trailing moving average of the
/// reward stays within 10% (of its magnitude) of the final level, the mean of the moving
/// average over the last `min(50, n)` episodes; None if the last point is already outside.
pub fn convergence_episode(rewards: &[f64], window: usize) -> Option<usize> {
    if rewards.is_empty() {
        return None;
    }
    let ma = moving_average(rewards, window);
    let k = ma.len().min(50);
    let level = ma[ma.len() - k..].iter().sum::<f64>() / k as f64;
    let tol = 0.1 * level.abs();
    let mut first = None;
    for (i, v) in ma.iter().enumerate().rev() {
        if (v - level).abs() <= tol {
            first = Some(i + 1);
        } else {
            break;
        }
    }
    first
}

/// The paper's training-time figures of one run, from its `metrics.csv`.
#[derive(Clone, Debug, PartialEq)]
pub struct TrainStats {
    /// Episodes.
    pub episodes: usize,
    /// Share of episodes without a collision.
    pub success_rate: f64,
    /// Goals per episode.
    pub goals_per_episode: f64,
    /// Sum of the steps of the episodes that reached a goal over the goals they reached (None:
    /// no goal).
    pub steps_per_goal: Option<f64>,
    /// Mean episode reward.
    pub mean_reward: f64,
    /// Mean episode reward over the last `min(100, n)` episodes.
    pub mean_reward_last: f64,
    /// [`convergence_episode`].
    pub convergence: Option<usize>,
}

/// [`TrainStats`] of a run's rows.
pub fn train_stats(rows: &[EpisodeRow], window: usize) -> TrainStats {
    let n = rows.len().max(1) as f64;
    let with_goal: Vec<&EpisodeRow> = rows.iter().filter(|r| r.goals > 0).collect();
    let goals: u64 = with_goal.iter().map(|r| u64::from(r.goals)).sum();
    let steps: u64 = with_goal.iter().map(|r| u64::from(r.steps)).sum();
    let rewards: Vec<f64> = rows.iter().map(|r| r.reward).collect();
    let last = rows.len().clamp(1, 100);
    TrainStats {
        episodes: rows.len(),
        success_rate: rows.iter().filter(|r| !r.collision).count() as f64 / n,
        goals_per_episode: rows.iter().map(|r| f64::from(r.goals)).sum::<f64>() / n,
        steps_per_goal: (goals > 0).then(|| steps as f64 / goals as f64),
        mean_reward: rewards.iter().sum::<f64>() / n,
        mean_reward_last: rewards[rewards.len().saturating_sub(last)..]
            .iter()
            .sum::<f64>()
            / last as f64,
        convergence: convergence_episode(&rewards, window),
    }
}

/// Mean and sample standard deviation (None with fewer than two values).
pub fn mean_std(values: &[f64]) -> Option<(f64, Option<f64>)> {
    if values.is_empty() {
        return None;
    }
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    let std = (values.len() >= 2)
        .then(|| (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt());
    Some((mean, std))
}

/// `mean +- std` with `digits` decimals; `-` with no value; `(k of n)` when some runs have none.
fn pm(values: &[Option<f64>], digits: usize) -> String {
    let some: Vec<f64> = values.iter().flatten().copied().collect();
    let Some((mean, std)) = mean_std(&some) else {
        return "-".into();
    };
    let mut s = match std {
        Some(sd) => format!("{mean:.digits$} +- {sd:.digits$}"),
        None => format!("{mean:.digits$}"),
    };
    if some.len() < values.len() {
        let _ = write!(s, " ({} of {} runs)", some.len(), values.len());
    }
    s
}

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map_or("-".into(), |x| format!("{x:.digits$}"))
}

/// A finished run with its episodes.
struct Finished {
    spec: RunSpec,
    result: RunResult,
    rows: Vec<EpisodeRow>,
    stats: TrainStats,
}

fn load_finished(
    args: &CompareArgs,
    specs: &[RunSpec],
) -> Result<(Vec<Finished>, Vec<String>), CompareError> {
    let mut done = Vec::new();
    let mut missing = Vec::new();
    for spec in specs {
        match read_result(&spec.dir).filter(|r| r.episodes == args.episodes) {
            Some(result) => {
                let rows = read_metrics(&spec.dir)?;
                let stats = train_stats(&rows, args.window);
                done.push(Finished {
                    spec: spec.clone(),
                    result,
                    rows,
                    stats,
                });
            }
            None => missing.push(spec.label()),
        }
    }
    Ok((done, missing))
}

/// The commit of the working tree, with " (dirty)" when `git status` lists changes.
pub fn git_commit() -> String {
    let run = |args: &[&str]| {
        std::process::Command::new("git")
            .args(args)
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    };
    match run(&["rev-parse", "HEAD"]) {
        Some(head) => match run(&["status", "--porcelain"]) {
            Some(s) if s.is_empty() => head,
            Some(_) => format!("{head} (dirty)"),
            None => head,
        },
        None => "unknown (no git)".into(),
    }
}

fn file_err(path: &Path, e: impl std::fmt::Display) -> CompareError {
    CompareError::File {
        path: path.display().to_string(),
        reason: e.to_string(),
    }
}

/// Element-wise mean of equal-length curves (shortest length).
fn mean_curve(curves: &[Vec<f64>]) -> Vec<f64> {
    let n = curves.iter().map(Vec::len).min().unwrap_or(0);
    (0..n)
        .map(|i| curves.iter().map(|c| c[i]).sum::<f64>() / curves.len() as f64)
        .collect()
}

/// Moving averages of `lines` (raw values as faint points), one colour each, with a legend.
fn draw_lines(out: &Path, title: &str, lines: &[Curve], window: usize) -> Result<(), CompareError> {
    let style = ChartStyle {
        title,
        title_size: 26,
        y_desc: "episode reward (sum over the episode)",
        point_radius: 2,
        point_alpha: 0.2,
    };
    draw_curves(lines, out, window, &style)
        .map_err(|e| file_err(out, format!("plotting failed: {e}")))
}

/// What each scenario's moving obstacles do, from its scenario file.
fn motion_notes(scenario: &str, robot_speed: f32) -> String {
    let Ok(s) = sim_host::load_scenario(scenario) else {
        return format!("{scenario}: (could not be loaded)");
    };
    let mut parts = Vec::new();
    for o in &s.obstacles {
        let text = match &o.motion {
            sim_host::Motion::Static => continue,
            sim_host::Motion::Orbit {
                center,
                angular_speed,
            } => {
                let r =
                    ((o.center[0] - center[0]).powi(2) + (o.center[1] - center[1]).powi(2)).sqrt();
                let v = angular_speed.abs() * r;
                format!(
                    "cylinder r {:.2} m orbiting ({:.1}, {:.1}) at {angular_speed} rad/s, radius \
                     {r:.2} m: {v:.2} m/s ({:.1}x the robot's {robot_speed} m/s)",
                    o.radius,
                    center[0],
                    center[1],
                    v / robot_speed
                )
            }
            sim_host::Motion::RandomWalk {
                speed,
                turn_interval,
            } => format!(
                "cylinder r {:.2} m on a random walk at {speed} m/s, new heading every {}-{} s \
                 (our choice: the paper and SPEC give no speed)",
                o.radius, turn_interval[0], turn_interval[1]
            ),
        };
        if !parts.contains(&text) {
            parts.push(text);
        }
    }
    let moving = s
        .obstacles
        .iter()
        .filter(|o| o.motion != sim_host::Motion::Static)
        .count();
    if parts.is_empty() {
        format!("`{}`: no moving obstacle", scenario_stem(scenario))
    } else {
        format!(
            "`{}`: {moving} moving: {}",
            scenario_stem(scenario),
            parts.join("; ")
        )
    }
}

fn setup_differences(args: &CompareArgs, scenarios: &[String]) -> String {
    let env = sim_host::EnvParams::default();
    let c = TrainConfig::default();
    let period = env.control_period;
    let ratios: Vec<f64> = PAPER
        .iter()
        .filter_map(|r| Some(r.seconds? / r.steps?))
        .collect();
    let paper_period = ratios.iter().sum::<f64>() / ratios.len() as f64;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "- **Simulator.** Ours is `sim-host`: a 2D world on Rapier/parry (24-ray LIDAR by ray \
         casts, Gaussian noise sd {} m; the robot moves along exact unicycle arcs with no \
         inertia, slip or motor dynamics; obstacles are moved kinematically). The paper used \
         Gazebo (3D physics) under ROS.",
        env.lidar_noise_sd
    );
    let _ = writeln!(
        s,
        "- **Control period.** {period} s of simulated time per step (one action per LDS-01 scan \
         at 5 Hz). The paper's Tables 3-5 imply {paper_period:.2} s per step (mean of its \
         seconds / steps), because its Gazebo ran in wall-clock time with training inline. Our \
         seconds per goal are steps x {period} s: **compare steps, not seconds.**"
    );
    let _ = writeln!(
        s,
        "- **Success.** As the paper: the share of the {} training episodes (epsilon-greedy, \
         epsilon {} x {}^episode, floor {}) that end without a collision. An episode ends at a \
         collision (terminal) or after {} steps (time limit, truncated; ROBOTIS); reaching a goal \
         does not end it (the goal respawns, ROBOTIS), so a successful episode may hold any \
         number of goals, none included. The paper does not state its step limit.",
        args.episodes, c.epsilon_start, c.epsilon_decay, c.epsilon_min, args.max_steps
    );
    let _ = writeln!(
        s,
        "- **Steps per goal in training.** `metrics.csv` records steps and goals per episode, \
         not per goal, so the training figure is the steps of the episodes that reached a goal \
         over the goals they reached: an upper bound, since it counts each such episode's steps \
         after its last goal. The greedy evaluation counts exactly (steps since the episode \
         start or the previous goal, mean over goals reached)."
    );
    let _ = writeln!(
        s,
        "- **Moving obstacles** (from the scenario files; robot speed {} m/s):",
        env.actions.linear
    );
    for sc in scenarios {
        let _ = writeln!(s, "  - {}", motion_notes(sc, env.actions.linear));
    }
    let _ = writeln!(
        s,
        "- **Reward.** Paper Eq. 11-15: goal {:+}, collision {}, step `{} r_yaw r_d`, {} when an \
         obstacle is nearer than {} m (ROBOTIS stage 4 used +1000 / -500).",
        env.goal_reward,
        env.collision_reward,
        env.yaw_scale,
        env.obstacle_reward,
        env.obstacle_distance
    );
    let _ = writeln!(
        s,
        "- **Hyperparameters.** Table 2: Adam lr {}, gamma {}, batch {}, buffer {}, hard target \
         copy every {} environment steps. Not in the paper, ours: one gradient step per \
         environment step from {} stored transitions, Adam eps {:e}, inputs normalised as the \
         exported model does, PER alpha {} / beta {} -> {} / eps {:e} (Schaul et al.), Munchausen \
         alpha {} / tau {} / l0 {} (Vieillard et al.), loss {:?}.",
        c.lr,
        c.gamma,
        c.batch_size,
        c.buffer_size,
        c.target_update,
        c.learning_starts,
        c.adam_eps,
        c.per_alpha,
        c.per_beta_start,
        c.per_beta_end,
        c.per_eps,
        c.m_alpha,
        c.m_tau,
        c.m_clip,
        c.loss
    );
    let _ = writeln!(
        s,
        "- **Seeds.** {} seed(s) per cell ({}), mean +- sample standard deviation; the paper \
         reports one figure per cell and does not say how many runs it made.",
        args.seeds.len(),
        args.seeds
            .iter()
            .map(u64::to_string)
            .collect::<Vec<_>>()
            .join(", ")
    );
    let _ = writeln!(
        s,
        "- **Greedy evaluation** (not in the paper): each final policy, exported to policy-core's \
         int8 format (activation scales calibrated on {} episodes), run for {} episodes with \
         epsilon 0 through the int8 runtime and through the f32 network, on evaluation seeds \
         apart from the training seeds.",
        args.calibration_episodes, args.eval_episodes
    );
    let _ = writeln!(
        s,
        "- **Transfer** (Fig. 12): the target run starts from the source run's final online \
         network (as online and target network), with an empty replay buffer, a fresh Adam and \
         epsilon from {} again; the paper does not say what it carried over.",
        c.epsilon_start
    );
    s
}

fn scenario_section(
    out: &mut String,
    args: &CompareArgs,
    stem: &str,
    runs: &[&Finished],
    figures: &[String],
) {
    let _ = writeln!(out, "## Scenario `{stem}`: {}\n", paper_label(stem));
    let _ = writeln!(
        out,
        "Training, over the {} training episodes of each run (mean +- std over seeds; paper \
         figures from SPEC section 7):\n",
        args.episodes
    );
    let period32 = sim_host::EnvParams::default().control_period;
    let _ = writeln!(
        out,
        "| algorithm | seeds | success % | paper success % | steps/goal | paper steps | s/goal \
         (x {period32} s) | paper s | goals/episode | reward/episode | reward/episode, last 100 \
         | convergence episode |"
    );
    let _ = writeln!(out, "|---|---|---|---|---|---|---|---|---|---|---|---|");
    let period = f64::from(period32);
    for &algo in &args.algos {
        let mine: Vec<&&Finished> = runs.iter().filter(|r| r.spec.algo == algo).collect();
        let paper = paper_row(stem, algo);
        let get = |f: &dyn Fn(&TrainStats) -> Option<f64>| -> Vec<Option<f64>> {
            mine.iter().map(|r| f(&r.stats)).collect()
        };
        let _ = writeln!(
            out,
            "| {algo} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            mine.len(),
            pm(&get(&|s| Some(100.0 * s.success_rate)), 1),
            paper.map_or("-".into(), |p| format!("{:.1}", p.success_pct)),
            pm(&get(&|s| s.steps_per_goal), 1),
            opt(paper.and_then(|p| p.steps), 0),
            pm(&get(&|s| s.steps_per_goal.map(|x| x * period)), 1),
            opt(paper.and_then(|p| p.seconds), 0),
            pm(&get(&|s| Some(s.goals_per_episode)), 2),
            pm(&get(&|s| Some(s.mean_reward)), 0),
            pm(&get(&|s| Some(s.mean_reward_last)), 0),
            pm(&get(&|s| s.convergence.map(|c| c as f64)), 0),
        );
    }
    if let Some((_, r)) = PAPER_REWARD.iter().find(|(s, _)| *s == stem) {
        let _ = writeln!(
            out,
            "\nThe paper's PER-D2MQN episode reward after convergence here: {r}."
        );
    }
    let _ = writeln!(
        out,
        "\nGreedy evaluation of each final policy ({} episodes, epsilon 0), int8 (policy-core, \
         the robot's runtime) and f32:\n",
        args.eval_episodes
    );
    let _ = writeln!(
        out,
        "| algorithm | int8 success % | f32 success % | int8 - f32, points | int8 goals/episode | \
         f32 goals/episode | int8 steps/goal | int8 s/goal | int8 reward/episode |"
    );
    let _ = writeln!(out, "|---|---|---|---|---|---|---|---|---|");
    for &algo in &args.algos {
        let mine: Vec<&&Finished> = runs.iter().filter(|r| r.spec.algo == algo).collect();
        let get = |f: &dyn Fn(&RunResult) -> Option<f64>| -> Vec<Option<f64>> {
            mine.iter().map(|r| f(&r.result)).collect()
        };
        let _ = writeln!(
            out,
            "| {algo} | {} | {} | {} | {} | {} | {} | {} | {} |",
            pm(&get(&|r| Some(100.0 * r.eval_int8.success_rate)), 1),
            pm(&get(&|r| Some(100.0 * r.eval_f32.success_rate)), 1),
            pm(
                &get(&|r| Some(100.0 * (r.eval_int8.success_rate - r.eval_f32.success_rate))),
                1
            ),
            pm(&get(&|r| Some(r.eval_int8.goals_per_episode)), 2),
            pm(&get(&|r| Some(r.eval_f32.goals_per_episode)), 2),
            pm(&get(&|r| r.eval_int8.steps_per_goal), 1),
            pm(&get(&|r| r.eval_int8.seconds_per_goal), 1),
            pm(&get(&|r| Some(r.eval_int8.mean_reward)), 0),
        );
    }
    // Ranking by training success, ours and the paper's.
    let mut ours: Vec<(Algo, f64)> = args
        .algos
        .iter()
        .filter_map(|&a| {
            let v: Vec<f64> = runs
                .iter()
                .filter(|r| r.spec.algo == a)
                .map(|r| r.stats.success_rate)
                .collect();
            mean_std(&v).map(|(m, _)| (a, m))
        })
        .collect();
    ours.sort_by(|a, b| b.1.total_cmp(&a.1));
    let mut paper: Vec<(Algo, f64)> = ours
        .iter()
        .filter_map(|(a, _)| paper_row(stem, *a).map(|p| (*a, p.success_pct)))
        .collect();
    paper.sort_by(|a, b| b.1.total_cmp(&a.1));
    let names = |v: &[(Algo, f64)]| {
        v.iter()
            .map(|(a, _)| a.name())
            .collect::<Vec<_>>()
            .join(" > ")
    };
    if !ours.is_empty() {
        let _ = writeln!(
            out,
            "\nRanking by training success rate: ours {}; paper {}{}.",
            names(&ours),
            if paper.len() == ours.len() {
                names(&paper)
            } else {
                "-".into()
            },
            if paper.len() == ours.len() {
                if names(&ours) == names(&paper) {
                    " (the same)"
                } else {
                    " (**differs**)"
                }
            } else {
                ""
            }
        );
    }
    if let Some((_, target)) = TARGETS.iter().find(|(s, _)| *s == stem) {
        let v: Vec<&&Finished> = runs
            .iter()
            .filter(|r| r.spec.algo == Algo::PerD2mqn)
            .collect();
        if !v.is_empty() {
            let int8: Vec<f64> = v
                .iter()
                .map(|r| 100.0 * r.result.eval_int8.success_rate)
                .collect();
            let gap: Vec<f64> = v
                .iter()
                .map(|r| 100.0 * (r.result.eval_int8.success_rate - r.result.eval_f32.success_rate))
                .collect();
            let (m, _) = mean_std(&int8).expect("non-empty");
            let worst_gap = gap.iter().fold(0.0f64, |a, g| a.max(g.abs()));
            let _ = writeln!(
                out,
                "\nIssue 7 target, PER-D2MQN greedy int8 success >= {target:.0}%: {m:.1}% \
                 (mean over {} seed(s)) - {}; int8 within {TARGET_INT8_GAP} points of f32 in every \
                 run: largest gap {worst_gap:.1} points - {}.",
                v.len(),
                if m >= *target {
                    "met".to_string()
                } else {
                    format!("**not met**, short by {:.1} points", target - m)
                },
                if worst_gap <= TARGET_INT8_GAP {
                    "met"
                } else {
                    "**not met**"
                }
            );
        }
    }
    let _ = writeln!(out, "\nFigures:\n");
    for f in figures {
        let _ = writeln!(out, "![{f}]({f})");
    }
    let _ = writeln!(out);
}

fn write_csvs(out: &Path, runs: &[&Finished]) -> Result<(PathBuf, PathBuf), CompareError> {
    let mut episodes = String::from(
        "scenario,algo,seed,transfer_from,episode,train/steps,train/reward,train/goals,\
         train/collision,time/wall_s\n",
    );
    let mut table = String::from(
        "scenario,algo,seed,transfer_from,episodes,train/success_rate,train/goals_per_episode,\
         train/steps_per_goal,train/mean_reward,train/mean_reward_last100,\
         train/convergence_episode,time/train_wall_s,time/export_eval_wall_s,\
         eval_int8/success_rate,eval_int8/goals_per_episode,eval_int8/steps_per_goal,\
         eval_int8/mean_reward,eval_f32/success_rate,eval_f32/goals_per_episode,\
         eval_f32/steps_per_goal,eval_f32/mean_reward\n",
    );
    let o = |v: Option<f64>| v.map_or(String::new(), |x| format!("{x:.4}"));
    for r in runs {
        let stem = scenario_stem(&r.spec.scenario);
        let from = r
            .spec
            .transfer_from
            .as_ref()
            .map_or(String::new(), |(s, _)| scenario_stem(s));
        for e in &r.rows {
            let _ = writeln!(
                episodes,
                "{stem},{},{},{from},{},{},{:.4},{},{},{:.3}",
                r.spec.algo,
                r.spec.seed,
                e.episode,
                e.steps,
                e.reward,
                e.goals,
                u8::from(e.collision),
                e.wall_s
            );
        }
        let s = &r.stats;
        let (i, f) = (&r.result.eval_int8, &r.result.eval_f32);
        let _ = writeln!(
            table,
            "{stem},{},{},{from},{},{:.4},{:.4},{},{:.4},{:.4},{},{:.3},{:.3},{:.4},{:.4},{},{:.4},\
             {:.4},{:.4},{},{:.4}",
            r.spec.algo,
            r.spec.seed,
            s.episodes,
            s.success_rate,
            s.goals_per_episode,
            o(s.steps_per_goal),
            s.mean_reward,
            s.mean_reward_last,
            s.convergence.map_or(String::new(), |c| c.to_string()),
            r.result.train_wall_s,
            r.result.export_eval_wall_s,
            i.success_rate,
            i.goals_per_episode,
            o(i.steps_per_goal),
            i.mean_reward,
            f.success_rate,
            f.goals_per_episode,
            o(f.steps_per_goal),
            f.mean_reward
        );
    }
    let ep = out.join("episodes.csv");
    let rs = out.join("runs.csv");
    crate::checkpoint::write_atomically(&ep, episodes.as_bytes()).map_err(|e| file_err(&ep, e))?;
    crate::checkpoint::write_atomically(&rs, table.as_bytes()).map_err(|e| file_err(&rs, e))?;
    Ok((ep, rs))
}

/// Writes `report.md`, its figures and CSVs into `args.out` from the finished runs among
/// `matrix` and `transfer`; returns the report's path.
pub fn write_report(
    args: &CompareArgs,
    command: &str,
    matrix: &[RunSpec],
    transfer: &[RunSpec],
    wall_s: f64,
) -> Result<PathBuf, CompareError> {
    std::fs::create_dir_all(&args.out).map_err(|e| file_err(&args.out, e))?;
    let (done, mut missing) = load_finished(args, matrix)?;
    let (tdone, tmissing) = load_finished(args, transfer)?;
    missing.extend(tmissing);
    let scenarios = crate::compare::matrix_scenarios(args);
    let mut r = String::new();
    let _ = writeln!(
        r,
        "# DQN, Duel DQN, PMR-DQN and PER-D2MQN compared (the paper's Tables 3-5, Figs. 8-12)\n"
    );
    let calls = crate::compare::read_calls(&args.out);
    match (args.report_only, calls.last()) {
        (true, Some((_, _, _, made))) => {
            let _ = writeln!(r, "- Command (the last call that trained): `{made}`");
            let _ = writeln!(r, "- Report rewritten by: `{command}`");
        }
        _ => {
            let _ = writeln!(r, "- Command: `{command}`");
        }
    }
    let _ = writeln!(r, "- Commit: `{}`", git_commit());
    let train_sum: f64 = done
        .iter()
        .chain(&tdone)
        .map(|f| f.result.train_wall_s)
        .sum();
    let ee_sum: f64 = done
        .iter()
        .chain(&tdone)
        .map(|f| f.result.export_eval_wall_s)
        .sum();
    let _ = writeln!(
        r,
        "- Wall time: {wall_s:.0} s for the call that wrote this report ({}); the runs' own \
         times sum to {train_sum:.0} s training + {ee_sum:.0} s export and evaluation.",
        if args.report_only {
            "`--report-only`: no training"
        } else {
            "runs finished by earlier calls were skipped"
        }
    );
    if !calls.is_empty() {
        let total: f64 = calls.iter().map(|c| c.1).sum();
        let _ = writeln!(
            r,
            "- Calls of `compare` into this directory that ran to their end ({}): {} in all, \
             total wall time {total:.0} s ({:.1} min):",
            crate::compare::CALLS_FILE,
            calls.len(),
            total / 60.0
        );
        for (at, wall, runs, cmd) in &calls {
            let _ = writeln!(r, "  - {at}: {wall:.0} s, {runs} run(s) finished: `{cmd}`");
        }
    }
    let _ = writeln!(
        r,
        "- Runs finished: {} of {}{}\n",
        done.len() + tdone.len(),
        matrix.len() + transfer.len(),
        if missing.is_empty() {
            String::new()
        } else {
            format!(
                "; **not finished (left out of every figure below)**: {}",
                missing.join(", ")
            )
        }
    );
    let _ = writeln!(r, "## Differences in set-up from the paper\n");
    r.push_str(&setup_differences(args, &scenarios));
    let _ = writeln!(r, "\n## Definitions\n");
    let period = sim_host::EnvParams::default().control_period;
    let _ = writeln!(
        r,
        "- success %: episodes without a collision / episodes.\n- steps/goal: see \
         \"Steps per goal in training\" above; s/goal = steps/goal x {period} s (simulated \
         time).\n- goals/episode: goals reached / episodes.\n- reward/episode: the sum of the \
         step rewards of an episode (the paper's \"cumulative reward\"), mean over episodes.\n\
         - convergence episode: the first episode (1-based) from which the {w}-episode trailing \
         moving average of the episode reward stays within 10% (of its magnitude) of its final \
         level, the mean of that moving average over the last 50 episodes (all of them if \
         fewer); `-` if its last point is already outside.\n- mean +- std: over seeds, sample \
         standard deviation (n - 1); one value alone has no std.",
        w = args.window
    );
    let _ = writeln!(r);

    // Figures and tables per scenario.
    let mut all: Vec<&Finished> = Vec::new();
    for stem in scenarios.iter().map(|s| scenario_stem(s)) {
        let runs: Vec<&Finished> = done
            .iter()
            .filter(|f| scenario_stem(&f.spec.scenario) == stem)
            .collect();
        let mut figures = Vec::new();
        for &algo in &args.algos {
            let dirs: Vec<PathBuf> = runs
                .iter()
                .filter(|f| f.spec.algo == algo)
                .map(|f| f.spec.dir.clone())
                .collect();
            if dirs.is_empty() {
                continue;
            }
            let name = format!("fig-reward-{stem}-{algo}.png");
            crate::plot::plot(&dirs, &args.out.join(&name), args.window).map_err(|e| {
                CompareError::Run {
                    run: name.clone(),
                    source: e,
                }
            })?;
            figures.push(name);
        }
        let lines: Vec<Curve> = args
            .algos
            .iter()
            .filter_map(|&algo| {
                let curves: Vec<Vec<f64>> = runs
                    .iter()
                    .filter(|f| f.spec.algo == algo)
                    .map(|f| f.rows.iter().map(|e| e.reward).collect())
                    .collect();
                (!curves.is_empty()).then(|| Curve {
                    label: format!("{algo}, mean of {} seed(s)", curves.len()),
                    rewards: mean_curve(&curves),
                })
            })
            .collect();
        if !lines.is_empty() {
            let name = format!("fig-overlay-{stem}.png");
            draw_lines(
                &args.out.join(&name),
                &format!("Scenario {stem}: episode reward, the algorithms overlaid (Fig. 11)"),
                &lines,
                args.window,
            )?;
            figures.push(name);
        }
        scenario_section(&mut r, args, &stem, &runs, &figures);
        all.extend(runs);
    }

    if let Some(from) = &args.transfer_from {
        let _ = writeln!(r, "## Knowledge transfer (Fig. 12)\n");
        let _ = writeln!(
            r,
            "Each algorithm and seed trained in `{}`, then trained in the target scenario from \
             those weights (`train --init-from`), against the same algorithm and seed trained \
             in the target from scratch (the matrix run). The paper (a) -> (b): {PAPER_TRANSFER}. \
             Curves: the seed-mean episode reward (the paper's \"cumulative reward\"); \
             convergence episode as defined above, of the seed-mean curve and (in brackets) of \
             each seed.\n",
            scenario_stem(from)
        );
        let _ = writeln!(
            r,
            "| target | algorithm | seeds | convergence, transfer | convergence, scratch | \
             reward/episode, transfer | scratch | last 100, transfer | last 100, scratch | \
             success %, transfer | scratch |"
        );
        let _ = writeln!(r, "|---|---|---|---|---|---|---|---|---|---|---|");
        let mut figures = Vec::new();
        for to in &args.transfer_to {
            let stem = scenario_stem(to);
            if stem == scenario_stem(from) {
                continue;
            }
            for &algo in &args.algos {
                let with: Vec<&Finished> = tdone
                    .iter()
                    .filter(|f| scenario_stem(&f.spec.scenario) == stem && f.spec.algo == algo)
                    .collect();
                let without: Vec<&Finished> = done
                    .iter()
                    .filter(|f| {
                        scenario_stem(&f.spec.scenario) == stem
                            && f.spec.algo == algo
                            && with.iter().any(|w| w.spec.seed == f.spec.seed)
                    })
                    .collect();
                if with.is_empty() {
                    continue;
                }
                let curve = |v: &[&Finished]| {
                    mean_curve(
                        &v.iter()
                            .map(|f| f.rows.iter().map(|e| e.reward).collect())
                            .collect::<Vec<Vec<f64>>>(),
                    )
                };
                let (cw, cs) = (curve(&with), curve(&without));
                let conv = |c: &[f64], v: &[&Finished]| {
                    format!(
                        "{} ({})",
                        opt(convergence_episode(c, args.window).map(|x| x as f64), 0),
                        v.iter()
                            .map(|f| opt(f.stats.convergence.map(|x| x as f64), 0))
                            .collect::<Vec<_>>()
                            .join(", ")
                    )
                };
                let stat = |v: &[&Finished], f: &dyn Fn(&TrainStats) -> f64, d: usize| {
                    pm(&v.iter().map(|r| Some(f(&r.stats))).collect::<Vec<_>>(), d)
                };
                let _ = writeln!(
                    r,
                    "| {stem} | {algo} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
                    with.len(),
                    conv(&cw, &with),
                    if without.is_empty() {
                        "-".into()
                    } else {
                        conv(&cs, &without)
                    },
                    stat(&with, &|s| s.mean_reward, 0),
                    stat(&without, &|s| s.mean_reward, 0),
                    stat(&with, &|s| s.mean_reward_last, 0),
                    stat(&without, &|s| s.mean_reward_last, 0),
                    stat(&with, &|s| 100.0 * s.success_rate, 1),
                    stat(&without, &|s| 100.0 * s.success_rate, 1),
                );
                let mut lines = vec![Curve {
                    label: format!("{algo} in {stem}, from {}", scenario_stem(from)),
                    rewards: cw,
                }];
                if !without.is_empty() {
                    lines.push(Curve {
                        label: format!("{algo} in {stem}, from scratch"),
                        rewards: cs,
                    });
                }
                let name = format!("fig-transfer-{}-to-{stem}-{algo}.png", scenario_stem(from));
                draw_lines(
                    &args.out.join(&name),
                    &format!(
                        "{algo}: {} -> {stem} vs {stem} from scratch (Fig. 12)",
                        scenario_stem(from)
                    ),
                    &lines,
                    args.window,
                )?;
                figures.push(name);
            }
        }
        let _ = writeln!(r, "\nFigures:\n");
        for f in &figures {
            let _ = writeln!(r, "![{f}]({f})");
        }
        let _ = writeln!(r);
        all.extend(tdone.iter());
    }

    let (ep, rs) = write_csvs(&args.out, &all)?;
    let _ = writeln!(r, "## Files\n");
    let _ = writeln!(
        r,
        "- `{}`: every training episode of every finished run (from its `metrics.csv`).\n- `{}`: \
         one row per finished run, every figure of the tables above before averaging over \
         seeds.\n- `runs/SCENARIO/ALGO/seed-N/` (and `transfer/...`): each run's `config.toml`, \
         `metrics.csv`, `compare.json` (its greedy evaluations), exported model.",
        ep.file_name().unwrap_or_default().to_string_lossy(),
        rs.file_name().unwrap_or_default().to_string_lossy()
    );
    let path = args.out.join("report.md");
    crate::checkpoint::write_atomically(&path, r.as_bytes()).map_err(|e| file_err(&path, e))?;
    Ok(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn convergence_is_where_the_average_enters_the_band_for_good() {
        // Ten episodes at 0, then 100 at 1000: the 5-episode average reaches 900+ at episode 15.
        let mut r = vec![0.0; 10];
        r.extend(std::iter::repeat_n(1000.0, 100));
        assert_eq!(convergence_episode(&r, 5), Some(15));
        // A curve that leaves the band at the end never converged.
        let mut r = vec![1000.0; 100];
        r.extend(std::iter::repeat_n(0.0, 5));
        assert_eq!(convergence_episode(&r, 1), None);
    }

    #[test]
    fn train_stats_follow_the_paper_definitions() {
        let row = |steps, goals, collision| EpisodeRow {
            episode: 0,
            steps,
            reward: 1.0,
            goals,
            collision,
            wall_s: 0.0,
        };
        let s = train_stats(
            &[
                row(100, 2, true),
                row(500, 3, false),
                row(40, 0, true),
                row(500, 0, false),
            ],
            20,
        );
        assert_eq!(s.success_rate, 0.5);
        assert_eq!(s.goals_per_episode, 5.0 / 4.0);
        assert_eq!(s.steps_per_goal, Some(600.0 / 5.0));
    }

    #[test]
    fn paper_table_is_complete() {
        for stem in ["static", "dynamic", "complex"] {
            for algo in [Algo::Dqn, Algo::DuelDqn, Algo::PmrDqn, Algo::PerD2mqn] {
                assert!(paper_row(stem, algo).is_some(), "{stem} {algo}");
            }
        }
        assert_eq!(
            paper_row("static", Algo::PerD2mqn).unwrap().success_pct,
            65.8
        );
    }
}
