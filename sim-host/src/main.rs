//! `sim-host`: pictures of the scenarios and throughput figures. Glue only; the logic is in the library.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::{Args, Parser, Subcommand};
use sim_host::bench::{bench_env, bench_vec_env, table};
use sim_host::{EnvParams, load_scenario};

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
    /// Be the robot on a CAN bus (issue 5): publish LIDAR segments, odometry and goal every control
    /// period, apply the wheel commands that answer them, print goals and collisions.
    ///
    /// Example: sim-host robot --iface vcan0 --scenario static --seed 1 --clock lock-step
    Robot(sim_host::robot::RobotConfig),
}

/// Arguments of `sim-host render`.
#[derive(Args, Debug)]
struct RenderArgs {
    /// Builtin scenario (static, dynamic, complex) or path to a .toml scenario file. Default: static.
    #[arg(long, default_value = "static")]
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
    /// Largest thread count for VecEnv (measured at 1, 2, 4, ... up to it). Default: the number of cores.
    #[arg(long)]
    max_threads: Option<usize>,
    /// Scenarios to measure (builtin names or paths). Default: static, dynamic, complex.
    #[arg(long, num_args = 1.., default_values_t = ["static".to_string(), "dynamic".to_string(), "complex".to_string()])]
    scenarios: Vec<String>,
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
        Command::Robot(a) => robot(a),
    }
}

fn render(a: RenderArgs) -> anyhow::Result<ExitCode> {
    let scenario = load_scenario(&a.scenario)?;
    let trajectory = match &a.trajectory {
        Some(p) => Some(
            sim_host::trajectory::read_trajectory(p)
                .with_context(|| format!("reading {}", p.display()))?,
        ),
        None => None,
    };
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
    let params = EnvParams::default();
    let scenarios = a
        .scenarios
        .iter()
        .map(|s| load_scenario(s))
        .collect::<Result<Vec<_>, _>>()?;
    println!(
        "## One environment, one core ({} steps, random actions, default EnvParams)\n",
        a.steps
    );
    let rows: Vec<_> = scenarios
        .iter()
        .map(|s| bench_env(s, &params, a.steps))
        .collect();
    println!("{}", table(&rows));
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

fn robot(config: sim_host::robot::RobotConfig) -> anyhow::Result<ExitCode> {
    let report = sim_host::robot::run(&config, &mut std::io::stdout().lock())
        .with_context(|| format!("robot on {}", config.iface))?;
    println!("{}", report.summary());
    if let Some(latency) = report.latency_summary() {
        println!("{latency}");
    }
    Ok(ExitCode::SUCCESS)
}
