//! `trainer-host compare` end to end, with tiny budgets: the smoke matrix writes a report with
//! every section, figures from the runs' own metrics and every figure file; a transfer run starts
//! from the source run's weights; a compare whose runs were left finished / half done (or that
//! was killed with SIGKILL) resumes without redoing the finished runs.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use trainer_host::metrics::EpisodeMetrics;
use trainer_host::run::read_metrics;

mod common;
use common::{BIN, easy_scenario, ok, scratch};

/// The tiny-budget compare flags shared by the tests.
fn tiny<'a>(out: &'a str, scenario: &'a str, algos: &'a str, episodes: &'a str) -> Vec<&'a str> {
    vec![
        "compare",
        "--algos",
        algos,
        "--scenarios",
        scenario,
        "--seeds",
        "1",
        "--episodes",
        episodes,
        "--max-steps",
        "60",
        "--eval-episodes",
        "3",
        "--calibration-episodes",
        "1",
        "--checkpoint-every",
        "1",
        "--jobs",
        "2",
        "--out",
        out,
    ]
}

fn metrics_rows(run: &Path) -> Vec<EpisodeMetrics> {
    read_metrics(run).unwrap()
}

/// `rows` as `metrics.csv` writes them, byte for byte.
fn as_written(rows: &[EpisodeMetrics]) -> Vec<u8> {
    trainer_host::csvio::rows(rows)
}

/// [`as_written`] with the wall time (the one column a rerun changes) zeroed.
fn without_wall(rows: &[EpisodeMetrics]) -> Vec<u8> {
    let rows: Vec<_> = rows
        .iter()
        .map(|r| EpisodeMetrics { wall_s: 0.0, ..*r })
        .collect();
    as_written(&rows)
}

fn mtime(path: &Path) -> std::time::SystemTime {
    std::fs::metadata(path).unwrap().modified().unwrap()
}

#[test]
fn smoke_compare_writes_every_section_and_figure() {
    let dir = scratch("compare-smoke");
    let out = dir.join("cmp");
    let out_s = out.display().to_string();
    let easy = easy_scenario();
    let stdout = ok(&tiny(&out_s, &easy, "dqn,per-d2mqn", "3"));
    assert!(stdout.contains("2/2 runs finished"), "{stdout}");
    assert_eq!(
        stdout.matches("[compare] ").count(),
        4,
        "a start line, one per run, a summary: {stdout}"
    );
    assert!(stdout.contains("ETA"), "{stdout}");

    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    for section in [
        "- Command: `",
        "- Commit: `",
        "- Wall time: ",
        "- Calls of `compare` into this directory that ran to their end (calls.csv): 1 in all",
        "## Differences in set-up from the paper",
        "**Simulator.**",
        "**Control period.**",
        "**Success.**",
        "**Moving obstacles**",
        "## Definitions",
        "convergence episode: the first episode",
        "## Scenario `easy`",
        "| algorithm | seeds | success % | paper success % | steps/goal |",
        "| algorithm | int8 success % | f32 success % |",
        "Ranking by training success rate",
        "## Files",
    ] {
        assert!(
            report.contains(section),
            "report lacks {section:?}:\n{report}"
        );
    }
    assert!(report.contains("--episodes 3"), "the exact command");
    assert!(!report.contains("not finished"), "{report}");
    for figure in [
        "fig-reward-easy-dqn.png",
        "fig-reward-easy-per-d2mqn.png",
        "fig-overlay-easy.png",
    ] {
        let bytes = std::fs::read(out.join(figure)).unwrap_or_else(|e| panic!("{figure}: {e}"));
        assert_eq!(&bytes[1..4], b"PNG", "{figure} is not a PNG");
        assert!(
            report.contains(&format!("]({figure})")),
            "{figure} not in the report"
        );
    }

    // The table's training success is the share of collision-free rows of the run's metrics.csv.
    for algo in ["dqn", "per-d2mqn"] {
        let run = out.join("runs/easy").join(algo).join("seed-1");
        let rows = metrics_rows(&run);
        assert_eq!(rows.len(), 3);
        let free = rows.iter().filter(|r| !r.collision).count();
        let line = format!("| {algo} | 1 | {:.1} |", 100.0 * free as f64 / 3.0);
        assert!(report.contains(&line), "no {line:?} in:\n{report}");
        assert!(run.join("policy.postcard").exists());
        assert!(run.join("compare.json").exists());
    }
    let episodes = std::fs::read_to_string(out.join("episodes.csv")).unwrap();
    assert_eq!(episodes.lines().count(), 1 + 2 * 3);
    let runs = std::fs::read_to_string(out.join("runs.csv")).unwrap();
    assert_eq!(runs.lines().count(), 1 + 2);

    // The paper's own scenario gets the paper's figures next to ours.
    let out2 = dir.join("cmp-static");
    let out2_s = out2.display().to_string();
    ok(&tiny(&out2_s, "static", "per-d2mqn", "2"));
    let report = std::fs::read_to_string(out2.join("report.md")).unwrap();
    assert!(report.contains("(a) static, Table 3"), "{report}");
    assert!(
        report.contains("| 65.8 | "),
        "paper success next to ours:\n{report}"
    );
    assert!(
        report.contains("Target (docs/SPEC.md section 20), PER-D2MQN"),
        "{report}"
    );
}

#[test]
fn transfer_run_starts_from_the_source_weights() {
    let dir = scratch("compare-transfer");
    let out = dir.join("cmp");
    let out_s = out.display().to_string();
    let easy = easy_scenario();
    let mut args = tiny(&out_s, &easy, "duel-dqn", "3");
    args.extend(["--transfer-from", "static", "--transfer-to", &easy]);
    let stdout = ok(&args);
    assert!(stdout.contains("3/3 runs finished"), "{stdout}");
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(
        report.contains("## Knowledge transfer (Fig. 12)"),
        "{report}"
    );
    assert!(report.contains("| easy | duel-dqn | 1 |"), "{report}");
    let figure = out.join("fig-transfer-static-to-easy-duel-dqn.png");
    assert!(figure.exists(), "no transfer figure");
    assert!(report.contains("](fig-transfer-static-to-easy-duel-dqn.png)"));
    // Same scenario, algorithm and seed: only the starting weights differ, so the episodes must.
    let scratch_run = metrics_rows(&out.join("runs/easy/duel-dqn/seed-1"));
    let transfer_run = metrics_rows(&out.join("transfer/static-to-easy/duel-dqn/seed-1"));
    assert_eq!(transfer_run.len(), 3);
    assert_ne!(
        without_wall(&scratch_run),
        without_wall(&transfer_run),
        "the transfer run is the scratch run: --init-from was not used"
    );
}

/// A finished run and a half run (a checkpoint at episode 2 of 3 and a torn last metrics line,
/// what a kill leaves): compare skips the first and resumes the second.
#[test]
fn compare_resumes_half_runs_and_skips_finished_ones() {
    let dir = scratch("compare-resume");
    let out = dir.join("cmp");
    let out_s = out.display().to_string();
    let easy = easy_scenario();
    ok(&tiny(&out_s, &easy, "dqn", "3"));
    let done = out.join("runs/easy/dqn/seed-1");
    let done_metrics = std::fs::read(done.join("metrics.csv")).unwrap();
    let done_result = std::fs::read(done.join("compare.json")).unwrap();
    let done_times = (
        mtime(&done.join("metrics.csv")),
        mtime(&done.join("compare.json")),
    );

    // The half run: what `compare` would have started, stopped after its checkpoint at episode 2.
    let half = out.join("runs/easy/per-d2mqn/seed-1");
    let half_s = half.display().to_string();
    ok(&[
        "train",
        "--scenario",
        &easy,
        "--algo",
        "per-d2mqn",
        "--seed",
        "1",
        "--episodes",
        "2",
        "--max-steps",
        "60",
        "--checkpoint-every",
        "1",
        "--out",
        &half_s,
        "-q",
    ]);
    let config = std::fs::read_to_string(half.join("config.toml")).unwrap();
    assert!(config.contains("episodes = 2\n"), "{config}");
    std::fs::write(
        half.join("config.toml"),
        config.replace("episodes = 2\n", "episodes = 3\n"),
    )
    .unwrap();
    let before = metrics_rows(&half);
    assert_eq!(before.len(), 2);
    let mut torn = std::fs::read_to_string(half.join("metrics.csv")).unwrap();
    torn.push_str("2,17,");
    std::fs::write(half.join("metrics.csv"), torn).unwrap();
    std::thread::sleep(Duration::from_millis(50));

    let stdout = ok(&tiny(&out_s, &easy, "dqn,per-d2mqn", "3"));
    assert!(
        stdout.contains("easy/dqn/seed-1: finished before, skipped"),
        "{stdout}"
    );
    assert!(
        stdout.contains("easy/per-d2mqn/seed-1: resumed at episode 2"),
        "{stdout}"
    );
    assert_eq!(
        std::fs::read(done.join("metrics.csv")).unwrap(),
        done_metrics
    );
    assert_eq!(
        std::fs::read(done.join("compare.json")).unwrap(),
        done_result
    );
    assert_eq!(
        (
            mtime(&done.join("metrics.csv")),
            mtime(&done.join("compare.json"))
        ),
        done_times,
        "the finished run was rewritten"
    );
    let after = metrics_rows(&half);
    assert_eq!(after.len(), 3, "the half run was completed");
    assert_eq!(
        as_written(&after[..2]),
        as_written(&before),
        "the half run was restarted, not resumed"
    );
    assert!(half.join("compare.json").exists());
    assert!(half.join("policy.postcard").exists());
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(report.contains("| per-d2mqn | 1 |"), "{report}");
}

/// SIGKILL a compare as soon as its first run is finished; the second call leaves that run
/// alone and finishes the rest.
#[test]
fn sigkilled_compare_finishes_without_redoing_finished_runs() {
    let dir = scratch("compare-sigkill");
    let out = dir.join("cmp");
    let out_s = out.display().to_string();
    let easy = easy_scenario();
    let mut args = tiny(&out_s, &easy, "pmr-dqn,duel-dqn", "12");
    args.extend(["--jobs", "1"]);
    let first = out.join("runs/easy/pmr-dqn/seed-1");
    let mut child = Command::new(BIN)
        .args(&args)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let t = Instant::now();
    while !first.join("compare.json").exists() {
        assert!(
            t.elapsed() < Duration::from_secs(60),
            "first run never finished"
        );
        if let Some(status) = child.try_wait().unwrap() {
            panic!("compare ended before the kill: {status}");
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    let metrics = std::fs::read(first.join("metrics.csv")).unwrap();
    let times = (
        mtime(&first.join("metrics.csv")),
        mtime(&first.join("compare.json")),
    );
    std::thread::sleep(Duration::from_millis(50));

    let stdout = ok(&args);
    assert!(
        stdout.contains("easy/pmr-dqn/seed-1: finished before, skipped"),
        "{stdout}"
    );
    assert!(stdout.contains("2/2 runs finished"), "{stdout}");
    assert_eq!(std::fs::read(first.join("metrics.csv")).unwrap(), metrics);
    assert_eq!(
        (
            mtime(&first.join("metrics.csv")),
            mtime(&first.join("compare.json"))
        ),
        times
    );
    assert_eq!(
        metrics_rows(&out.join("runs/easy/duel-dqn/seed-1")).len(),
        12
    );
}

/// Two calls into one `--out` would train the same runs at once: while one holds the lock, the
/// other refuses with one line and touches nothing.
#[test]
fn a_second_compare_into_the_same_out_is_refused() {
    let dir = scratch("compare-lock");
    let out = dir.join("cmp");
    std::fs::create_dir_all(&out).unwrap();
    let lock = std::fs::File::create(out.join("compare.lock")).unwrap();
    lock.try_lock().unwrap();
    let out_s = out.display().to_string();
    let easy = easy_scenario();
    let output = common::run(&tiny(&out_s, &easy, "dqn", "2"));
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!output.status.success());
    assert_eq!(
        stderr.trim(),
        format!(
            "error: compare: another compare is running into {out_s} (it holds \
             {out_s}/compare.lock): wait for it, or choose another --out"
        )
    );
    assert!(
        !out.join("runs").exists(),
        "the refused call trained something"
    );
    drop(lock);
    ok(&tiny(&out_s, &easy, "dqn", "2"));
}

/// Any training option is the matrix's base configuration: it reaches every run's
/// `config.toml`; the run's figures in `compare.json` and `runs.csv` are exactly what `train`,
/// `export` and `eval --json` give by hand for that run (the ablation's protocol); the matrix's
/// own keys (`--seed`) are refused before anything is written.
#[test]
fn compare_takes_training_options_and_its_figures_are_evals() {
    let dir = scratch("compare-base");
    let out = dir.join("cmp");
    let out_s = out.display().to_string();
    let easy = easy_scenario();
    let mut args = tiny(&out_s, &easy, "per-d2mqn", "3");
    args.extend(["--reward-scale", "0.01", "--n-step", "2", "--lr", "0.0003"]);
    ok(&args);
    let run = out.join("runs/easy/per-d2mqn/seed-1");
    let config = std::fs::read_to_string(run.join("config.toml")).unwrap();
    for line in [
        "reward_scale = 0.01\n",
        "n_step = 2\n",
        "lr = 0.0003\n",
        "max_steps = 60\n",
    ] {
        assert!(config.contains(line), "no {line:?} in {config}");
    }
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(
        report.contains("reward_scale"),
        "the base is not in the report"
    );

    // By hand: the same run trained with `train`, exported and evaluated with `eval --json`.
    let by_hand = dir.join("by-hand");
    let by_hand_s = by_hand.display().to_string();
    ok(&[
        "train",
        "--config",
        &run.join("config.toml").display().to_string(),
        "--out",
        &by_hand_s,
        "-q",
    ]);
    assert_eq!(
        without_wall(&metrics_rows(&by_hand)),
        without_wall(&metrics_rows(&run)),
        "compare's run is not the train run of its config"
    );
    let model = by_hand.join("policy.postcard").display().to_string();
    ok(&[
        "export",
        &by_hand_s,
        "-o",
        &model,
        "--calibration-episodes",
        "1",
    ]);
    assert_eq!(
        std::fs::read(&model).unwrap(),
        std::fs::read(run.join("policy.postcard")).unwrap(),
        "compare's export differs"
    );
    let eval = |float: bool| -> trainer_host::eval::EvalReport {
        let mut a = vec!["eval", "--model", &model, "--scenario", &easy, "--json"];
        a.extend(["--episodes", "3", "--seed", "1", "--max-steps", "60"]);
        if float {
            a.push("--float");
        }
        serde_json::from_str(&ok(&a)).unwrap()
    };
    let (int8, f32) = (eval(false), eval(true));
    let result: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("compare.json")).unwrap()).unwrap();
    for (key, report) in [("eval_int8", &int8), ("eval_f32", &f32)] {
        let got = &result[key];
        assert_eq!(got["episodes"], 3);
        assert_eq!(
            got["success_rate"].as_f64().unwrap(),
            report.figures.success_rate,
            "{key}"
        );
        assert_eq!(
            got["goals_per_episode"].as_f64().unwrap(),
            report.figures.goals_per_episode,
            "{key}"
        );
        assert_eq!(
            got["mean_reward"].as_f64().unwrap(),
            report.figures.mean_reward,
            "{key}"
        );
        assert_eq!(
            got["stall_rate"].as_f64().unwrap(),
            report.figures.completion.stall_rate,
            "{key}"
        );
    }
    // runs.csv's row holds the same figures, to its 4 decimals.
    let mut rows = csv::Reader::from_path(out.join("runs.csv")).unwrap();
    let header = rows.headers().unwrap().clone();
    let row = rows.records().next().unwrap().unwrap();
    let cell = |name: &str| -> f64 {
        let i = header.iter().position(|h| h == name).unwrap();
        row[i].parse().unwrap()
    };
    assert_eq!(
        cell("eval_int8/success_rate"),
        (int8.figures.success_rate * 1e4).round() / 1e4
    );
    assert_eq!(
        cell("eval_int8/goals_per_episode"),
        (int8.figures.goals_per_episode * 1e4).round() / 1e4
    );
    assert_eq!(
        cell("eval_f32/success_rate"),
        (f32.figures.success_rate * 1e4).round() / 1e4
    );

    // The matrix sets the seed, scenario and algorithm itself.
    let refused = dir.join("refused");
    let refused_s = refused.display().to_string();
    let mut args = tiny(&refused_s, &easy, "per-d2mqn", "3");
    args.extend(["--seed", "7"]);
    let output = common::run(&args);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!output.status.success());
    assert!(
        stderr.contains("--seed") && stderr.contains("--seeds"),
        "{stderr}"
    );
    assert!(!refused.exists(), "the refused call wrote {refused_s}");
}
