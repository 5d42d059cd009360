//! The episode loop of the simulated robot driven from outside, whatever carries the messages:
//! `sim-host robot` over the CAN bus (`crate::robot`) and `sim-host ros2-robot` over DDS
//! (`crate::ros2_robot`) are each a [`Transport`] and a config around [`RobotLoopConfig`].
//!
//! Every control period the loop hands the observation to the transport ([`Transport::send`]),
//! then takes the command that answers it ([`Transport::answer`]) and steps the world with it.
//! Two clocks:
//! - [`RobotClock::LockStep`]: the next period starts as soon as the answer arrives (tests; the
//!   simulated time still advances by the control period a step). No answer within
//!   `command_timeout_s` is a stop for that period, counted as a missed command; `give_up_after`
//!   of them in a row end the run with the transport's [`Transport::lost`] error.
//! - [`RobotClock::RealTime`]: one period every control period of wall time (5 Hz, a demo); the
//!   last answer received before the period ends is applied, else a stop.
//!
//! Episode `e` of `--seed S` resets the world with [`eval_episode_seed`]`(S, e)`, the seed
//! `trainer-host eval --seed S` gives its episode `e`, through the rollout loop every caller uses
//! ([`run_episode_seeing_world`]), so a robot run and an evaluation of the same model are the same
//! episodes.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use policy_core::WheelCommand;

use crate::robot_report::{EpisodeReport, RobotReport, log_step};
use crate::rollout::{Command, Event, eval_episode_seed, run_episode_seeing_world};
use crate::trajectory::{TrajectoryError, TrajectoryWriter};
use crate::{DriveModel, Env, EnvParams, Observation, ScanModel, ScenarioError, load_scenario};

/// How the robot paces its control periods.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum RobotClock {
    /// One period every control period of wall time (5 Hz).
    RealTime,
    /// As fast as the controller answers.
    LockStep,
}

/// The settings every robot has, flattened into each one's (`sim-host robot`, `ros2-robot`).
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::Args))]
pub struct RobotLoopConfig {
    /// Builtin scenario (`sim_host::scenario::BUILTIN`) or path to a .toml scenario file.
    /// Default: static.
    #[cfg_attr(
        feature = "cli",
        arg(long, default_value = "static", help = crate::scenario::scenario_help())
    )]
    pub scenario: String,
    /// Run seed; episode e resets the world as `trainer-host eval --seed` does. Default 1
    /// (trainer-host eval's default).
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 1))]
    pub seed: u64,
    /// Episodes to run. Default 1.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 1))]
    pub episodes: u32,
    /// Steps per episode. Default 500: docs/SPEC.md section 4.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 500))]
    pub max_steps: u32,
    /// Pacing: real-time (5 Hz, a demo) or lock-step (as fast as the controller answers, tests).
    /// Default real-time.
    #[cfg_attr(feature = "cli", arg(long, value_enum, default_value_t = RobotClock::RealTime))]
    pub clock: RobotClock,
    /// Lock-step: longest wait for the command answering a scan (s) before the robot stops for
    /// that period. Default 2 s (a controller under emulation answers in well under 0.1 s).
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 2.0))]
    pub command_timeout_s: f32,
    /// Lock-step: give up (an error) after this many scans in a row without an answer, when no
    /// controller answers. Default 10.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 10))]
    pub give_up_after: u32,
    /// Trajectory CSV to write (`sim-host render --trajectory`, sim-host README), with the
    /// robot's whole config next to it (`NAME.config.toml`). Default: none.
    #[cfg_attr(feature = "cli", arg(long))]
    pub trajectory: Option<PathBuf>,
    /// JSON file for the run's figures (`sim_host::robot_report::BusFigures`: the episode
    /// figures under `trainer-host eval --json`'s names). Default: none (text on stdout only).
    #[cfg_attr(feature = "cli", arg(long, value_name = "JSON"))]
    pub report: Option<PathBuf>,
}

/// Why a robot's world could not be made.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RobotEnvError {
    /// The scenario could not be loaded.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// A sensor or drive option is out of range.
    #[error("{0}")]
    Params(String),
}

impl RobotLoopConfig {
    /// The robot's world: this run's scenario and step limit, sensed with `scan` and driven with
    /// `drive` (each robot's own options: their defaults differ).
    pub fn env(&self, scan: ScanModel, drive: DriveModel) -> Result<Env, RobotEnvError> {
        let scenario = load_scenario(&self.scenario)?;
        let params = EnvParams {
            max_steps: self.max_steps,
            scan,
            drive,
            ..EnvParams::default()
        };
        params.validate().map_err(RobotEnvError::Params)?;
        Ok(Env::new(scenario, params))
    }
}

/// What carries one period's messages between the robot and its controller.
pub trait Transport {
    /// Why the link failed.
    type Error: From<std::io::Error> + From<TrajectoryError> + From<toml::ser::Error>;

    /// Sends the period's observation of `env` (its goal frame's id is `goal_id`: bumped on
    /// every goal reached); what answers it is the next [`Transport::answer`]'s.
    fn send(&mut self, env: &Env, obs: &Observation, goal_id: u8) -> Result<(), Self::Error>;

    /// The next command answering the last observation sent, waiting until `deadline`; `None`
    /// when none came.
    fn answer(&mut self, env: &Env, deadline: Instant) -> Result<Option<Command>, Self::Error>;

    /// Safety stops the controller announced since the last call (0 where the link has none).
    fn take_safety_stops(&mut self) -> u32 {
        0
    }

    /// The error that ends a lock-step run after `scans` scans in a row without an answer.
    fn lost(&self, scans: u32) -> Self::Error;
}

/// Runs `config`'s episodes in `env` over `link`; prints goals, collisions and a line per
/// episode to `out`. `whole` is the robot's whole config, written beside a trajectory file.
pub fn run<T: Transport>(
    config: &RobotLoopConfig,
    whole: &impl serde::Serialize,
    env: &mut Env,
    link: &mut T,
    out: &mut impl Write,
) -> Result<RobotReport, T::Error> {
    let period = env.params().control_period;
    let mut report = RobotReport {
        control_period: period,
        completion_goals: env.scenario().completion_goals,
        ..RobotReport::default()
    };
    let mut trajectory = match &config.trajectory {
        Some(path) => Some(create_trajectory::<T>(path, whole)?),
        None => None,
    };
    let tick_period = Duration::from_secs_f32(period);
    let mut tick = Instant::now();
    let mut missed_in_a_row = 0u32;
    // Read when sending (the goal frame's id), bumped by the observer on a goal.
    let goal_id = std::cell::Cell::new(0u8);
    for episode in 0..config.episodes {
        let (mut missed_commands, mut safety_stops, mut goals) = (0u32, 0u32, 0u32);
        let controller = |env: &Env, obs: &Observation| -> Result<Command, T::Error> {
            link.send(env, obs, goal_id.get())?;
            let sent = Instant::now();
            let deadline = match config.clock {
                RobotClock::LockStep => sent + Duration::from_secs_f32(config.command_timeout_s),
                RobotClock::RealTime => {
                    tick += tick_period;
                    tick
                }
            };
            let answer = await_answer(link, env, config.clock, sent, deadline, &mut report)?;
            safety_stops += link.take_safety_stops();
            Ok(match answer {
                Some(command) => {
                    missed_in_a_row = 0;
                    command
                }
                None => {
                    missed_commands += 1;
                    missed_in_a_row += 1;
                    if config.clock == RobotClock::LockStep
                        && missed_in_a_row >= config.give_up_after
                    {
                        return Err(link.lost(missed_in_a_row));
                    }
                    Command::Wheels(WheelCommand::STOP)
                }
            })
        };
        let observer = |event: Event<'_>| -> Result<(), T::Error> {
            if let Some(w) = &mut trajectory {
                w.record(episode, event)?;
            }
            let Event::Step(step) = event else {
                return Ok(());
            };
            if log_step(out, episode, step, &mut goals)? {
                goal_id.set(goal_id.get().wrapping_add(1));
            }
            Ok(())
        };
        let stats = run_episode_seeing_world(
            env,
            episode,
            eval_episode_seed(config.seed, episode),
            controller,
            observer,
        )?;
        writeln!(
            out,
            "robot/episode: {episode} steps {} goals {} collision {} missed_commands {missed_commands} \
             safety_stops {safety_stops}",
            stats.steps, stats.goals, stats.collision
        )?;
        report.episodes.push(EpisodeReport {
            stats,
            missed_commands,
            safety_stops,
        });
    }
    if let Some(w) = trajectory {
        w.finish()?.flush()?;
    }
    Ok(report)
}

/// Opens the trajectory CSV at `path`, with `whole` (the robot's whole config) written next to
/// it: `bus.csv` -> `bus.config.toml`.
fn create_trajectory<T: Transport>(
    path: &Path,
    whole: &impl serde::Serialize,
) -> Result<TrajectoryWriter<BufWriter<File>>, T::Error> {
    std::fs::write(path.with_extension("config.toml"), toml::to_string(whole)?)?;
    Ok(TrajectoryWriter::create(path)?)
}

/// The command answering the observation sent at `sent`, waiting until `deadline`: the first
/// one in lock-step, the last one before the deadline in real time (`None` when none came).
/// The first answer's latency goes into `report`.
fn await_answer<T: Transport>(
    link: &mut T,
    env: &Env,
    clock: RobotClock,
    sent: Instant,
    deadline: Instant,
    report: &mut RobotReport,
) -> Result<Option<Command>, T::Error> {
    let mut answer = None;
    while let Some(command) = link.answer(env, deadline)? {
        if answer.is_none() {
            report.latency_us.push(sent.elapsed().as_micros() as u64);
        }
        answer = Some(command);
        if clock == RobotClock::LockStep {
            break;
        }
    }
    Ok(answer)
}
