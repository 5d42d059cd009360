//! The `trainer-host` command line end to end, with tiny budgets: every algorithm trains, exports,
//! evaluates and plots; a killed run resumes into the run it would have been; a short run learns;
//! the int8 export acts like its f32 network; bad input gets a one-line error.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use policy_core::{FloatNetwork, Model, Normalisation};
use rand::{RngExt, SeedableRng};
use trainer_host::eval::{EvalPath, EvalReport};
use trainer_host::metrics::EpisodeMetrics;
use trainer_host::run::read_metrics;

mod common;
use common::{BIN, easy_scenario, ok, run, scratch};

fn fails(args: &[&str]) -> String {
    let out = run(args);
    assert!(!out.status.success(), "trainer-host {args:?} should fail");
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(err.trim_end().lines().count(), 1, "not one line: {err:?}");
    err
}

fn metrics_rows(run: &Path) -> Vec<EpisodeMetrics> {
    let text = std::fs::read_to_string(run.join("metrics.csv")).unwrap();
    assert!(text.ends_with('\n'), "metrics.csv ends in a torn line");
    read_metrics(run).unwrap()
}

/// A row as `metrics.csv` writes it, byte for byte, but for the wall time (zeroed).
fn without_wall(row: &EpisodeMetrics) -> Vec<u8> {
    trainer_host::csvio::rows([&EpisodeMetrics {
        wall_s: 0.0,
        ..*row
    }])
}

/// Runs `eval` with `args` and `--json`; its one-line JSON report.
fn eval_json(args: &[&str]) -> EvalReport {
    let mut args = args.to_vec();
    args.push("--json");
    let stdout = ok(&args);
    assert_eq!(
        stdout.lines().count(),
        1,
        "--json prints one line: {stdout}"
    );
    serde_json::from_str(&stdout).unwrap_or_else(|e| panic!("{e}: {stdout}"))
}

#[test]
fn every_algorithm_trains_exports_evaluates_and_plots() {
    let dir = scratch("smoke");
    let mut runs = Vec::new();
    for algo in ["dqn", "duel-dqn", "pmr-dqn", "per-d2mqn"] {
        let out = dir.join(algo);
        let out_s = out.display().to_string();
        let stdout = ok(&[
            "train",
            "--scenario",
            "static",
            "--algo",
            algo,
            "--episodes",
            "3",
            "--seed",
            "2",
            "--buffer-size",
            "5000",
            "--max-steps",
            "60",
            "--out",
            &out_s,
        ]);
        assert!(stdout.contains("3 episodes"), "{stdout}");
        let rows = metrics_rows(&out);
        assert_eq!(rows.len(), 3);
        assert_eq!(rows[2].episode, 2);
        let config = std::fs::read_to_string(out.join("config.toml")).unwrap();
        assert!(config.contains(&format!("algo = \"{algo}\"")), "{config}");
        let model = out.join("policy.postcard").display().to_string();
        ok(&[
            "export",
            &out_s,
            "-o",
            &model,
            "--calibration-episodes",
            "2",
        ]);
        let bytes = std::fs::read(&model).unwrap();
        Model::from_bytes(&bytes).expect("policy-core loads the export");
        assert!(out.join("policy.safetensors").exists());
        let trajectory = dir.join(format!("{algo}-eval.csv"));
        let trajectory_s = trajectory.display().to_string();
        for (extra, path) in [(&[][..], EvalPath::Int8), (&["--float"][..], EvalPath::F32)] {
            let mut args = vec!["eval", "--model", &model, "--scenario", "dynamic"];
            args.extend_from_slice(&["--episodes", "2", "--max-steps", "40", "--seed", "4"]);
            args.extend_from_slice(&["--trajectory", &trajectory_s]);
            args.extend_from_slice(extra);
            let report = eval_json(&args);
            assert_eq!(report.path, path);
            assert_eq!((report.figures.episodes, report.seed), (2, 4));
            assert_eq!(report.scenario, "dynamic");
            assert_eq!(report.model, model);
            // The figures are those of the trajectory it wrote: 2 episodes of at most 40 steps.
            let rows = std::fs::read_to_string(&trajectory).unwrap();
            let episodes: std::collections::BTreeSet<&str> = rows
                .lines()
                .skip(1)
                .map(|l| l.split(',').next().unwrap())
                .collect();
            assert_eq!(episodes.len(), 2, "{rows:.200}");
            // Success rate and goals recounted from the file: an episode collided when its last
            // row terminated (schema: sim_host::trajectory::TRAJECTORY_HEADER).
            let mut last: std::collections::BTreeMap<&str, Vec<&str>> = Default::default();
            let mut goals = 0u32;
            for line in rows.lines().skip(1) {
                let cells: Vec<&str> = line.split(',').collect();
                goals += u32::from(cells[10] == "1");
                last.insert(cells[0], cells);
            }
            let collided = last.values().filter(|c| c[8] == "1").count();
            assert_eq!(
                report.figures.success_rate,
                (2 - collided) as f64 / 2.0,
                "{report:?}"
            );
            assert_eq!(report.figures.goals_per_episode, f64::from(goals) / 2.0);
            assert!(rows.lines().count() - 1 <= 2 * 41, "{rows:.200}");
        }
        // Nothing is written beside the model: only what --trajectory asked for.
        let mut beside: Vec<_> = std::fs::read_dir(&out)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.starts_with("eval"))
            .collect();
        beside.sort();
        assert!(
            beside.is_empty(),
            "eval wrote {beside:?} into the model's folder"
        );
        let traj = std::fs::read_to_string(&trajectory).unwrap();
        assert!(
            traj.starts_with(&format!(
                "{}\n0,0,",
                sim_host::trajectory::TRAJECTORY_HEADER
            )),
            "{traj:.80}"
        );
        runs.push(out_s);
    }
    // Knowledge transfer: start in (b) from the (a) run's weights.
    let transfer = dir.join("transfer").display().to_string();
    let from = dir.join("per-d2mqn").display().to_string();
    ok(&[
        "train",
        "--scenario",
        "dynamic",
        "--episodes",
        "2",
        "--max-steps",
        "40",
        "--buffer-size",
        "5000",
        "--init-from",
        &from,
        "--out",
        &transfer,
        "-q",
    ]);
    assert_eq!(metrics_rows(Path::new(&transfer)).len(), 2);
    // A DQN (plain head) cannot start from dueling weights.
    let e = fails(&[
        "train",
        "--algo",
        "dqn",
        "--episodes",
        "2",
        "--init-from",
        &from,
        "--out",
        &dir.join("mismatch").display().to_string(),
    ]);
    assert!(e.contains("does not fit dqn"), "{e}");

    let png = dir.join("curves.png").display().to_string();
    let mut args = vec!["plot"];
    args.extend(runs.iter().map(String::as_str));
    args.extend(["-o", &png]);
    ok(&args);
    let png_bytes = std::fs::read(&png).unwrap();
    assert_eq!(&png_bytes[1..4], b"PNG");
}

/// Kill a run with SIGKILL part-way, resume it: metrics.csv has each episode once, whole, and the
/// resumed run is exactly the uninterrupted run (same seed, one thread, exact checkpoint).
#[test]
fn sigkill_then_resume_continues_the_same_run() {
    let dir = scratch("resume");
    let common = [
        "--scenario",
        "static",
        "--algo",
        "per-d2mqn",
        "--episodes",
        "24",
        "--seed",
        "5",
        "--buffer-size",
        "20000",
        "--max-steps",
        "60",
        "--checkpoint-every",
        "3",
        "-q",
    ];
    let reference = dir.join("reference").display().to_string();
    let mut args = vec!["train", "--out", &reference];
    args.extend(common);
    ok(&args);

    let killed = dir.join("killed");
    let killed_s = killed.display().to_string();
    let mut args = vec!["train", "--out", &killed_s];
    args.extend(common);
    let mut child = Command::new(BIN).args(&args).spawn().unwrap();
    let deadline = Instant::now() + Duration::from_secs(120);
    loop {
        let rows = std::fs::read_to_string(killed.join("metrics.csv"))
            .map(|t| t.lines().count().saturating_sub(1))
            .unwrap_or(0);
        if rows >= 10 || Instant::now() > deadline {
            break;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    child.kill().unwrap(); // SIGKILL
    let status = child.wait().unwrap();
    assert!(!status.success(), "the run finished before it was killed");
    assert!(killed.join("checkpoint.safetensors").exists());

    let mut args = vec!["train", "--out", &killed_s, "--resume", "-q"];
    args.extend(["--episodes", "24"]);
    ok(&args);
    let got = metrics_rows(&killed);
    let want = metrics_rows(Path::new(&reference));
    assert_eq!(got.len(), 24);
    for (i, (g, w)) in got.iter().zip(&want).enumerate() {
        assert_eq!(g.episode as usize, i, "episode column");
        // Everything but the wall time matches the uninterrupted run.
        assert_eq!(without_wall(g), without_wall(w), "episode {i}");
    }
    // A finished run resumes to nothing new.
    let stdout = ok(&["train", "--out", &killed_s, "--resume", "-q"]);
    assert!(stdout.contains("(0 new)"), "{stdout}");
}

/// Seeds of the learning runs: the learning test checks every one, the agreement test the first.
const LEARN_SEEDS: [u64; 3] = [3, 4, 5];

/// The learning runs shared by the learning and int8-agreement tests: one per seed of
/// [`LEARN_SEEDS`], run side by side; (model, eval report) each.
fn learned_models() -> &'static [(PathBuf, EvalReport)] {
    static RUNS: OnceLock<Vec<(PathBuf, EvalReport)>> = OnceLock::new();
    RUNS.get_or_init(|| {
        let runs: Vec<_> = LEARN_SEEDS
            .iter()
            .map(|&seed| std::thread::spawn(move || learn(seed)))
            .collect();
        runs.into_iter().map(|r| r.join().unwrap()).collect()
    })
}

/// A short PER-D2MQN run of `seed` in the easy scenario, exported and evaluated.
fn learn(seed: u64) -> (PathBuf, EvalReport) {
    let dir = scratch(&format!("learn-{seed}"));
    let out = dir.join("run").display().to_string();
    ok(&[
        // A short budget: faster epsilon decay, larger steps and target copies than the
        // paper's 500-episode settings. Deterministic for its seed on one thread. At 30-60
        // episodes some seeds still circle in place (0 goals; measured on seeds 3-5); at 100
        // each of them reaches goals (6.00, 1.35, 5.85 goals/episode).
        "train",
        "--scenario",
        &easy_scenario(),
        "--algo",
        "per-d2mqn",
        "--episodes",
        "100",
        "--seed",
        &seed.to_string(),
        "--max-steps",
        "150",
        "--epsilon-decay",
        "0.85",
        "--lr",
        "1e-3",
        "--buffer-size",
        "20000",
        "--target-update",
        "300",
        "--out",
        &out,
        "-q",
    ]);
    let model = dir.join("policy.postcard");
    let model_s = model.display().to_string();
    ok(&["export", &out, "-o", &model_s]);
    let report = eval_json(&[
        "eval",
        "--model",
        &model_s,
        "--scenario",
        &easy_scenario(),
        "--episodes",
        "20",
        "--max-steps",
        "150",
    ]);
    (model, report)
}

/// Goals per episode of a uniformly random policy in the easy scenario, same episode count.
fn random_policy_goals() -> f64 {
    let scenario = sim_host::load_scenario(&easy_scenario()).unwrap();
    let params = sim_host::EnvParams {
        max_steps: 150,
        ..sim_host::EnvParams::default()
    };
    let mut env = sim_host::Env::new(scenario, params);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let mut goals = 0;
    for episode in 0..20 {
        env.reset(1000 + episode);
        loop {
            let step = env.step(rng.random_range(0..5));
            if step.terminated || step.truncated {
                goals += step.info.goals;
                break;
            }
        }
    }
    f64::from(goals) / 20.0
}

#[test]
fn short_per_d2mqn_runs_of_every_seed_learn_to_reach_goals() {
    let random = random_policy_goals();
    let learned: Vec<f64> = learned_models()
        .iter()
        .map(|(_, report)| report.figures.goals_per_episode)
        .collect();
    eprintln!(
        "goals/episode after 100 episodes, seeds {LEARN_SEEDS:?}: {learned:?}; random {random:.2}"
    );
    for ((_, report), (seed, goals)) in learned_models()
        .iter()
        .zip(LEARN_SEEDS.iter().zip(&learned))
    {
        assert!(
            *goals >= 1.0 && *goals >= 3.0 * random + 0.5,
            "seed {seed}: greedy policy after 100 episodes: {goals:.2} goals/episode; random \
             policy: {random:.2} ({report})"
        );
    }
}

/// The integer export acts like its f32 network: the actions agree on at least 99% of the eval
/// states (those the f32 policy visits in the scenario it was trained in), and wherever they
/// differ the integer choice is worth (in f32 Q) within 1% of the best. The same figure on the
/// fully trained committed model is checked in `tests/committed_model.rs`.
#[test]
fn int8_and_f32_actions_agree_on_eval_states() {
    let (model_path, _) = &learned_models()[0];
    let bytes = std::fs::read(model_path).unwrap();
    let model = Model::from_bytes(&bytes).unwrap();
    let (float, norm): (FloatNetwork, Normalisation) =
        trainer_host::export::read_float_safetensors(&model_path.with_extension("safetensors"))
            .unwrap();
    // States that the f32 policy visits in the scenario it was trained in.
    let (mut total, mut agree, mut clear, mut clear_agree) = (0, 0, 0, 0);
    let mut worst_loss = 0.0f32;
    let mut env = sim_host::Env::new(
        sim_host::load_scenario(&easy_scenario()).unwrap(),
        sim_host::EnvParams::default(),
    );
    for episode in 0..20 {
        let mut obs = env.reset(500 + episode);
        loop {
            let f = float.infer(&norm, &obs.state);
            let i = model.infer(&obs.state).unwrap().action;
            let mut sorted = f.q;
            sorted.sort_by(|a, b| b.total_cmp(a));
            let scale = sorted[0].abs().max(1.0);
            total += 1;
            agree += usize::from(i == f.action);
            if sorted[0] - sorted[1] >= 0.01 * scale {
                clear += 1;
                clear_agree += usize::from(i == f.action);
            }
            worst_loss = worst_loss.max((f.q[f.action] - f.q[i]) / scale);
            let step = env.step(f.action);
            if step.terminated || step.truncated {
                break;
            }
            obs = step.obs;
        }
    }
    let msg = format!(
        "all states: {agree}/{total} agree; clear-preference states (top-2 gap >= 1% of |Q|): \
         {clear_agree}/{clear}; worst relative Q loss of an integer choice {worst_loss:.4}"
    );
    eprintln!("{msg}");
    assert!(total >= 1000, "too few eval states: {msg}");
    assert!(agree as f64 >= 0.99 * total as f64, "{msg}");
    // Quantisation may flip near-ties only: a clear preference is always kept.
    // (Measured 4462 of 10000 for seed 3: a third is a floor that keeps the check meaningful.)
    assert!(clear >= total / 3, "too few clear-preference states: {msg}");
    assert_eq!(clear_agree, clear, "{msg}");
    assert!(worst_loss <= 0.01, "{msg}");
}

#[test]
fn bad_input_gets_a_one_line_error_and_loses_nothing() {
    let dir = scratch("bad");
    let out = dir.join("run").display().to_string();
    let e = fails(&["train", "--scenario", "atlantis", "--out", &out]);
    assert!(e.contains("atlantis"), "{e}");
    let e = fails(&["train", "--gamma", "1.5", "--out", &out]);
    assert!(e.contains("gamma = 1.5"), "{e}");
    let cfg = dir.join("bad.toml");
    std::fs::write(&cfg, "batch_size = 0\n").unwrap();
    let e = fails(&[
        "train",
        "--config",
        &cfg.display().to_string(),
        "--out",
        &out,
    ]);
    assert!(e.contains("batch_size = 0"), "{e}");
    let e = fails(&[
        "export",
        &dir.join("missing").display().to_string(),
        "-o",
        "x.postcard",
    ]);
    assert!(e.contains("missing"), "{e}");

    // A real run, then a corrupt checkpoint: refused, the run's other files untouched.
    ok(&[
        "train",
        "--episodes",
        "2",
        "--max-steps",
        "30",
        "--buffer-size",
        "1000",
        "--out",
        &out,
        "-q",
    ]);
    let e = fails(&["train", "--episodes", "3", "--out", &out]);
    assert!(e.contains("--resume"), "{e}");
    let ckpt = Path::new(&out).join("checkpoint.safetensors");
    let mut bytes = std::fs::read(&ckpt).unwrap();
    let n = bytes.len();
    bytes[n - 5] ^= 0xff;
    std::fs::write(&ckpt, &bytes).unwrap();
    let metrics_before = std::fs::read(Path::new(&out).join("metrics.csv")).unwrap();
    let e = fails(&["train", "--out", &out, "--resume", "--episodes", "4"]);
    assert!(e.contains("corrupt checkpoint"), "{e}");
    let e = fails(&[
        "export",
        &out,
        "-o",
        &dir.join("p.postcard").display().to_string(),
    ]);
    assert!(e.contains("corrupt checkpoint"), "{e}");
    assert_eq!(std::fs::read(&ckpt).unwrap(), bytes);
    assert_eq!(
        std::fs::read(Path::new(&out).join("metrics.csv")).unwrap(),
        metrics_before
    );
    let e = fails(&[
        "eval",
        "--model",
        &ckpt.display().to_string(),
        "--episodes",
        "1",
    ]);
    assert!(e.contains("not a policy-core model"), "{e}");
}

/// `eval --mcap`: a recording where asked, starting with MCAP's magic; a folder that does not
/// exist is a one-line error naming the file, before any episode runs.
#[test]
fn eval_records_mcap_and_names_a_file_it_cannot_create() {
    let dir = scratch("eval-mcap");
    let model = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/per-d2mqn-static.postcard");
    let model = model.display().to_string();
    let recording = dir.join("run.mcap");
    let args = [
        "eval",
        "--model",
        &model,
        "--episodes",
        "1",
        "--max-steps",
        "20",
    ];
    let mut with_mcap = args.to_vec();
    with_mcap.extend(["--mcap", recording.to_str().unwrap()]);
    let stdout = ok(&with_mcap);
    assert!(
        stdout.contains(&format!("recording: {}", recording.display())),
        "{stdout}"
    );
    let bytes = std::fs::read(&recording).unwrap();
    assert!(bytes.starts_with(b"\x89MCAP0\r\n"), "not an MCAP file");
    // Every period's /scan, /odom, ...: far more than a header and an empty summary.
    assert!(bytes.len() > 20 * 1000, "{} bytes", bytes.len());

    let missing = dir.join("no-such-folder").join("run.mcap");
    let trajectory = dir.join("t.csv");
    let mut bad = args.to_vec();
    bad.extend(["--mcap", missing.to_str().unwrap()]);
    bad.extend(["--trajectory", trajectory.to_str().unwrap()]);
    let e = fails(&bad);
    assert!(
        e.contains(&format!(
            "{}: cannot write the MCAP file",
            missing.display()
        )),
        "{e}"
    );
    assert!(
        !trajectory.exists(),
        "eval wrote a trajectory before failing"
    );
}

/// Every file of a run folder and its subfolders (the checkpoint's replay segments), path
/// inside it -> bytes.
fn folder_bytes(dir: &Path) -> std::collections::BTreeMap<String, Vec<u8>> {
    let mut out = std::collections::BTreeMap::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let e = e.unwrap();
        let name = e.file_name().to_string_lossy().into_owned();
        if e.file_type().unwrap().is_dir() {
            for (inner, bytes) in folder_bytes(&e.path()) {
                out.insert(format!("{name}/{inner}"), bytes);
            }
        } else {
            out.insert(name, std::fs::read(e.path()).unwrap());
        }
    }
    out
}

/// The run folder's resume rules from the command line: a resume that changes the seed (or any
/// other training value) is refused by name and leaves every file as it was; more episodes
/// resume; `--resume-if-any` starts, resumes or finishes the same run and refuses another's.
#[test]
fn a_resume_keeps_the_run_it_resumes() {
    let dir = scratch("resume-rules");
    let out = dir.join("run");
    let out_s = out.display().to_string();
    let base = ["--max-steps", "30", "--buffer-size", "1000", "-q", "--out"];
    let train = |extra: &[&str]| -> Vec<String> {
        let mut args = vec!["train"];
        args.extend_from_slice(&base);
        args.push(&out_s);
        args.extend_from_slice(extra);
        args.into_iter().map(String::from).collect()
    };
    let ok = |args: Vec<String>| ok(&args.iter().map(String::as_str).collect::<Vec<_>>());
    let fails = |args: Vec<String>| fails(&args.iter().map(String::as_str).collect::<Vec<_>>());
    ok(train(&["--episodes", "4", "--seed", "1"]));
    let before = folder_bytes(&out);
    let e = fails(train(&["--resume", "--episodes", "6", "--seed", "7"]));
    assert!(
        e.contains("a resume cannot change seed (run: 1, given: 7)"),
        "{e}"
    );
    let e = fails(train(&["--resume", "--episodes", "6", "--lr", "0.5"]));
    assert!(e.contains("cannot change lr (run: "), "{e}");
    let e = fails(train(&["--resume", "--episodes", "3"]));
    assert!(e.contains("--episodes 3 is fewer than the run's 4"), "{e}");
    let e = fails(train(&[
        "--resume-if-any",
        "--episodes",
        "4",
        "--seed",
        "2",
    ]));
    assert!(e.contains("cannot change seed (run: 1, given: 2)"), "{e}");
    assert_eq!(
        folder_bytes(&out),
        before,
        "a refused resume changed the folder"
    );
    let config = std::fs::read_to_string(out.join("config.toml")).unwrap();
    assert!(config.contains("seed = 1\n"), "{config}");

    // More episodes resume the same run; then the same call again is a no-op.
    let stdout = ok(train(&[
        "--resume-if-any",
        "--episodes",
        "6",
        "--seed",
        "1",
    ]));
    assert!(stdout.contains("6 episodes (2 new)"), "{stdout}");
    assert_eq!(metrics_rows(&out).len(), 6);
    let stdout = ok(train(&[
        "--resume-if-any",
        "--episodes",
        "6",
        "--seed",
        "1",
    ]));
    assert!(stdout.contains("(0 new)"), "{stdout}");
    let config = std::fs::read_to_string(out.join("config.toml")).unwrap();
    assert!(config.contains("episodes = 6\n"), "{config}");
    // Without --resume a folder holding a run is refused.
    let e = fails(train(&["--episodes", "6"]));
    assert!(e.contains("already holds a run"), "{e}");
}

/// The replay rows of a one-episode run (episode 0: epsilon 1, so its actions do not depend on
/// the rewards), with `flags`.
fn replay_rows(name: &str, flags: &[&str]) -> Vec<Vec<f32>> {
    let dir = scratch(name);
    let out = dir.join("run");
    let out_s = out.to_str().unwrap();
    let mut args = vec![
        "train",
        "-q",
        "--scenario",
        "static",
        "--episodes",
        "1",
        "--max-steps",
        "30",
        "--seed",
        "5",
        "--out",
        out_s,
    ];
    args.extend_from_slice(flags);
    ok(&args);
    let (_, tensors) = trainer_host::run::read_checkpoint(&out).unwrap();
    tensors
        .replay_rows
        .chunks_exact(ROWS.len())
        .map(<[f32]>::to_vec)
        .collect()
}

/// Where a paper-layout transition's fields lie in its replay row.
const ROWS: trainer_host::replay::RowLayout = trainer_host::replay::RowLayout {
    state_len: policy_core::STATE_LEN,
};

/// The learner options of docs/SPEC.md section 14 reach the replay: `--reward-scale` multiplies
/// every stored reward and changes nothing else; `--n-step 3` stores each step's three discounted
/// rewards and bootstraps three steps on, flushing at the episode's end.
#[test]
fn reward_scale_and_n_step_shape_what_the_replay_stores() {
    const S: usize = policy_core::STATE_LEN;
    const COL_REWARD: usize = ROWS.reward();
    const COL_DISCOUNT: usize = ROWS.discount();
    let one = replay_rows("replay-one-step", &[]);
    assert_eq!(one.len(), 30, "30 steps, no collision in this episode");
    let scaled = replay_rows("replay-scaled", &["--reward-scale", "0.25"]);
    assert_eq!(scaled.len(), one.len());
    for (a, b) in one.iter().zip(&scaled) {
        assert_eq!(b[COL_REWARD], 0.25 * a[COL_REWARD]);
        let rest = |r: &[f32]| {
            let mut r = r.to_vec();
            r[COL_REWARD] = 0.0;
            r
        };
        assert_eq!(rest(a), rest(b));
    }
    let three = replay_rows("replay-n3", &["--n-step", "3"]);
    assert_eq!(three.len(), one.len());
    let g = 0.99f32;
    for (t, row) in three.iter().enumerate() {
        let m = (one.len() - t).min(3);
        let mut want = one[t][COL_REWARD];
        let mut factor = g;
        for k in 1..m {
            want += factor * one[t + k][COL_REWARD];
            factor *= g;
        }
        assert_eq!(row[..S], one[t][..S], "s_t of row {t}");
        assert_eq!(
            row[S..2 * S],
            one[t + m - 1][S..2 * S],
            "s_(t+{m}) of row {t}"
        );
        assert_eq!(
            (row[COL_REWARD], row[COL_DISCOUNT]),
            (want, factor),
            "row {t}"
        );
    }
}

/// `--progress-potential k` adds `gamma Phi(s') - Phi(s)`, `Phi = k (7 - d_g)`, to each stored
/// reward and changes nothing else the replay holds; the run records it in `config.toml`.
#[test]
fn progress_shaping_adds_the_potentials_difference_to_each_stored_reward() {
    const COL_REWARD: usize = ROWS.reward();
    const D_G: usize = 24; // the goal distance in a stored state, scaled by 1 / 7 m
    let one = replay_rows("replay-unshaped", &[]);
    let potential = |metres: f32| 50.0 * (7.0 - metres);
    // `episode`: every step's term is to the goal its end state shows, a goal's step included
    // (charged the new goal's distance), so the terms of the episode telescope.
    for (name, scope) in [
        ("replay-shaped", "leg"),
        ("replay-shaped-episode", "episode"),
    ] {
        let shaped = replay_rows(
            name,
            &["--progress-potential", "50", "--progress-scope", scope],
        );
        assert_eq!(shaped.len(), one.len());
        let mut goals = 0;
        for (t, (a, b)) in one.iter().zip(&shaped).enumerate() {
            let (s, next) = (7.0 * a[D_G], 7.0 * a[ROWS.state_len + D_G]);
            let added = b[COL_REWARD] - a[COL_REWARD];
            let goal_step = a[COL_REWARD] == 500.0;
            goals += usize::from(goal_step);
            if goal_step && scope == "leg" {
                // A goal's step: s' shows the next goal, the term is to the goal reached,
                // within its 0.2 m radius.
                let (far, near) = (
                    0.99 * potential(0.2) - potential(s),
                    0.99 * potential(0.0) - potential(s),
                );
                assert!(
                    far - 1e-3 <= added && added <= near + 1e-3,
                    "{scope} row {t}: {added} outside {far}..{near}"
                );
            } else {
                let term = 0.99 * potential(next) - potential(s);
                assert!(
                    (added - term).abs() < 1e-3,
                    "{scope} row {t}: {added} against {term}"
                );
            }
            let rest = |r: &[f32]| {
                let mut r = r.to_vec();
                r[COL_REWARD] = 0.0;
                r
            };
            assert_eq!(rest(a), rest(b), "{scope} row {t}");
        }
        assert_eq!(goals, 1, "this episode reaches its first goal");
        if scope == "episode" {
            // Across the goal too, the discounted terms sum to gamma^T Phi(s_T) - Phi(s_0).
            let (mut sum, mut factor) = (0.0f64, 1.0f64);
            for (a, b) in one.iter().zip(&shaped) {
                sum += factor * f64::from(b[COL_REWARD] - a[COL_REWARD]);
                factor *= 0.99;
            }
            let last = &one[one.len() - 1];
            let ends = factor * f64::from(potential(7.0 * last[ROWS.state_len + D_G]))
                - f64::from(potential(7.0 * one[0][D_G]));
            assert!((sum - ends).abs() < 0.05, "{sum} against {ends}");
        }
        let config = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("{name}/run/config.toml"));
        let config = std::fs::read_to_string(config).unwrap();
        assert!(config.contains("progress_potential = 50.0"), "{config}");
        assert_eq!(
            config.contains("progress_scope = \"episode\""),
            scope == "episode",
            "{config}"
        );
    }
}

/// `--state history` end to end: a killed-and-resumed run equals the uninterrupted one, its
/// replay rows hold 36-value states whose range changes move, the export is a version 3 model of
/// that layout, and `eval` runs it through the int8 runtime, the f32 network and the bus codec;
/// a paper run cannot seed a history run.
#[test]
fn the_state_with_motion_trains_resumes_exports_and_evaluates() {
    a_layout_with_motion_end_to_end(policy_core::StateLayout::History);
}

/// `--state motion` (52 values: others' motion, docs/SPEC.md section 24), the same way.
#[test]
fn the_state_with_others_motion_trains_resumes_exports_and_evaluates() {
    a_layout_with_motion_end_to_end(policy_core::StateLayout::Motion);
}

/// `--state motion-commands` (56 values: others' motion and the last 4 commands), the same way,
/// and every stored transition's next state holds its action.
#[test]
fn the_state_with_the_last_commands_trains_resumes_exports_and_evaluates() {
    a_layout_with_motion_end_to_end(policy_core::StateLayout::MotionCommands);
}

fn a_layout_with_motion_end_to_end(layout: policy_core::StateLayout) {
    let h = layout.state_len();
    let name = layout.name();
    let dir = scratch(name);
    let train = |out: &Path, episodes: &str, extra: &[&str]| {
        let out_s = out.display().to_string();
        let mut args = vec![
            "train",
            "-q",
            "--scenario",
            "crowd",
            "--state",
            name,
            "--episodes",
            episodes,
            "--max-steps",
            "40",
            "--seed",
            "3",
            "--out",
            &out_s,
        ];
        args.extend_from_slice(extra);
        ok(&args);
    };
    let whole = dir.join("whole");
    train(&whole, "2", &[]);
    let resumed = dir.join("resumed");
    train(&resumed, "1", &[]);
    train(&resumed, "2", &["--resume"]);
    let a: Vec<_> = metrics_rows(&whole).iter().map(without_wall).collect();
    let b: Vec<_> = metrics_rows(&resumed).iter().map(without_wall).collect();
    assert_eq!(a, b, "the resumed run differs");
    // A run keeps its layout: refused before anything is written.
    let config_before = std::fs::read(resumed.join("config.toml")).unwrap();
    let resumed_s = resumed.display().to_string();
    let err = fails(&[
        "train",
        "--out",
        &resumed_s,
        "--resume",
        "--state",
        "paper",
        "--episodes",
        "3",
    ]);
    assert!(
        err.contains(&format!(
            r#"cannot change state (run: "{name}", given: "paper")"#
        )),
        "{err}"
    );
    assert_eq!(
        std::fs::read(resumed.join("config.toml")).unwrap(),
        config_before
    );
    let (_, tensors) = trainer_host::run::read_checkpoint(&whole).unwrap();
    let rows = trainer_host::replay::RowLayout { state_len: h };
    assert_eq!(tensors.replay_rows.len() % rows.len(), 0);
    let moved = tensors
        .replay_rows
        .chunks_exact(rows.len())
        .filter(|r| r[policy_core::STATE_LEN..h].iter().any(|&c| c != 0.0))
        .count();
    assert!(moved > 0, "no motion value in any stored state");
    if layout == policy_core::StateLayout::MotionCommands {
        // Each stored next state holds the transition's action as its newest command, and the
        // state's commands one period older.
        use policy_core::state::{COMMAND_HISTORY, IDX_LAST_COMMAND};
        for r in tensors.replay_rows.chunks_exact(rows.len()) {
            let (state, next) = (&r[..h], &r[h..2 * h]);
            let action = r[rows.action()];
            assert_eq!(next[IDX_LAST_COMMAND], (action - 2.0) / 2.0, "{r:?}");
            assert_eq!(
                next[IDX_LAST_COMMAND + 1..h],
                state[IDX_LAST_COMMAND..IDX_LAST_COMMAND + COMMAND_HISTORY - 1]
            );
        }
    }

    let model = whole.join("policy.postcard");
    let stdout = ok(&[
        "export",
        &whole.display().to_string(),
        "-o",
        &model.display().to_string(),
    ]);
    assert!(
        stdout.contains(&format!("format v3, {layout} state")),
        "{stdout}"
    );
    let bytes = std::fs::read(&model).unwrap();
    let loaded = Model::from_bytes(&bytes).unwrap();
    assert_eq!(loaded.layout(), layout);
    let model_s = model.display().to_string();
    for extra in [&[][..], &["--float"], &["--bus-codec"]] {
        let mut args = vec![
            "eval",
            "--model",
            &model_s,
            "--scenario",
            "crowd",
            "--episodes",
            "2",
            "--max-steps",
            "40",
        ];
        args.extend_from_slice(extra);
        let report = eval_json(&args);
        let path = match extra {
            [] => EvalPath::Int8,
            ["--float"] => EvalPath::F32,
            _ => EvalPath::Int8BusCodec,
        };
        assert_eq!(
            (report.path, report.figures.episodes),
            (path, 2),
            "{report:?}"
        );
    }
    let paper = dir.join("paper");
    ok(&[
        "train",
        "-q",
        "--scenario",
        "crowd",
        "--episodes",
        "1",
        "--max-steps",
        "20",
        "--out",
        &paper.display().to_string(),
    ]);
    let err = fails(&[
        "train",
        "--scenario",
        "crowd",
        "--state",
        name,
        "--episodes",
        "1",
        "--init-from",
        &paper.display().to_string(),
        "--out",
        &dir.join("transfer").display().to_string(),
    ]);
    assert!(
        err.contains(&format!(
            "trained on the paper (28 values) state, this run is on the {name}"
        )),
        "{err}"
    );
}

/// `imitate` end to end: DAgger rounds with the oracle write a run folder (config, a checkpoint
/// at episode 0, `imitation.csv`) that `export` and `eval` take, and `train --resume`
/// fine-tunes it with PER-D2MQN; bad rounds are refused on one line.
#[test]
fn a_taught_run_exports_evaluates_and_fine_tunes() {
    let dir = scratch("imitate");
    let run = dir.join("taught");
    let run_s = run.display().to_string();
    let stdout = ok(&[
        "imitate",
        "--scenario",
        "static",
        "--seed",
        "2",
        "--rounds",
        "2",
        "--round-episodes",
        "2",
        "--epochs",
        "2",
        "--max-steps",
        "80",
        "--episodes",
        "3",
        "--demo-weight",
        "5",
        "--buffer-size",
        "2000",
        "-q",
        "--out",
        &run_s,
    ]);
    assert!(stdout.contains("imitate: 2 rounds"), "{stdout}");
    let rounds = std::fs::read_to_string(run.join("imitation.csv")).unwrap();
    let lines: Vec<&str> = rounds.lines().collect();
    assert_eq!(
        lines[0],
        "round,driver,episodes,states,agreement,success_rate,goals_per_episode,rescued,loss"
    );
    assert!(
        lines[1].starts_with("0,teacher,2,") && lines[2].starts_with("1,student,2,"),
        "{rounds}"
    );
    // Round 0 is the oracle's driving: two collision-free static episodes with goals.
    let fields: Vec<f64> = lines[1]
        .split(',')
        .skip(3)
        .map(|x| x.parse().unwrap())
        .collect();
    assert_eq!(fields[2], 1.0, "{rounds}");
    assert!(fields[3] > 0.0, "{rounds}");
    let model = run.join("policy.postcard");
    let model_s = model.display().to_string();
    ok(&[
        "export",
        &run_s,
        "-o",
        &model_s,
        "--calibration-episodes",
        "1",
    ]);
    let report = eval_json(&[
        "eval",
        "--model",
        &model_s,
        "--scenario",
        "static",
        "--episodes",
        "2",
    ]);
    assert_eq!(report.figures.episodes, 2);
    // Fine-tuning resumes the taught network at episode 0.
    let stdout = ok(&["train", "--out", &run_s, "--resume", "-q"]);
    assert!(stdout.contains("3 episodes (3 new)"), "{stdout}");
    assert_eq!(metrics_rows(&run).len(), 3);
    // The fine-tuning's demonstrations are imitate's: without them the run says what is missing.
    let demos = std::fs::read(run.join("demonstrations.good")).unwrap();
    assert!(!demos.is_empty() && demos.iter().all(|&m| m != 0 && m < 32));
    std::fs::remove_file(run.join("demonstrations.good")).unwrap();
    let e = fails(&["train", "--out", &run_s, "--resume", "-q"]);
    assert!(
        e.contains("demonstrations.good") && e.contains("trainer-host imitate"),
        "{e}"
    );
    let e = fails(&[
        "imitate",
        "--rounds",
        "0",
        "--out",
        &dir.join("none").display().to_string(),
    ]);
    assert!(
        e.contains("--rounds, --round-episodes, --epochs and --critical-weight must be at least 1"),
        "{e}"
    );
}

/// `imitate --worlds`: the episodes take the worlds in turn, each with its own teacher (a world
/// without movers, one with orbiters and a drawn one: an oracle mapped for one world and asked in
/// another read obstacles that were not there), with the spreading teacher, critical states
/// weighed three times and the teacher's rescues; an unknown world is
/// refused by name before anything is written.
#[test]
fn imitation_takes_its_episodes_in_several_worlds() {
    let dir = scratch("imitate-worlds");
    let run = dir.join("taught");
    let run_s = run.display().to_string();
    let stdout = ok(&[
        "imitate",
        "--scenario",
        "general",
        "--worlds",
        "static,dynamic-robotis,general,crowd",
        "--teacher-spread",
        "0.5",
        "--critical-weight",
        "3",
        "--rescue",
        "--teacher-berth",
        "0.25",
        "--state",
        "motion",
        "--rounds",
        "2",
        "--round-episodes",
        "8",
        "--epochs",
        "1",
        "--max-steps",
        "30",
        "--buffer-size",
        "2000",
        "-q",
        "--out",
        &run_s,
    ]);
    assert!(stdout.contains("imitate: 2 rounds"), "{stdout}");
    let rounds = std::fs::read_to_string(run.join("imitation.csv")).unwrap();
    assert!(
        rounds.lines().nth(2).unwrap().starts_with("1,student,8,"),
        "{rounds}"
    );
    let missing = dir.join("missing");
    let e = fails(&[
        "imitate",
        "--worlds",
        "static,nowhere",
        "--out",
        &missing.display().to_string(),
    ]);
    assert!(e.contains("nowhere"), "{e}");
    assert!(!missing.exists());
}

/// `imitate --learned-teacher`: in its worlds a committed model is the teacher, so every state
/// gathered there is labelled with that model's greedy int8 action on it, alone (the oracle's
/// labels are its as-good moves, often several); a world not taught, a negative gap and a file
/// that is no model are refused by name before anything is written.
#[test]
fn a_learned_teacher_labels_its_worlds_with_its_own_greedy_actions() {
    let dir = scratch("imitate-learned");
    let run = dir.join("taught");
    let run_s = run.display().to_string();
    let teacher = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/per-d2mqn-static.postcard");
    let teacher_s = teacher.display().to_string();
    let taught = |worlds: &str, out: &str| {
        vec![
            "imitate".to_string(),
            "--scenario".into(),
            "static".into(),
            "--worlds".into(),
            "static".into(),
            "--learned-teacher".into(),
            teacher_s.clone(),
            "--learned-teacher-worlds".into(),
            worlds.into(),
            "--rescue".into(),
            "--rounds".into(),
            "2".into(),
            "--round-episodes".into(),
            "2".into(),
            "--epochs".into(),
            "1".into(),
            "--max-steps".into(),
            "60".into(),
            "-q".into(),
            "--out".into(),
            out.into(),
        ]
    };
    let args = taught("static", &run_s);
    ok(&args.iter().map(String::as_str).collect::<Vec<_>>());
    let good = std::fs::read(run.join("demonstrations.good")).unwrap();
    let states = std::fs::read(run.join("demonstrations.f32")).unwrap();
    let states: Vec<f32> = states
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
        .collect();
    assert_eq!(states.len(), good.len() * policy_core::STATE_LEN);
    let bytes = std::fs::read(&teacher).unwrap();
    let model = Model::from_bytes(&bytes).unwrap();
    let norm = Normalisation::<{ policy_core::STATE_LEN }>::default_for_lds01();
    for (x, &label) in states.chunks_exact(policy_core::STATE_LEN).zip(&good) {
        // The stored state is the student's normalised input; the teacher reads the raw one.
        let raw: Vec<f32> = x
            .iter()
            .zip(norm.scale.iter().zip(&norm.offset))
            .map(|(v, (s, o))| (v - o) / s)
            .collect();
        let action = model.infer(&raw).unwrap().action;
        assert_eq!(
            label,
            1 << action,
            "a label that is not the teacher's action"
        );
    }
    let stray = dir.join("stray");
    let args = taught("crowd", &stray.display().to_string());
    let e = fails(&args.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(e.contains("crowd is not one of --worlds"), "{e}");
    assert!(!stray.exists());
    let mut args = taught("static", &stray.display().to_string());
    args.push("--learned-teacher-gap=-0.5".into());
    let e = fails(&args.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(e.contains("--learned-teacher-gap must be >= 0"), "{e}");
    assert!(!stray.exists());
    let broken = dir.join("broken.postcard");
    std::fs::write(&broken, b"not a model").unwrap();
    let mut args = taught("static", &stray.display().to_string());
    args[6] = broken.display().to_string();
    let e = fails(&args.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(
        e.contains("--learned-teacher") && e.contains("broken.postcard"),
        "{e}"
    );
    assert!(!stray.exists());
}
/// Every command that takes a scenario names every builtin in its help (built from
/// `sim_host::scenario::BUILTIN`).
#[test]
fn every_scenario_help_names_every_builtin() {
    for command in ["train", "eval", "imitate"] {
        let help = ok(&[command, "--help"]);
        for (name, _) in sim_host::scenario::BUILTIN {
            assert!(
                help.contains(name),
                "`trainer-host {command} --help` lacks {name}"
            );
        }
    }
}
