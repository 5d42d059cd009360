//! The command line: `train`, `export`, `eval`, `plot`, `bench`, `compare`, parsed with clap and
//! handed to the library; errors (anyhow, here only) are printed on one line.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{CommandFactory, FromArgMatches, Parser, Subcommand};

use trainer_host::config::TrainConfig;
use trainer_host::progress::ProgressMode;
use trainer_host::run::{OpenMode, read_config};
use trainer_host::train::TrainOptions;

/// Train, export, evaluate and plot DQN-family obstacle-avoidance policies for the TurtleBot3
/// simulator (sim-host), in the format the robot runs (policy-core).
#[derive(Parser, Debug)]
#[command(name = "trainer-host", version, about, long_about = None, args_override_self = true)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Subcommand, Debug)]
pub enum Command {
    /// Train an agent into a run directory (config.toml, metrics.csv, checkpoint.safetensors).
    ///
    /// Example: trainer-host train --scenario static --algo per-d2mqn --episodes 500 --seed 1
    /// --out runs/a
    // Boxed: the configuration it flattens makes it the largest variant.
    Train(Box<TrainArgs>),
    /// Teach a network by DAgger with the oracle (it reads the world's true state) into a run
    /// directory that export, eval and `train --resume` (PER-D2MQN fine-tuning) take.
    ///
    /// Example: trainer-host imitate --scenario general --scan lds02 --state motion --seed 1
    /// --out runs/taught
    // Boxed: the configuration it flattens makes it large.
    Imitate(Box<ImitateArgs>),
    /// Export a run's latest checkpoint: int8 policy-core model plus float .safetensors beside it.
    ///
    /// Example: trainer-host export runs/a -o runs/a/policy.postcard
    Export(ExportArgs),
    /// Roll out an exported model greedily and print the paper's figures.
    ///
    /// Example: trainer-host eval --model runs/a/policy.postcard --scenario dynamic --episodes 100
    Eval(EvalArgs),
    /// Plot the per-episode reward of one or more runs into a PNG.
    ///
    /// Example: trainer-host plot runs/a runs/b -o curves.png
    Plot(PlotArgs),
    /// Time one gradient step (batch 64, replay of random transitions).
    Bench(BenchArgs),
    /// Run the paper's matrix (algorithms x scenarios x seeds: train, export, eval), resumably,
    /// and write report.md with the paper's tables and figures.
    ///
    /// Example: trainer-host compare --algos dqn,per-d2mqn --scenarios static --seeds 1,2 --out
    /// runs/compare
    // Boxed: the base configuration makes it the largest variant by far.
    Compare(Box<trainer_host::compare::CompareArgs>),
    /// One run of a `compare --executor slurm` plan (what each Slurm array task runs).
    #[command(hide = true)]
    CompareTask(CompareTaskArgs),
}

/// `compare-task`.
#[derive(clap::Args, Debug)]
pub struct CompareTaskArgs {
    /// The array's plan (`--out/slurm/NAME.plan.json`, written by `compare`).
    #[arg(long)]
    pub plan: PathBuf,
    /// The run's index in the plan. Default: `$SLURM_ARRAY_TASK_ID`.
    #[arg(long)]
    pub index: Option<usize>,
}

/// `train`.
#[derive(clap::Args, Debug)]
pub struct TrainArgs {
    /// Run directory to create (or to continue with --resume).
    #[arg(long)]
    pub out: PathBuf,
    /// Continue the run in --out from its last checkpoint, with its config.toml. Only
    /// --episodes may be given, to extend it; any other change is refused and the folder is left
    /// as it was.
    #[arg(long, conflicts_with = "resume_if_any")]
    pub resume: bool,
    /// Resume the run in --out if it has a checkpoint of this configuration (the flags and
    /// --config), else start it; a run killed before its first checkpoint starts again. What
    /// scripts that may be re-run use (tools/train.sh).
    #[arg(long)]
    pub resume_if_any: bool,
    /// Start from another run's trained weights (knowledge transfer, the paper's Fig. 12); used
    /// only when the run starts.
    #[arg(long, value_name = "RUN", conflicts_with = "resume")]
    pub init_from: Option<PathBuf>,
    /// TOML file of configuration values (flags given here override it).
    #[arg(long, value_name = "FILE", conflicts_with = "resume")]
    pub config: Option<PathBuf>,
    /// No progress output.
    #[arg(long, short)]
    pub quiet: bool,
    /// Write where this call's time went (seconds per part of a training step: act, env, input,
    /// store, and the update's sample, target, online pass, loss, backward, Adam) as JSON to FILE
    /// (trainer_host::timing; docs/PERFORMANCE.md's split).
    #[arg(long, value_name = "FILE")]
    pub timing: Option<PathBuf>,
    /// Training configuration (defaults: docs/SPEC.md section 6, the paper's Table 2).
    #[command(flatten)]
    pub train: TrainConfig,
}

/// The scripted teachers of `imitate`.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum TeacherName {
    /// The planner that reads the obstacles' true states (`sim-host baseline --controllers oracle`).
    Oracle,
    /// The scan-only reactive controller.
    Reactive,
}

/// `imitate`.
#[derive(clap::Args, Debug)]
pub struct ImitateArgs {
    /// Run directory to create.
    #[arg(long)]
    pub out: PathBuf,
    /// The teacher. Default: oracle.
    #[arg(long, value_enum, default_value_t = TeacherName::Oracle)]
    pub teacher: TeacherName,
    /// The teacher's clearance beyond the collision distance (m). Default 0.02 (the oracle's in
    /// docs/results/baselines/).
    #[arg(long, default_value_t = 0.02)]
    pub teacher_margin: f32,
    /// How fast the oracle's clearance from a mover that neither follows a known path nor gives
    /// way (a random walker, a blind pedestrian) grows along its plans, as a fraction of its speed
    /// (`sim_host::baseline::Controller::Oracle::spread`). Default 0 (none).
    #[arg(long, default_value_t = 0.0)]
    pub teacher_spread: f32,
    /// DAgger rounds; round 0 the teacher drives, then the student. Default 6.
    #[arg(long, default_value_t = 6)]
    pub rounds: u32,
    /// Training episodes per round. Default 50.
    #[arg(long, default_value_t = 50)]
    pub round_episodes: u32,
    /// Passes over every gathered state after each round. Default 4.
    #[arg(long, default_value_t = 4)]
    pub epochs: u32,
    /// The large-margin loss's margin. Default 0.8 (DQfD, Hester et al. 2018; the fine-tuning's
    /// `--demo-weight` term uses the same, `trainer_host::learner::DEMO_MARGIN`).
    #[arg(long, default_value_t = trainer_host::learner::DEMO_MARGIN)]
    pub margin: f32,
    /// Times each training pass takes a state where one of the moves is doomed (no plan of the
    /// oracle's starting with it stays clear for its 6 s), so that the rare states where a wrong
    /// move collides weigh more. Default 1 (as often as any other).
    #[arg(long, default_value_t = 1)]
    pub critical_weight: u32,
    /// Where the student's move is one the oracle finds doomed, take the oracle's instead (the
    /// state is labelled as any other), so that an episode goes on past the mistake and later
    /// states are gathered too. Default: off (the student's move is always taken).
    #[arg(long)]
    pub rescue: bool,
    /// Narrow the oracle's right answers to those whose 1 s arc keeps this much (m) beyond the
    /// collision distance from the scan points of --berth-around (the reactive controller's test:
    /// a judgement the student's state supports); where none does, every move that does.
    /// Default 0 (off).
    #[arg(long, default_value_t = 0.0)]
    pub teacher_berth: f32,
    /// The scan points the berth is kept from. Default: movers (walls are passed as the oracle
    /// passes them).
    #[arg(long, value_enum, default_value_t = trainer_host::imitate::BerthAround::Movers)]
    pub berth_around: trainer_host::imitate::BerthAround,
    /// Worlds to play the episodes in, in turn (builtins or scenario files, comma-separated):
    /// episode k in the k-th modulo their number. Default: --scenario alone, which stays the
    /// run's scenario (export's calibration, `train --resume`).
    #[arg(long, value_delimiter = ',', value_name = "WORLD,...")]
    pub worlds: Vec<String>,
    /// LIDARs to see the episodes with, in turn within each world (presets or TOML inline
    /// tables, separated by `;` since a table holds commas; episode k in pair k modulo the
    /// worlds' and scans' product, world-major). Default: --scan alone, which stays the run's
    /// (export's calibration).
    #[arg(long, value_delimiter = ';', value_name = "SCAN;...", value_parser = sim_host::ScanModel::parse_arg)]
    pub scans: Vec<sim_host::ScanModel>,
    /// A learned policy (an exported model, any state layout) that teaches in the worlds of
    /// --learned-teacher-worlds in the oracle's place: its greedy action is the right answer and
    /// round 0's driver there; the oracle still judges the doomed moves. Default: none.
    #[arg(long, value_name = "MODEL", requires = "learned_teacher_worlds")]
    pub learned_teacher: Option<PathBuf>,
    /// The worlds the learned teacher teaches in (comma-separated, each one of --worlds).
    #[arg(
        long,
        value_delimiter = ',',
        value_name = "WORLD,...",
        requires = "learned_teacher"
    )]
    pub learned_teacher_worlds: Vec<String>,
    /// The learned teacher's right answers: every action whose Q is within this share of the
    /// best's (of max(|Q_best|, 1)). Default 0 (its greedy action alone).
    #[arg(long, default_value_t = 0.0, requires = "learned_teacher")]
    pub learned_teacher_gap: f32,
    /// TOML file of configuration values (flags given here override it).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// No progress output.
    #[arg(long, short)]
    pub quiet: bool,
    /// The world, sensor, state layout, seed and Adam of the student; `episodes` are those of a
    /// later `train --resume` (defaults: docs/SPEC.md section 6).
    #[command(flatten)]
    pub train: TrainConfig,
}

/// `export`.
#[derive(clap::Args, Debug)]
pub struct ExportArgs {
    /// The run directory.
    pub run: PathBuf,
    /// The model file to write; the float weights go next to it as .safetensors.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Episodes of the trained policy in the run's scenario whose states calibrate the int8
    /// activation scales.
    #[arg(long, default_value_t = 10)]
    pub calibration_episodes: u32,
}

/// `eval`.
#[derive(clap::Args, Debug)]
pub struct EvalArgs {
    /// The exported model (policy-core format).
    #[arg(long)]
    pub model: PathBuf,
    /// Builtin scenario or path to a .toml scenario file. Default: static.
    #[arg(long, default_value = "static", help = sim_host::scenario::scenario_help())]
    pub scenario: String,
    /// Episodes to run.
    #[arg(long, default_value_t = 100)]
    pub episodes: u32,
    /// Use the f32 reference network (the .safetensors next to the model) instead of int8.
    #[arg(long)]
    pub float: bool,
    /// Seed of the evaluation episodes.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Steps per episode (docs/SPEC.md section 4).
    #[arg(long, default_value_t = 500)]
    pub max_steps: u32,
    /// The LIDAR: `paper`, `lds01`, `lds02` or a TOML inline table of sim-host `ScanModel`
    /// fields (docs/SPEC.md section 22).
    #[arg(long, default_value = "paper", value_parser = sim_host::ScanModel::parse_arg)]
    pub scan: sim_host::ScanModel,
    /// Command latency, wheel noise, odometry drift: a TOML inline table of sim-host
    /// `DriveModel` fields, or `none` (docs/SPEC.md section 22).
    #[arg(long, default_value = "none", value_parser = sim_host::DriveModel::parse_arg)]
    pub drive: sim_host::DriveModel,
    /// Write every step to this trajectory CSV (for `sim-host render --trajectory`). Default
    /// none: eval writes no file unless asked.
    #[arg(long, value_name = "CSV")]
    pub trajectory: Option<PathBuf>,
    /// Record the run to this MCAP file with ROS 2's message encoding (Foxglove, PlotJuggler,
    /// `ros2 bag`): each period's /tf, /goal_pose, /odom, /scan and /obstacles as `sim-host
    /// ros2-robot` publishes them, and the command on /cmd_vel. Default none.
    #[arg(long, value_name = "FILE")]
    pub mcap: Option<PathBuf>,
    /// Print the figures as one JSON object (`EvalReport`'s fields; rates as shares in 0..=1,
    /// null for a per-goal figure without goals) instead of the text line.
    #[arg(long)]
    pub json: bool,
    /// Run the int8 model as the robot does over the CAN bus: observations go through the bus
    /// frames (mm ranges, odometry, goal) into firmware-demo's controller, its wheel command
    /// (0.25 mrad/s) drives the world. What `sim-host robot --clock lock-step` should reproduce.
    #[arg(long, conflicts_with = "float")]
    pub bus_codec: bool,
}

/// `plot`.
#[derive(clap::Args, Debug)]
pub struct PlotArgs {
    /// Run directories.
    #[arg(required = true)]
    pub runs: Vec<PathBuf>,
    /// PNG to write.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Moving-average window, episodes.
    #[arg(long, default_value_t = 20)]
    pub window: usize,
}

/// `bench`.
#[derive(clap::Args, Debug)]
pub struct BenchArgs {
    /// Algorithm whose update is timed.
    #[arg(long, value_enum, default_value_t = trainer_host::config::Algo::PerD2mqn)]
    pub algo: trainer_host::config::Algo,
    /// Updates per repeat.
    #[arg(long, default_value_t = 2000)]
    pub updates: u32,
    /// Repeats (the median is reported).
    #[arg(long, default_value_t = 5)]
    pub repeats: u32,
    /// libtorch threads.
    #[arg(long, default_value_t = 1)]
    pub threads: u32,
    /// Random transitions in the replay buffer.
    #[arg(long, default_value_t = 50_000)]
    pub fill: usize,
}

/// Parses the command line and runs it; errors are printed on one line.
pub fn run() -> ExitCode {
    let matches = Cli::command().get_matches();
    let cli = match Cli::from_arg_matches(&matches) {
        Ok(cli) => cli,
        Err(e) => e.exit(),
    };
    let sub = matches.subcommand().map(|(_, m)| m.clone());
    match dispatch(cli, sub) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // Each cause once: a cause whose text the message already holds is left out.
            let mut message = String::new();
            for cause in e.chain().map(|c| c.to_string()) {
                if !message.contains(&cause) {
                    if !message.is_empty() {
                        message.push_str(": ");
                    }
                    message.push_str(&cause);
                }
            }
            eprintln!("error: {}", trainer_host::config::one_line(&message));
            ExitCode::FAILURE
        }
    }
}

/// Runs the parsed subcommand; `sub` is its matches, which tell the flags given from defaults.
fn dispatch(cli: Cli, sub: Option<clap::ArgMatches>) -> anyhow::Result<()> {
    match cli.command {
        Command::Train(args) => train(&args, &sub.expect("train has matches")),
        Command::Imitate(args) => imitate(&args, &sub.expect("imitate has matches")),
        Command::Export(args) => export(&args),
        Command::Eval(args) => eval(args),
        Command::Plot(args) => {
            trainer_host::plot::plot(&args.runs, &args.output, args.window)?;
            println!("plot: {}", args.output.display());
            Ok(())
        }
        Command::Bench(args) => {
            bench(&args);
            Ok(())
        }
        Command::Compare(args) => compare(*args, &sub.expect("compare has matches")),
        Command::CompareTask(args) => {
            println!(
                "{}",
                trainer_host::compare::slurm::run_task(&args.plan, args.index)?
            );
            Ok(())
        }
    }
}

/// `--config`'s file, or the defaults without one.
fn config_file(config: Option<&PathBuf>) -> anyhow::Result<TrainConfig> {
    match config {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
            Ok(TrainConfig::from_toml_str(
                &text,
                &path.display().to_string(),
            )?)
        }
        None => Ok(TrainConfig::default()),
    }
}

/// `train`: the configuration resolved (the run's own on --resume, else --config's and the
/// flags), the run trained, its timing written when asked.
fn train(args: &TrainArgs, matches: &clap::ArgMatches) -> anyhow::Result<()> {
    let base = if args.resume {
        read_config(&args.out)?
    } else {
        config_file(args.config.as_ref())?
    };
    // The run folder decides what may resume (trainer_host::run's rules).
    let config = TrainConfig::merge_cli(&base, &args.train, matches)?;
    let options = TrainOptions {
        out: args.out.clone(),
        mode: match (args.resume, args.resume_if_any) {
            (true, _) => OpenMode::Resume,
            (false, true) => OpenMode::CreateOrResume,
            (false, false) => OpenMode::Create,
        },
        init_from: args.init_from.clone(),
        progress: if args.quiet {
            ProgressMode::Quiet
        } else {
            ProgressMode::Auto
        },
    };
    let summary = trainer_host::train::train(&config, &options)?;
    if let Some(path) = &args.timing {
        write_timing(path, &config, &summary.timing)?;
    }
    println!(
        "train: {} episodes ({} new), {} steps, {:.1} s; run in {}",
        summary.episodes,
        summary.new_episodes,
        summary.total_steps,
        summary.wall_s,
        args.out.display()
    );
    Ok(())
}

/// `train --timing`'s JSON: the split of the call's time, with the run's configuration and the
/// machine it ran on.
fn write_timing(
    path: &std::path::Path,
    config: &TrainConfig,
    timing: &trainer_host::timing::StepTiming,
) -> anyhow::Result<()> {
    let mut json = timing.to_json();
    json["config"] = serde_json::json!({
        "scenario": config.scenario,
        "algo": config.algo.name(),
        "episodes": config.episodes,
        "seed": config.seed,
        "threads": config.threads,
        "state": config.state.name(),
    });
    json["machine"] = serde_json::json!(trainer_host::machine::MachineRecord::current(0).kind());
    std::fs::write(path, serde_json::to_string_pretty(&json)? + "\n")
        .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    Ok(())
}

/// `imitate`: the configuration resolved (--config's and the flags), the teacher built, the
/// rounds run.
fn imitate(args: &ImitateArgs, matches: &clap::ArgMatches) -> anyhow::Result<()> {
    let base = config_file(args.config.as_ref())?;
    let config = TrainConfig::merge_cli(&base, &args.train, matches)?;
    let teacher = match args.teacher {
        TeacherName::Oracle => sim_host::baseline::Controller::Oracle {
            margin: args.teacher_margin,
            position_error: 0.0,
            futures: sim_host::baseline::Futures::Extrapolated,
            spread: args.teacher_spread,
        },
        TeacherName::Reactive => sim_host::baseline::Controller::Reactive {
            margin: args.teacher_margin,
        },
    };
    let rounds = trainer_host::imitate::imitate(
        &config,
        &trainer_host::imitate::ImitateOptions {
            out: args.out.clone(),
            teacher,
            rounds: args.rounds,
            round_episodes: args.round_episodes,
            epochs: args.epochs,
            margin: args.margin,
            critical_weight: args.critical_weight,
            rescue: args.rescue,
            berth: args.teacher_berth,
            berth_around: args.berth_around,
            worlds: args.worlds.clone(),
            scans: args.scans.clone(),
            learned_teacher: args.learned_teacher.as_ref().map(|model| {
                trainer_host::imitate::LearnedTeacher {
                    model: model.clone(),
                    worlds: args.learned_teacher_worlds.clone(),
                    gap: args.learned_teacher_gap,
                }
            }),
            progress: !args.quiet,
        },
    )?;
    let last = rounds.last().expect("at least one round");
    println!(
        "imitate: {} rounds, {} states; last round agreement {:.1}%; run in {} \
         (export it, or train --resume to fine-tune)",
        rounds.len(),
        last.states,
        100.0 * last.agreement,
        args.out.display()
    );
    Ok(())
}

/// `export`: the model written, with a warning when it is over the Cortex-M7's flash budget.
fn export(args: &ExportArgs) -> anyhow::Result<()> {
    let s = trainer_host::export::export(&args.run, &args.output, args.calibration_episodes)?;
    println!(
        "export: {} ({} bytes, policy-core format v{}, {} state, {} calibration states) \
         and {}",
        s.model.display(),
        s.model_bytes,
        policy_core::model::format_version(s.layout),
        s.layout,
        s.calibration_states,
        s.safetensors.display()
    );
    let budget = policy_core::model::M7Budget::of(s.layout).flash;
    if s.model_bytes > budget {
        eprintln!(
            "warning: {} is {} bytes, over the Cortex-M7's {budget}-byte budget for a \
             model on the {} state (its provenance holds the scenario name: a shorter \
             one saves bytes)",
            s.model.display(),
            s.model_bytes,
            s.layout.name(),
        );
    }
    Ok(())
}

/// `eval`: the figures printed as text (and where the trajectories went) or as JSON.
fn eval(args: EvalArgs) -> anyhow::Result<()> {
    let report = trainer_host::eval::eval(&trainer_host::eval::EvalOptions {
        model: args.model,
        scenario: args.scenario,
        episodes: args.episodes,
        float: args.float,
        seed: args.seed,
        max_steps: args.max_steps,
        scan: args.scan,
        drive: args.drive,
        trajectory: args.trajectory.clone(),
        mcap: args.mcap.clone(),
        bus_codec: args.bus_codec,
    })?;
    if args.json {
        println!("{}", serde_json::to_string(&report)?);
    } else {
        println!("{report}");
        if let Some(t) = args.trajectory {
            println!("trajectories: {}", t.display());
        }
        if let Some(m) = args.mcap {
            println!("recording: {}", m.display());
        }
    }
    Ok(())
}

/// `bench`: the update timed and its figures printed.
fn bench(args: &BenchArgs) {
    let r = trainer_host::bench::bench(
        args.algo,
        args.threads,
        args.updates,
        args.repeats,
        args.fill,
    );
    println!(
        "bench: algo {} batch {} threads {} updates {}x{}: {:.1} us/update (median), {:.1} \
         us/update (best), {:.1} cpu us/update",
        r.algo,
        r.batch_size,
        r.threads,
        args.repeats,
        r.updates,
        r.us_per_update,
        r.best_us_per_update,
        r.cpu_us_per_update
    );
}

/// `compare`: the matrix run (or planned, with --dry-run) and its summary printed.
fn compare(
    args: trainer_host::compare::CompareArgs,
    matches: &clap::ArgMatches,
) -> anyhow::Result<()> {
    let args = args.resolve_base(matches)?;
    let command = std::env::args().collect::<Vec<_>>().join(" ");
    let s = trainer_host::compare::compare(&args, &command)?;
    if args.dry_run {
        println!(
            "compare: dry run, nothing started ({} of {} runs finished)",
            s.finished, s.total
        );
        return Ok(());
    }
    println!(
        "compare: {}/{} runs finished ({} by this call) in {:.0} s; {}",
        s.finished,
        s.total,
        s.done_now,
        s.wall_s,
        s.report.display()
    );
    Ok(())
}
