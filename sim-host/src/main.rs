//! `sim-host`: pictures of the scenarios and throughput figures. Glue only; the logic is in the
//! library.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::{Args, Parser, Subcommand};
use sim_host::bench::{bench_env, bench_vec_env, table};
use sim_host::{DriveModel, EnvParams, ScanModel, load_scenario};

/// The TurtleBot3 simulator of the PER-D2MQN reproduction.
#[derive(Parser, Debug)]
#[command(version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Draw a scenario (walls, obstacles, goal spots, LIDAR rays from the start pose) and,
    /// optionally, robot paths from a trajectory CSV, to a PNG.
    Render(RenderArgs),
    /// Print env steps/s per scenario on one core and VecEnv scaling with threads.
    Bench(BenchArgs),
    /// Run scripted controllers (circling, a scan-only reactive avoider, an oracle planner that
    /// knows the obstacles' true states) through the evaluation episodes of `trainer-host eval`
    /// and print their figures: the bound a learner is measured against (docs/results/baselines/).
    ///
    /// Example: sim-host baseline --scenario dynamic --controllers reactive,oracle --margins
    /// 0.02,0.03
    Baseline(BaselineArgs),
    /// Be the robot on a CAN bus (for firmware-demo's controller and the bus tests): publish LIDAR
    /// segments, odometry and goal every control period, apply the wheel commands that answer
    /// them, print goals and collisions.
    ///
    /// Example: sim-host robot --iface vcan0 --scenario static --seed 1 --clock lock-step
    Robot(sim_host::robot::RobotConfig),
    /// Run the simulated TurtleBot3 as a ROS 2 robot: publish /scan, /odom and /goal_pose each
    /// period and drive with the /cmd_vel that answers (turtlenav-ros2, docs/ROS2.md).
    #[command(name = "ros2-robot")]
    Ros2Robot(Box<sim_host::ros2_robot::Ros2RobotConfig>),
}

/// Arguments of `sim-host render`.
#[derive(Args, Debug)]
struct RenderArgs {
    /// Builtin scenario or path to a .toml scenario file. Default: static.
    #[arg(long, default_value = "static", help = sim_host::scenario::scenario_help())]
    scenario: String,
    /// Output PNG. Default: world.png.
    #[arg(short, long, default_value = "world.png")]
    output: PathBuf,
    /// Trajectory CSV to draw (format: sim-host README, "Trajectory CSV"). Default: none.
    #[arg(long)]
    trajectory: Option<PathBuf>,
    /// Image width and height in pixels. Default: 1000.
    #[arg(long, default_value_t = 1000)]
    size: u32,
    /// A drawn scenario (docs/SPEC.md section 23): draw the world of this episode of
    /// `trainer-host eval --seed SEED` (and only this episode of the trajectory). Default: the
    /// world of episode seed 0.
    #[arg(long)]
    episode: Option<u32>,
    /// With `--episode`: the evaluation's run seed. Default 1 (trainer-host eval's).
    #[arg(long, default_value_t = 1)]
    seed: u64,
}

/// Arguments of `sim-host bench`.
#[derive(Args, Debug)]
struct BenchArgs {
    /// Env steps per single-core measurement. Default: 1,000,000.
    #[arg(long, default_value_t = 1_000_000)]
    steps: u64,
    /// Environments in the VecEnv measurements. Default: 64.
    #[arg(long, default_value_t = 64)]
    envs: usize,
    /// Largest thread count for VecEnv (measured at 1, 2, 4, ... up to it). Default: the number of
    /// cores.
    #[arg(long)]
    max_threads: Option<usize>,
    /// Scenarios to measure (builtin names or paths). Default: static, dynamic, complex.
    #[arg(long, num_args = 1.., default_values_t = ["static".to_string(), "dynamic".to_string(), "complex".to_string()])]
    scenarios: Vec<String>,
    /// LIDARs of the single-core rows, each a preset (`paper`, `lds01`, `lds02`) or a TOML
    /// inline table (docs/SPEC.md section 22). Default: all three presets. The VecEnv rows use
    /// the first.
    #[arg(long, num_args = 1.., default_values = ["paper", "lds01", "lds02"], value_parser = ScanModel::parse_arg)]
    scans: Vec<ScanModel>,
    /// Also write the single-core rows to this CSV (columns: `sim_host::bench::CSV_HEADER`).
    #[arg(long, value_name = "CSV")]
    csv: Option<PathBuf>,
}

/// A controller named on the command line.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
enum ControllerName {
    /// Action 4 (full left turn) forever.
    Circle,
    /// Scan-only avoider on the 28-value state.
    Reactive,
    /// Planner with the obstacles' true states (once per margin and position error).
    Oracle,
    /// The oracle that also knows the random walkers' future turns and bounces (a bound only).
    OracleFutures,
    /// Nav2's DWB on the scan, in the learner's envelope (0.15 m/s, +-1.5 rad/s).
    Dwb,
    /// Nav2's DWB on the scan, in the Burger's full envelope (0.22 m/s, +-2.84 rad/s).
    DwbBurger,
}

/// Arguments of `sim-host baseline`.
#[derive(Args, Debug)]
struct BaselineArgs {
    /// Builtin scenarios or paths to .toml scenario files. Default: static.
    #[arg(long, value_delimiter = ',', default_values_t = ["static".to_string()])]
    scenarios: Vec<String>,
    /// Controllers to run. Default: circle, reactive, oracle.
    #[arg(long, value_enum, value_delimiter = ',', default_values_t = [ControllerName::Circle, ControllerName::Reactive, ControllerName::Oracle])]
    controllers: Vec<ControllerName>,
    /// Evaluation episodes (the project's targets for learned policies use 100). Default: 100.
    #[arg(long, default_value_t = 100)]
    episodes: u32,
    /// Run seed of the evaluation episodes (as `trainer-host eval --seed`). Default: 1.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// The reactive controller's clearances beyond the collision distance (m), one row each.
    /// Default: 0.15 (`sim_host::baseline::REACTIVE_MARGIN`).
    #[arg(long, value_delimiter = ',', default_values_t = [sim_host::baseline::REACTIVE_MARGIN])]
    reactive_margins: Vec<f32>,
    /// DWB's clearances beyond the collision distance (m), one row each. Default: 0.10
    /// (`sim_host::dwb::DWB_MARGIN`).
    #[arg(long, value_delimiter = ',', default_values_t = [sim_host::dwb::DWB_MARGIN])]
    dwb_margins: Vec<f32>,
    /// The oracle's clearances beyond the collision distance (m), one row each. Default: 0.02.
    #[arg(long, value_delimiter = ',', default_values_t = [0.02])]
    margins: Vec<f32>,
    /// The oracle's error of the obstacle positions it is told (sd, m, per axis), one row each.
    /// Default: 0 (exact).
    #[arg(long, value_delimiter = ',', default_values_t = [0.0])]
    position_errors: Vec<f32>,
    /// How fast the oracle's clearance from a mover that neither follows a known path nor gives
    /// way (a random walker, a blind pedestrian) grows along a plan, as a fraction of its speed (`sim_host::baseline::Controller::Oracle::spread`), one row
    /// each. Default: 0 (none).
    #[arg(long, value_delimiter = ',', default_values_t = [0.0])]
    spreads: Vec<f32>,
    /// Steps per episode (docs/SPEC.md section 4). Default: 500.
    #[arg(long, default_value_t = 500)]
    max_steps: u32,
    /// Trajectory CSV of the last row run (for `sim-host render --trajectory`). Default: none.
    #[arg(long)]
    trajectory: Option<PathBuf>,
    /// The LIDAR: a preset (`paper`, `lds01`, `lds02`) or a TOML inline table (docs/SPEC.md
    /// section 22). Default: the scenario file's, else `paper` (the paper's 24 exact rays).
    #[arg(long, default_value = "paper", value_parser = ScanModel::parse_arg)]
    scan: ScanModel,
    /// Command latency, wheel noise, odometry drift (docs/SPEC.md section 22), a TOML inline
    /// table (`{ command_latency = 1 }`). Default: the scenario file's, else none.
    #[arg(long, default_value = "none", value_parser = DriveModel::parse_arg)]
    drive: DriveModel,
    /// Also write every row as JSON to this file: an array of `sim_host::baseline::BaselineReport`
    /// (the figures under `trainer-host eval --json`'s names). Default: none.
    #[arg(long, value_name = "FILE")]
    json: Option<PathBuf>,
}

fn main() -> ExitCode {
    match run() {
        Ok(code) => code,
        Err(e) => {
            eprintln!("sim-host: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run() -> anyhow::Result<ExitCode> {
    match Cli::parse().command {
        Command::Render(a) => render(a),
        Command::Bench(a) => bench(a),
        Command::Baseline(a) => baseline(a),
        Command::Robot(a) => robot(a),
        Command::Ros2Robot(a) => ros2_robot(*a),
    }
}

fn render(a: RenderArgs) -> anyhow::Result<ExitCode> {
    let mut scenario = load_scenario(&a.scenario)?;
    let mut trajectory = match &a.trajectory {
        Some(p) => Some(
            sim_host::trajectory::read_trajectory(p)
                .with_context(|| format!("reading {}", p.display()))?,
        ),
        None => None,
    };
    match (&scenario.drawn, a.episode) {
        (Some(drawn), Some(k)) => {
            let seed = sim_host::rollout::eval_episode_seed(a.seed, k);
            let params = EnvParams::default();
            scenario = drawn.draw(
                seed,
                params.robot_radius,
                &scenario.name,
                scenario.completion_goals,
            );
            // Each episode of a drawn scenario has its own world: draw only this one's path.
            if let Some(t) = &mut trajectory {
                t.episodes.retain(|&e, _| e == u64::from(k));
            }
        }
        (Some(_), None) if trajectory.is_some() => anyhow::bail!(
            "{} draws a new world each episode: say which with --episode K",
            a.scenario
        ),
        (None, Some(_)) => {
            anyhow::bail!(
                "--episode is for drawn scenarios; {} is one world",
                a.scenario
            )
        }
        _ => {}
    }
    sim_host::render::render(
        &scenario,
        &EnvParams::default(),
        trajectory.as_ref(),
        &a.output,
        a.size,
    )
    .with_context(|| format!("drawing {}", a.output.display()))?;
    println!("wrote {}", a.output.display());
    Ok(ExitCode::SUCCESS)
}

fn bench(a: BenchArgs) -> anyhow::Result<ExitCode> {
    let scenarios = a
        .scenarios
        .iter()
        .map(|s| load_scenario(s))
        .collect::<Result<Vec<_>, _>>()?;
    println!(
        "## One environment, one core ({} steps, random actions, default EnvParams but the scan)\n",
        a.steps
    );
    let with_scan = |scan: &ScanModel| EnvParams {
        scan: *scan,
        ..EnvParams::default()
    };
    let mut rows = Vec::new();
    for s in &scenarios {
        for scan in &a.scans {
            rows.push(bench_env(s, &with_scan(scan), a.steps));
        }
    }
    println!("{}", table(&rows));
    if let Some(path) = &a.csv {
        let mut w =
            csv::Writer::from_path(path).with_context(|| format!("writing {}", path.display()))?;
        w.write_record(sim_host::bench::CSV_HEADER)?;
        for r in &rows {
            w.write_record(r.csv_record())?;
        }
        w.flush()?;
    }
    let params = with_scan(&a.scans[0]);
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let max_threads = a.max_threads.unwrap_or(cores).max(1);
    let batches = (a.steps / a.envs.max(1) as u64).max(1);
    println!(
        "## VecEnv, {} environments, {batches} batch steps ({cores} cores available)\n",
        a.envs
    );
    let mut rows = Vec::new();
    for s in &scenarios {
        let mut t = 1;
        while t <= max_threads {
            rows.push(bench_vec_env(s, &params, a.envs, t, batches));
            t *= 2;
        }
    }
    println!("{}", table(&rows));
    Ok(ExitCode::SUCCESS)
}

/// The controllers `a` names, one per margin and position error.
fn baseline_controllers(a: &BaselineArgs) -> Vec<sim_host::baseline::Controller> {
    use sim_host::baseline::{Controller, Envelope, Futures};
    let mut controllers = Vec::new();
    for c in &a.controllers {
        match c {
            ControllerName::Circle => controllers.push(Controller::Circle),
            ControllerName::Reactive => controllers.extend(
                a.reactive_margins
                    .iter()
                    .map(|&margin| Controller::Reactive { margin }),
            ),
            ControllerName::Oracle | ControllerName::OracleFutures => {
                let futures = match c {
                    ControllerName::Oracle => Futures::Extrapolated,
                    _ => Futures::Simulated,
                };
                for &margin in &a.margins {
                    for &position_error in &a.position_errors {
                        for &spread in &a.spreads {
                            controllers.push(Controller::Oracle {
                                margin,
                                position_error,
                                futures,
                                spread,
                            });
                        }
                    }
                }
            }
            ControllerName::Dwb | ControllerName::DwbBurger => {
                let envelope = match c {
                    ControllerName::Dwb => Envelope::Learner,
                    _ => Envelope::Burger,
                };
                controllers.extend(
                    a.dwb_margins
                        .iter()
                        .map(|&margin| Controller::Dwb { envelope, margin }),
                );
            }
        }
    }
    controllers
}

fn baseline(a: BaselineArgs) -> anyhow::Result<ExitCode> {
    use sim_host::baseline::run_baseline;
    let params = EnvParams {
        max_steps: a.max_steps,
        scan: a.scan,
        drive: a.drive,
        ..EnvParams::default()
    };
    params.validate().map_err(anyhow::Error::msg)?;
    for &m in a
        .margins
        .iter()
        .chain(&a.position_errors)
        .chain(&a.reactive_margins)
        .chain(&a.dwb_margins)
    {
        anyhow::ensure!(
            m.is_finite() && m >= 0.0,
            "--margins, --reactive-margins, --dwb-margins and --position-errors must be >= 0 (m), \
             got {m}"
        );
    }
    let controllers = baseline_controllers(&a);
    println!(
        "| scenario | controller | episodes | collision-free % | goals/episode | completed % (>= N goals) | stalled % | flag |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    let rows = a.scenarios.len() * controllers.len();
    let mut reports = Vec::with_capacity(rows);
    for name in &a.scenarios {
        let scenario = load_scenario(name)?;
        let n = scenario.completion_goals;
        for &c in &controllers {
            let mut writer = match &a.trajectory {
                Some(p) if reports.len() + 1 == rows => Some(
                    sim_host::trajectory::TrajectoryWriter::create(p)
                        .with_context(|| format!("creating {}", p.display()))?,
                ),
                _ => None,
            };
            let run =
                run_baseline(
                    &scenario,
                    &params,
                    c,
                    a.episodes,
                    a.seed,
                    |e, event| match writer.as_mut() {
                        Some(w) => w.record(e, event),
                        None => Ok(()),
                    },
                )?;
            if let Some(w) = writer {
                w.finish()?;
            }
            let report = run.report(name, n, c, a.seed);
            let f = &report.figures;
            println!(
                "| {} | {} | {} | {:.1} | {:.2} | {:.1} (N = {n}) | {:.1} | {} |",
                scenario.name,
                report.label,
                f.episodes,
                100.0 * f.success_rate,
                f.goals_per_episode,
                100.0 * f.completion.completion_rate,
                100.0 * f.completion.stall_rate,
                if f.completion.mostly_stalls {
                    "stalls"
                } else {
                    ""
                },
            );
            reports.push(report);
        }
    }
    if let Some(p) = &a.trajectory {
        eprintln!("wrote {} (the last row's episodes)", p.display());
    }
    if let Some(p) = &a.json {
        std::fs::write(p, serde_json::to_string_pretty(&reports)? + "\n")
            .with_context(|| format!("writing {}", p.display()))?;
        eprintln!("wrote {} ({} rows)", p.display(), reports.len());
    }
    Ok(ExitCode::SUCCESS)
}

fn robot(config: sim_host::robot::RobotConfig) -> anyhow::Result<ExitCode> {
    let report = sim_host::robot::run(&config, &mut std::io::stdout().lock())
        .with_context(|| format!("robot on {}", config.iface))?;
    publish(&report, &config.run, "bus")
}

fn ros2_robot(config: sim_host::ros2_robot::Ros2RobotConfig) -> anyhow::Result<ExitCode> {
    let report = sim_host::ros2_robot::run(&config, &mut std::io::stdout().lock())
        .context("robot over ROS 2")?;
    publish(&report, &config.run, "ros2")
}

/// What both robots end with: the figures' line on stdout and `--report`'s JSON.
fn publish(
    report: &sim_host::robot_report::RobotReport,
    run: &sim_host::robot_loop::RobotLoopConfig,
    link: &str,
) -> anyhow::Result<ExitCode> {
    report.figures(&run.scenario, run.seed).publish(
        link,
        &mut std::io::stdout().lock(),
        run.report.as_deref(),
    )?;
    Ok(ExitCode::SUCCESS)
}
