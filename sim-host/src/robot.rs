//! `sim-host robot`: the simulated TurtleBot3 as the robot on a CAN bus, the one that
//! `firmware-demo`'s controller and the bus tests drive (frames in `tools/can/turtlebot3.dbc`,
//! codec `policy_core::can`).
//!
//! Every control period the robot publishes the [`period_frames`] of the current observation (goal,
//! odometry, the 8 LIDAR segments, raw ranges in mm, all tagged with the scan's sequence number);
//! then it takes the [`WheelCommandFrame`] that answers that scan and steps the world with it
//! ([`Command::Wheels`]). Two clocks:
//! - [`RobotClock::LockStep`]: the next period starts as soon as the answer arrives (tests; the
//!   simulated time still advances by the control period per step). No answer within
//!   `command_timeout_s` is a stop for that period, counted as a missed command.
//! - [`RobotClock::RealTime`]: one period every `control_period` of wall time (5 Hz, a demo); the
//!   last answer received before the period ends is applied, else a stop.
//!
//! Episode `e` of `--seed S` resets the world with [`eval_episode_seed`]`(S, e)`, the seed
//! `trainer-host eval --seed S` gives its episode `e`, through the same rollout loop
//! ([`run_episode`]), so a bus run and a non-bus evaluation of the same model are the same
//! episodes.

use std::cell::Cell;
use std::io::Write;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use embedded_can::{Frame as _, Id, StandardId};
use policy_core::WheelCommand;
use policy_core::can::{CanError, Frame, WheelCommandFrame, id};
use socketcan::{CanFilter, CanFrame, CanSocket, Socket, SocketOptions};

use crate::robot_frames::period_frames;
use crate::robot_report::log_step;
pub use crate::robot_report::{BusEpisode, BusFigures, EpisodeReport, Latency, RobotReport};
use crate::rollout::{Command, Event, eval_episode_seed, run_episode};
use crate::trajectory::{TrajectoryError, TrajectoryWriter};
use crate::{Env, EnvParams, ScenarioError, load_scenario};

/// Why a bus run stopped.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RobotError {
    /// The scenario could not be loaded.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// The socket (or the console) failed.
    #[error("{0}")]
    Io(#[from] std::io::Error),
    /// An observation could not be put in a frame (a value outside the bus's range).
    #[error("cannot encode a frame: {0}")]
    Encode(#[from] CanError),
    /// The trajectory file could not be written.
    #[error(transparent)]
    Trajectory(#[from] TrajectoryError),
    /// The config could not be written next to the trajectory.
    #[error("cannot write the config: {0}")]
    Config(#[from] toml::ser::Error),
    /// Lock-step: no controller answered.
    #[error("no answer to {scans} scans in a row: is a controller on {iface}?")]
    NoController {
        /// Scans without an answer.
        scans: u32,
        /// The interface.
        iface: String,
    },
}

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

/// Settings of `sim-host robot`.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::Args))]
pub struct RobotConfig {
    /// CAN interface. Default `vcan0` (the bus tests' virtual CAN).
    #[cfg_attr(feature = "cli", arg(long, default_value = "vcan0"))]
    pub iface: String,
    /// Builtin scenario (static, dynamic, complex, dynamic-robotis, crowd) or path to a .toml
    /// scenario file. Default: static.
    #[cfg_attr(feature = "cli", arg(long, default_value = "static"))]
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
    /// controller is on the bus. Default 10.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 10))]
    pub give_up_after: u32,
    /// Trajectory CSV to write (`sim-host render --trajectory`, sim-host README), with this
    /// config next to it (`NAME.config.toml`). Default: none.
    #[cfg_attr(feature = "cli", arg(long))]
    pub trajectory: Option<PathBuf>,
    /// JSON file for the run's figures ([`BusFigures`]; the fields `trainer-host eval --json`
    /// also has keep its names). Default: none (the figures go to stdout as text only).
    #[cfg_attr(feature = "cli", arg(long, value_name = "JSON"))]
    pub report: Option<PathBuf>,
}

/// The robot's end of the bus.
pub struct RobotBus {
    socket: CanSocket,
}

impl RobotBus {
    /// Opens `iface`, receiving only the controller's frames.
    pub fn open(iface: &str) -> std::io::Result<Self> {
        let socket = CanSocket::open(iface)?;
        let filters: Vec<CanFilter> = [
            id::WHEEL_COMMAND,
            id::CONTROLLER_STATUS,
            id::CONTROLLER_FAULTS,
        ]
        .iter()
        .map(|&i| CanFilter::new(u32::from(i), 0x7ff))
        .collect();
        socket.set_filters(&filters)?;
        Ok(Self { socket })
    }

    fn send(&mut self, frame: &Frame) -> std::io::Result<()> {
        let id = StandardId::new(frame.id()).expect("bus ids are 11-bit");
        let out = CanFrame::new(id, &frame.encode()).expect("8 bytes fit a classic frame");
        self.socket.write_frame_insist(&out)
    }

    /// Publishes the frames of `obs` as scan `seq`.
    fn publish(
        &mut self,
        obs: &crate::Observation,
        seq: u8,
        goal_id: u8,
    ) -> Result<(), RobotError> {
        for frame in period_frames(obs, seq, goal_id)? {
            self.send(&frame)?;
        }
        Ok(())
    }

    /// Waits until `deadline` for the command answering scan `seq`; counts safety stops seen.
    /// Frames that do not decode are ignored here (the controller's own tests cover them).
    fn answer(
        &mut self,
        seq: u8,
        deadline: Instant,
        safety_stops: &mut u32,
    ) -> std::io::Result<Option<WheelCommandFrame>> {
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Ok(None);
            }
            self.socket
                .set_read_timeout(left.max(Duration::from_micros(100)))?;
            let frame = match self.socket.read_frame() {
                Ok(f) => f,
                Err(e)
                    if e.kind() == std::io::ErrorKind::WouldBlock
                        || e.kind() == std::io::ErrorKind::TimedOut =>
                {
                    return Ok(None);
                }
                Err(e) => return Err(e),
            };
            let Id::Standard(sid) = frame.id() else {
                continue;
            };
            if let Ok(Frame::WheelCommand(c)) = Frame::decode(sid.as_raw(), frame.data()) {
                if c.timeout_stop {
                    *safety_stops += 1;
                } else if c.seq == seq {
                    return Ok(Some(c));
                }
            }
        }
    }
}

/// Runs the robot on the bus; prints goals and collisions as they happen.
pub fn run(config: &RobotConfig, out: &mut impl Write) -> Result<RobotReport, RobotError> {
    let scenario = load_scenario(&config.scenario)?;
    let params = EnvParams {
        max_steps: config.max_steps,
        ..EnvParams::default()
    };
    let period = Duration::from_secs_f32(params.control_period);
    let mut report = RobotReport {
        control_period: params.control_period,
        completion_goals: scenario.completion_goals,
        ..RobotReport::default()
    };
    let mut env = Env::new(scenario, params);
    let mut bus = RobotBus::open(&config.iface)?;
    let mut trajectory = match &config.trajectory {
        Some(path) => {
            // The whole config next to the results: `bus.csv` -> `bus.config.toml`.
            std::fs::write(path.with_extension("config.toml"), toml::to_string(config)?)?;
            Some(TrajectoryWriter::create(path)?)
        }
        None => None,
    };
    let mut seq: u8 = 0;
    // Read by the controller (the goal frame's id), bumped by the observer on a goal.
    let goal_id = Cell::new(0u8);
    let mut tick = Instant::now();
    let mut missed_in_a_row = 0u32;
    for episode in 0..config.episodes {
        let (mut missed_commands, mut safety_stops, mut goals) = (0u32, 0u32, 0u32);
        let controller = |obs: &crate::Observation| -> Result<Command, RobotError> {
            bus.publish(obs, seq, goal_id.get())?;
            let sent = Instant::now();
            let deadline = match config.clock {
                RobotClock::LockStep => sent + Duration::from_secs_f32(config.command_timeout_s),
                RobotClock::RealTime => {
                    tick += period;
                    tick
                }
            };
            let answer = bus.answer(seq, deadline, &mut safety_stops)?;
            seq = seq.wrapping_add(1);
            let command = match answer {
                Some(c) => {
                    report.latency_us.push(sent.elapsed().as_micros() as u64);
                    missed_in_a_row = 0;
                    c.wheels()
                }
                None => {
                    missed_commands += 1;
                    missed_in_a_row += 1;
                    if config.clock == RobotClock::LockStep
                        && missed_in_a_row >= config.give_up_after
                    {
                        return Err(RobotError::NoController {
                            scans: missed_in_a_row,
                            iface: config.iface.clone(),
                        });
                    }
                    WheelCommand::STOP
                }
            };
            if config.clock == RobotClock::RealTime {
                std::thread::sleep(deadline.saturating_duration_since(Instant::now()));
            }
            Ok(Command::Wheels(command))
        };
        let observer = |event: Event<'_>| -> Result<(), RobotError> {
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
        let stats = run_episode(
            &mut env,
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
