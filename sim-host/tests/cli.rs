//! Tiny-budget smoke runs of every `sim-host` command.

use std::path::{Path, PathBuf};
use std::process::Command;

use policy_core::state::IDX_GOAL_BEARING;
use sim_host::reward::yaw_reward;
use sim_host::rollout::{self, run_episode};
use sim_host::scenario::BUILTIN;
use sim_host::trajectory::TrajectoryWriter;
use sim_host::{Env, EnvParams, Scenario};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_sim-host"))
}

fn tmp(name: &str) -> PathBuf {
    // Under cargo's per-target temp dir, so runs do not litter the system's /tmp.
    let dir =
        Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("sim-host-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// Width and height from a PNG's IHDR chunk, after checking the signature.
fn png_size(path: &Path) -> (u32, u32) {
    let bytes = std::fs::read(path).unwrap();
    assert_eq!(
        &bytes[..8],
        b"\x89PNG\r\n\x1a\n",
        "{} is a PNG",
        path.display()
    );
    assert_eq!(&bytes[12..16], b"IHDR");
    let w = u32::from_be_bytes(bytes[16..20].try_into().unwrap());
    let h = u32::from_be_bytes(bytes[20..24].try_into().unwrap());
    (w, h)
}

/// A trajectory CSV (README format, written by the library's helpers) from a greedy "face the
/// goal" driver, two episodes.
fn write_trajectory(scenario: &str, path: &Path) {
    let params = EnvParams {
        max_steps: 150,
        ..EnvParams::default()
    };
    let mut env = Env::new(Scenario::builtin(scenario).unwrap(), params);
    let mut csv = TrajectoryWriter::create(path).unwrap();
    for episode in 0..2u32 {
        let face_the_goal = |obs: &sim_host::Observation| {
            let theta = obs.state[IDX_GOAL_BEARING];
            let action = (0..5)
                .max_by(|&a, &b| yaw_reward(theta, a).total_cmp(&yaw_reward(theta, b)))
                .unwrap();
            Ok(rollout::Command::Action(action))
        };
        run_episode(
            &mut env,
            episode,
            u64::from(episode),
            face_the_goal,
            |event| csv.record(episode, event),
        )
        .unwrap();
    }
    csv.finish().unwrap();
}

#[test]
fn render_writes_a_png_of_each_scenario() {
    for (name, _) in BUILTIN {
        let out = tmp(&format!("{name}.png"));
        let st = bin()
            .args(["render", "--scenario", name, "-o"])
            .arg(&out)
            .args(["--size", "400"])
            .status()
            .unwrap();
        assert!(st.success(), "{name}");
        let (w, h) = png_size(&out);
        assert_eq!(h, 400);
        assert!(w > 400, "map plus legend panel: {w}");
    }
}

#[test]
fn render_draws_a_trajectory() {
    let csv = tmp("traj.csv");
    write_trajectory("static", &csv);
    let plain = tmp("plain.png");
    let with = tmp("with.png");
    assert!(
        bin()
            .args(["render", "--scenario", "static", "-o"])
            .arg(&plain)
            .status()
            .unwrap()
            .success()
    );
    assert!(
        bin()
            .args(["render", "--scenario", "static", "-o"])
            .arg(&with)
            .arg("--trajectory")
            .arg(&csv)
            .status()
            .unwrap()
            .success()
    );
    assert_eq!(png_size(&with), png_size(&plain));
    assert_ne!(
        std::fs::read(&with).unwrap(),
        std::fs::read(&plain).unwrap(),
        "the path changes the picture"
    );
}

#[test]
fn render_reports_a_bad_trajectory_and_a_bad_scenario() {
    let csv = tmp("bad.csv");
    std::fs::write(&csv, "episode,step,x,y\n0,0,0,0\n").unwrap();
    let out = bin()
        .args(["render", "-o"])
        .arg(tmp("never.png"))
        .arg("--trajectory")
        .arg(&csv)
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("`yaw`"));
    let out = bin()
        .args(["render", "--scenario", "stattic", "-o"])
        .arg(tmp("never.png"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown scenario `stattic`"));
}

#[test]
fn bench_prints_a_table_per_scenario() {
    let out = bin()
        .args([
            "bench",
            "--steps",
            "300",
            "--envs",
            "4",
            "--max-threads",
            "2",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    for name in ["static", "dynamic", "complex"] {
        // One single-core row and two VecEnv rows (1 and 2 threads).
        assert_eq!(
            text.lines()
                .filter(|l| l.starts_with(&format!("| {name} |")))
                .count(),
            3,
            "{text}"
        );
    }
    assert!(text.contains("env steps/s"));
}
