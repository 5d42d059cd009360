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

/// The RGB pixels of a PNG, row-major, with its width.
fn png_pixels(path: &Path) -> (Vec<[u8; 3]>, u32) {
    let decoder = png::Decoder::new(std::fs::File::open(path).unwrap());
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb, "{}", path.display());
    let pixels = buf[..info.buffer_size()]
        .chunks_exact(3)
        .map(|p| [p[0], p[1], p[2]])
        .collect();
    (pixels, info.width)
}

/// The first path colour of `render` (`sim-host/src/render.rs`, `PATH_COLORS[0]`): episode 0.
const FIRST_PATH: [u8; 3] = [110, 40, 190];
/// The robot's outline and arrow (`render.rs`, `ROBOT`).
const ROBOT: [u8; 3] = [20, 20, 20];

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
    // The first episode's path is drawn in its colour, which the plain map has nowhere.
    let count = |path: &Path| {
        let (pixels, _) = png_pixels(path);
        pixels.iter().filter(|&&p| p == FIRST_PATH).count()
    };
    let (on_plain, on_with) = (count(&plain), count(&with));
    assert_eq!(on_plain, 0, "the plain map has no path pixel");
    assert!(on_with > 100, "{on_with} pixels of the first path");
}

#[test]
fn render_frame_draws_the_robot_where_it_is() {
    // render_frame maps the scenario's bounds, 0.05 m wider each side, onto the square.
    let size = 200u32;
    let mut env = Env::new(Scenario::builtin("static").unwrap(), EnvParams::default());
    let start = env.reset(0).pose;
    let (x0, y0, x1, y1) = env.world_scenario().bounds();
    let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
    let half = 0.5 * (x1 - x0).max(y1 - y0) + 0.05;
    let pixel_of = |x: f32, y: f32| {
        let col = ((x - (cx - half)) / (2.0 * half) * size as f32) as i64;
        let row = ((1.0 - (y - (cy - half)) / (2.0 * half)) * size as f32) as i64;
        (col, row)
    };
    let robot_near = |pixels: &[u8], (col, row): (i64, i64)| {
        (-2..=2).any(|dr| {
            (-2..=2).any(|dc| {
                let (c, r) = (col + dc, row + dr);
                let i = 3 * (r * size as i64 + c) as usize;
                (0..size as i64).contains(&c)
                    && (0..size as i64).contains(&r)
                    && pixels[i..i + 3] == ROBOT
            })
        })
    };
    let at_start = pixel_of(start.x, start.y);
    let frame = sim_host::render::render_frame(&env, size).unwrap();
    assert!(
        robot_near(&frame, at_start),
        "the robot at its start {at_start:?}"
    );
    // Driven straight ahead for 2 s (0.3 m, several robot radii at this scale): the robot is
    // drawn where it went and no longer where it started.
    let mut now = start;
    for step in 0..10 {
        let s = env.step(2);
        assert!(
            !(s.terminated || s.info.goal_reached),
            "step {step}: ten steps ahead without a collision or goal"
        );
        now = s.obs.pose;
    }
    let frame = sim_host::render::render_frame(&env, size).unwrap();
    assert!(
        robot_near(&frame, pixel_of(now.x, now.y)),
        "the robot where it is now"
    );
    assert!(
        !robot_near(&frame, at_start),
        "nothing of the robot left at its start"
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
fn bench_measures_every_scenario_and_sensor_preset() {
    let csv_path = tmp("bench.csv");
    let out = bin()
        .args([
            "bench",
            "--steps",
            "300",
            "--envs",
            "4",
            "--max-threads",
            "2",
            "--csv",
        ])
        .arg(&csv_path)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mut reader = csv::Reader::from_path(&csv_path).unwrap();
    assert_eq!(
        reader.headers().unwrap(),
        sim_host::bench::CSV_HEADER.as_slice()
    );
    let rows: Vec<csv::StringRecord> = reader.records().map(Result::unwrap).collect();
    let mut expected = Vec::new();
    for name in ["static", "dynamic", "complex"] {
        for scan in ["paper", "lds01", "lds02"] {
            expected.push((name.to_owned(), scan.to_owned()));
        }
    }
    let got: Vec<_> = rows
        .iter()
        .map(|r| (r[0].to_owned(), r[1].to_owned()))
        .collect();
    assert_eq!(got, expected);
    for r in &rows {
        assert_eq!(&r[4], "300");
        assert!(r[7].parse::<f64>().unwrap() > 0.0, "{r:?}");
    }
    // The text has the same rows, and two VecEnv rows (1 and 2 threads) per scenario.
    let text = String::from_utf8(out.stdout).unwrap();
    for name in ["static", "dynamic", "complex"] {
        let rows = text
            .lines()
            .filter(|l| l.starts_with(&format!("| {name} |")));
        assert_eq!(rows.count(), 5, "{text}");
    }
    let bad = bin()
        .args(["bench", "--steps", "10", "--scans", "lds9"])
        .output()
        .unwrap();
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("unknown scan preset"));
}

#[test]
fn render_draws_a_drawn_scenarios_episode() {
    let a = tmp("drawn-2.png");
    let out = bin()
        .args([
            "render",
            "--scenario",
            "drawn",
            "--episode",
            "2",
            "--size",
            "300",
            "-o",
        ])
        .arg(&a)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(png_size(&a).0 >= 300);
    let b = tmp("drawn-3.png");
    let out = bin()
        .args([
            "render",
            "--scenario",
            "drawn",
            "--episode",
            "3",
            "--size",
            "300",
            "-o",
        ])
        .arg(&b)
        .output()
        .unwrap();
    assert!(out.status.success());
    assert_ne!(
        std::fs::read(&a).unwrap(),
        std::fs::read(&b).unwrap(),
        "episodes 2 and 3 drew the same world"
    );
    // --episode belongs to drawn scenarios; a drawn scenario's trajectory needs it.
    let out = bin()
        .args(["render", "--scenario", "static", "--episode", "1", "-o"])
        .arg(tmp("x.png"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--episode is for drawn scenarios"));
    let csv = tmp("drawn.csv");
    std::fs::write(&csv, "episode,step,x,y,yaw\n0,0,0,0,0\n").unwrap();
    let out = bin()
        .args(["render", "--scenario", "drawn", "--trajectory"])
        .arg(&csv)
        .arg("-o")
        .arg(tmp("y.png"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--episode K"));
}

/// Every command that takes a scenario names every builtin in its help (the help is built from
/// `sim_host::scenario::BUILTIN`, not kept by hand).
#[test]
fn every_scenario_help_names_every_builtin() {
    for command in ["render", "robot", "ros2-robot"] {
        let out = Command::new(env!("CARGO_BIN_EXE_sim-host"))
            .args([command, "--help"])
            .output()
            .unwrap();
        let help = String::from_utf8_lossy(&out.stdout);
        for (name, _) in sim_host::scenario::BUILTIN {
            assert!(
                help.contains(name),
                "`sim-host {command} --help` lacks {name}:\n{help}"
            );
        }
    }
}
