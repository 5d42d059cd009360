//! `report.md`, the comparison's report, the top layer of [`crate::compare`]: the paper's
//! Tables 3-5 next to ours, the greedy int8/f32 evaluations, the transfer, the set-up
//! differences, the calls that made it; with its figures ([`super::figures`]) and the CSVs
//! behind it ([`super::tables`]).
//!
//! Every figure of the report is computed from the runs' `metrics.csv` and `compare.json`
//! ([`super::runs::load_finished`], [`super::stats`]); the paper's figures are
//! [`super::paper`]'s.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use super::args::{CompareArgs, CompareError, file_err};
use super::calls::{CALLS_FILE, read_calls};
use super::figures::{scenario_figures, seed_mean, transfer_figure};
use super::paper::{
    PAPER_REWARD, PAPER_TRANSFER, TARGET_INT8_GAP, TARGETS, paper_label, paper_row,
};
use super::runs::{
    FinishedRun, RunResult, RunSpec, load_finished, matrix_scenarios, scenario_stem,
};
use super::setup::setup_differences;
use super::stats::{TrainStats, convergence_episode, mean_std, welch_difference};
use super::tables::write_tables;
use crate::checkpoint::write_atomically;
use crate::config::Algo;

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

/// The section of one scenario: training table next to the paper's, greedy evaluations,
/// ranking, our target (docs/SPEC.md section 20), figures.
fn scenario_section(
    out: &mut String,
    args: &CompareArgs,
    stem: &str,
    runs: &[&FinishedRun],
    figures: &[String],
) {
    let _ = writeln!(out, "## Scenario `{stem}`: {}\n", paper_label(stem));
    training_table(out, args, stem, runs);
    greedy_table(out, args, runs);
    ranking_lines(out, args, stem, runs);
    target_line(out, stem, runs);
    figure_list(out, figures);
}

/// The scenario's training table, each algorithm's seeds next to the paper's row, and the
/// paper's PER-D2MQN reward after convergence where it gives one.
fn training_table(out: &mut String, args: &CompareArgs, stem: &str, runs: &[&FinishedRun]) {
    let _ = writeln!(
        out,
        "Training, over the {} training episodes of each run (mean +- std over seeds; paper \
         figures from docs/SPEC.md section 7):\n",
        args.base.episodes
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
        let mine: Vec<&&FinishedRun> = runs.iter().filter(|r| r.spec.algo == algo).collect();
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
}

/// The greedy int8/f32 evaluations of each final policy, and the algorithms whose greedy
/// episodes mostly stall.
fn greedy_table(out: &mut String, args: &CompareArgs, runs: &[&FinishedRun]) {
    let _ = writeln!(
        out,
        "\nGreedy evaluation of each final policy ({} episodes, epsilon 0), int8 (policy-core, \
         the robot's runtime) and f32:\n",
        args.eval_episodes
    );
    // The scenario's `completion_goals`, as its runs recorded it (runs from before
    // `completion_goals` existed have none: their column shows "-").
    let completion = runs
        .iter()
        .find_map(|r| r.result.eval_int8.completion.map(|c| c.completion_goals))
        .map_or_else(|| "N".to_string(), |n| n.to_string());
    let _ = writeln!(
        out,
        "| algorithm | int8 success % | f32 success % | int8 - f32, points | int8 goals/episode | \
         f32 goals/episode | int8 steps/goal | int8 s/goal | int8 reward/episode | int8 completed \
         % (>= {completion} goals) | int8 stalled % |"
    );
    let _ = writeln!(out, "|---|---|---|---|---|---|---|---|---|---|---|");
    let mut stallers = Vec::new();
    for &algo in &args.algos {
        let mine: Vec<&&FinishedRun> = runs.iter().filter(|r| r.spec.algo == algo).collect();
        let get = |f: &dyn Fn(&RunResult) -> Option<f64>| -> Vec<Option<f64>> {
            mine.iter().map(|r| f(&r.result)).collect()
        };
        let _ = writeln!(
            out,
            "| {algo} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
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
            pm(
                &get(&|r| r.eval_int8.completion.map(|c| 100.0 * c.completion_rate)),
                1
            ),
            pm(
                &get(&|r| r.eval_int8.completion.map(|c| 100.0 * c.stall_rate)),
                1
            ),
        );
        let stalls: Vec<f64> = mine
            .iter()
            .filter_map(|r| r.result.eval_int8.completion.map(|c| c.stall_rate))
            .collect();
        if let Some((mean, _)) = mean_std(&stalls)
            && mean >= sim_host::rollout::STALL_FLAG_SHARE
        {
            stallers.push(format!("{algo} ({:.0}% of episodes)", 100.0 * mean));
        }
    }
    if !stallers.is_empty() {
        let _ = writeln!(
            out,
            "\n**Mostly stalls** (collision-free without completing, in at least {:.0}% of the \
             greedy episodes: circling or wandering, not avoiding): {}.",
            100.0 * sim_host::rollout::STALL_FLAG_SHARE,
            stallers.join(", ")
        );
    }
}

/// The ranking by training success, ours and the paper's, and with two algorithms or more
/// each step of ours with its interval ([`ranking_steps`]).
fn ranking_lines(out: &mut String, args: &CompareArgs, stem: &str, runs: &[&FinishedRun]) {
    let success_of = |a: Algo| -> Vec<f64> {
        runs.iter()
            .filter(|r| r.spec.algo == a)
            .map(|r| 100.0 * r.stats.success_rate)
            .collect()
    };
    let mut ours: Vec<(Algo, f64)> = args
        .algos
        .iter()
        .filter_map(|&a| mean_std(&success_of(a)).map(|(m, _)| (a, m)))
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
    if ours.len() >= 2 {
        ranking_steps(out, &ours, &success_of);
    }
}

/// Whether PER-D2MQN's greedy int8 runs meet our target for the scenario (docs/SPEC.md section
/// 20), where it has one and the runs exist.
fn target_line(out: &mut String, stem: &str, runs: &[&FinishedRun]) {
    let Some((_, target)) = TARGETS.iter().find(|(s, _)| *s == stem) else {
        return;
    };
    let v: Vec<&&FinishedRun> = runs
        .iter()
        .filter(|r| r.spec.algo == Algo::PerD2mqn)
        .collect();
    if v.is_empty() {
        return;
    }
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
        "\nTarget (docs/SPEC.md section 20), PER-D2MQN greedy int8 success >= {target:.0}%: {m:.1}% \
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

/// A section's closing list of its figures, each as an image, then a blank line.
fn figure_list(out: &mut String, figures: &[String]) {
    let _ = writeln!(out, "\nFigures:\n");
    for f in figures {
        let _ = writeln!(out, "![{f}]({f})");
    }
    let _ = writeln!(out);
}

/// Each step of a ranking (`ranked`, best first) with the 95% interval of the difference of the
/// seed means ([`welch_difference`]) and whether it is outside the seed spread.
fn ranking_steps(out: &mut String, ranked: &[(Algo, f64)], values: &dyn Fn(Algo) -> Vec<f64>) {
    let _ = writeln!(
        out,
        "\nEach step of our ranking: the difference of the seed means of training success, with \
         its 95% confidence interval (Welch's t, unequal variances). A step whose interval \
         holds 0 is not a ranking at these seeds.\n"
    );
    let _ = writeln!(
        out,
        "| step | seeds | difference, points | 95% interval | outside the spread |"
    );
    let _ = writeln!(out, "|---|---|---|---|---|");
    for pair in ranked.windows(2) {
        let (a, b) = (values(pair[0].0), values(pair[1].0));
        let seeds = format!("{} / {}", a.len(), b.len());
        let step = format!("{} > {}", pair[0].0, pair[1].0);
        let _ = match welch_difference(&a, &b) {
            Some(d) => writeln!(
                out,
                "| {step} | {seeds} | {:+.1} | [{:+.1}, {:+.1}] | {} |",
                d.diff,
                d.low,
                d.high,
                if d.resolved() { "yes" } else { "no: a tie" }
            ),
            None => writeln!(
                out,
                "| {step} | {seeds} | {:+.1} | - | - (needs two seeds each) |",
                pair[0].1 - pair[1].1
            ),
        };
    }
}

/// The knowledge-transfer section (Fig. 12): each transfer run against the same algorithm and
/// seed from scratch, table and figures.
fn transfer_section(
    r: &mut String,
    args: &CompareArgs,
    from: &str,
    done: &[FinishedRun],
    tdone: &[FinishedRun],
) -> Result<(), CompareError> {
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
         success %, transfer | scratch | success, transfer - scratch: 95% interval |"
    );
    let _ = writeln!(r, "|---|---|---|---|---|---|---|---|---|---|---|---|");
    let mut figures = Vec::new();
    for to in &args.transfer_to {
        let stem = scenario_stem(to);
        if stem == scenario_stem(from) {
            continue;
        }
        for &algo in &args.algos {
            let (with, without) = transfer_pairs(done, tdone, &stem, algo);
            if with.is_empty() {
                continue;
            }
            figures.push(transfer_row(r, args, from, &stem, algo, &with, &without)?);
        }
    }
    figure_list(r, &figures);
    Ok(())
}

/// The transfer runs of `algo` into scenario `stem`, and the matrix runs of the same algorithm,
/// scenario and seeds (the same runs from scratch).
fn transfer_pairs<'a>(
    done: &'a [FinishedRun],
    tdone: &'a [FinishedRun],
    stem: &str,
    algo: Algo,
) -> (Vec<&'a FinishedRun>, Vec<&'a FinishedRun>) {
    let with: Vec<&FinishedRun> = tdone
        .iter()
        .filter(|f| scenario_stem(&f.spec.scenario) == stem && f.spec.algo == algo)
        .collect();
    let without: Vec<&FinishedRun> = done
        .iter()
        .filter(|f| {
            scenario_stem(&f.spec.scenario) == stem
                && f.spec.algo == algo
                && with.iter().any(|w| w.spec.seed == f.spec.seed)
        })
        .collect();
    (with, without)
}

/// One row of the transfer table, the transfer runs `with` against those from scratch
/// `without`, and its figure; returns the figure's file name.
fn transfer_row(
    r: &mut String,
    args: &CompareArgs,
    from: &str,
    stem: &str,
    algo: Algo,
    with: &[&FinishedRun],
    without: &[&FinishedRun],
) -> Result<String, CompareError> {
    let (cw, cs) = (seed_mean(with), seed_mean(without));
    let conv = |c: &[f64], v: &[&FinishedRun]| {
        format!(
            "{} ({})",
            opt(convergence_episode(c, args.window).map(|x| x as f64), 0),
            v.iter()
                .map(|f| opt(f.stats.convergence.map(|x| x as f64), 0))
                .collect::<Vec<_>>()
                .join(", ")
        )
    };
    let stat = |v: &[&FinishedRun], f: &dyn Fn(&TrainStats) -> f64, d: usize| {
        pm(&v.iter().map(|r| Some(f(&r.stats))).collect::<Vec<_>>(), d)
    };
    let success = |v: &[&FinishedRun]| -> Vec<f64> {
        v.iter().map(|f| 100.0 * f.stats.success_rate).collect()
    };
    let gain = match welch_difference(&success(with), &success(without)) {
        Some(d) => format!(
            "{:+.1} [{:+.1}, {:+.1}]{}",
            d.diff,
            d.low,
            d.high,
            if d.resolved() { "" } else { ", a tie" }
        ),
        None => "-".into(),
    };
    let _ = writeln!(
        r,
        "| {stem} | {algo} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {gain} |",
        with.len(),
        conv(&cw, with),
        if without.is_empty() {
            "-".into()
        } else {
            conv(&cs, without)
        },
        stat(with, &|s| s.mean_reward, 0),
        stat(without, &|s| s.mean_reward, 0),
        stat(with, &|s| s.mean_reward_last, 0),
        stat(without, &|s| s.mean_reward_last, 0),
        stat(with, &|s| 100.0 * s.success_rate, 1),
        stat(without, &|s| 100.0 * s.success_rate, 1),
    );
    let scratch = (!without.is_empty()).then_some(cs.as_slice());
    let from = scenario_stem(from);
    transfer_figure(args, &from, stem, algo, &cw, scratch)
}

/// The report's line on the machines that trained the finished runs (each run's
/// `machines.csv`): a run is bit-identical only on the same kind of machine.
fn machines_line<'a>(runs: impl Iterator<Item = &'a FinishedRun>) -> String {
    let mut kinds: Vec<(String, usize)> = Vec::new();
    let mut unrecorded = 0;
    for run in runs {
        let sessions = crate::machine::read(&run.spec.dir);
        if sessions.is_empty() {
            unrecorded += 1;
        }
        let mut seen: Vec<String> = Vec::new();
        for kind in sessions.iter().map(crate::machine::MachineRecord::kind) {
            if seen.contains(&kind) {
                continue;
            }
            match kinds.iter_mut().find(|(k, _)| *k == kind) {
                Some((_, n)) => *n += 1,
                None => kinds.push((kind.clone(), 1)),
            }
            seen.push(kind);
        }
    }
    let mut parts: Vec<String> = kinds
        .iter()
        .map(|(k, n)| format!("{k}: {n} run(s)"))
        .collect();
    if unrecorded > 0 {
        parts.push(format!("not recorded: {unrecorded} run(s)"));
    }
    if parts.is_empty() {
        return String::new();
    }
    format!(
        "- Machines that trained the runs ({} in each run directory; a seed's digits depend on \
         the CPU's kernels, see docs/REPRODUCIBILITY.md): {}\n",
        crate::machine::MACHINES_FILE,
        parts.join("; ")
    )
}

/// The report's file name in `--out`.
pub const REPORT_FILE: &str = "report.md";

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
    let scenarios = matrix_scenarios(args);
    let mut r = String::new();
    let _ = writeln!(
        r,
        "# DQN, Duel DQN, PMR-DQN and PER-D2MQN compared (the paper's Tables 3-5, Figs. 8-12)\n"
    );
    let finished: Vec<&FinishedRun> = done.iter().chain(&tdone).collect();
    provenance_lines(&mut r, args, command, wall_s, &finished);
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
    definitions_section(&mut r, args.window);

    // Figures and tables per scenario.
    let mut all: Vec<&FinishedRun> = Vec::new();
    for stem in scenarios.iter().map(|s| scenario_stem(s)) {
        let runs: Vec<&FinishedRun> = done
            .iter()
            .filter(|f| scenario_stem(&f.spec.scenario) == stem)
            .collect();
        let figures = scenario_figures(args, &stem, &runs)?;
        scenario_section(&mut r, args, &stem, &runs, &figures);
        all.extend(runs);
    }

    if let Some(from) = &args.transfer_from {
        transfer_section(&mut r, args, from, &done, &tdone)?;
        all.extend(tdone.iter());
    }

    let (ep, rs) = write_tables(&args.out, &all)?;
    files_section(&mut r, &ep, &rs);
    let path = args.out.join(REPORT_FILE);
    write_atomically(&path, r.as_bytes()).map_err(|e| file_err(&path, e))?;
    Ok(path)
}

/// The report's opening list: the command(s), the commit, the wall times, the calls of
/// `compare` into `--out`, the machines that trained the `finished` runs.
fn provenance_lines(
    r: &mut String,
    args: &CompareArgs,
    command: &str,
    wall_s: f64,
    finished: &[&FinishedRun],
) {
    let calls = read_calls(&args.out);
    match (args.report_only, calls.last()) {
        (true, Some(made)) => {
            let _ = writeln!(
                r,
                "- Command (the last call that trained): `{}`",
                made.command
            );
            let _ = writeln!(r, "- Report rewritten by: `{command}`");
        }
        _ => {
            let _ = writeln!(r, "- Command: `{command}`");
        }
    }
    let _ = writeln!(r, "- Commit: `{}`", git_commit());
    let train_sum: f64 = finished.iter().map(|f| f.result.train_wall_s).sum();
    let ee_sum: f64 = finished.iter().map(|f| f.result.export_eval_wall_s).sum();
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
        let total: f64 = calls.iter().map(|c| c.wall_s).sum();
        let _ = writeln!(
            r,
            "- Calls of `compare` into this directory that ran to their end ({}): {} in all, \
             total wall time {total:.0} s ({:.1} min):",
            CALLS_FILE,
            calls.len(),
            total / 60.0
        );
        for c in &calls {
            let _ = writeln!(
                r,
                "  - {}: {:.0} s, {} run(s) finished: `{}`",
                c.started_utc, c.wall_s, c.runs_finished, c.command
            );
        }
    }
    r.push_str(&machines_line(finished.iter().copied()));
}

/// The report's definitions of its figures; `window` is the convergence's moving average.
fn definitions_section(r: &mut String, window: usize) {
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
        w = window
    );
    let _ = writeln!(r);
}

/// The report's list of the files beside it: `episodes` and `runs` are the CSVs' paths.
fn files_section(r: &mut String, episodes: &Path, runs: &Path) {
    let _ = writeln!(r, "## Files\n");
    let _ = writeln!(
        r,
        "- `{}`: every training episode of every finished run (from its `metrics.csv`).\n- `{}`: \
         one row per finished run, every figure of the tables above before averaging over \
         seeds.\n- `runs/SCENARIO/ALGO/seed-N/` (and `transfer/...`): each run's `config.toml`, \
         `metrics.csv`, `compare.json` (its greedy evaluations), exported model.",
        episodes.file_name().unwrap_or_default().to_string_lossy(),
        runs.file_name().unwrap_or_default().to_string_lossy()
    );
}
