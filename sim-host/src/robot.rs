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
use crate::rollout::{Command, EpisodeStats, Event, RolloutStats, eval_episode_seed, run_episode};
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

/// Outcome of one episode on the bus.
#[derive(Clone, Debug, PartialEq)]
pub struct EpisodeReport {
    /// Steps, goals, collision, as any rollout counts them.
    pub stats: EpisodeStats,
    /// Periods without an answer (stopped).
    pub missed_commands: u32,
    /// Safety stops the controller sent.
    pub safety_stops: u32,
}

/// Outcome of a bus run.
#[derive(Clone, Debug, Default)]
pub struct RobotReport {
    /// Per episode.
    pub episodes: Vec<EpisodeReport>,
    /// Microseconds from sending a scan's last segment to receiving its wheel command.
    pub latency_us: Vec<u64>,
    /// Control period (s).
    pub control_period: f32,
}

/// The figures of a bus run, as `sim-host robot --report FILE` writes them (JSON). The fields
/// that `trainer-host eval --json` also has keep its names and meanings: rates are shares in
/// 0..=1, a per-goal figure without goals is `null`.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BusFigures {
    /// The scenario, as given.
    pub scenario: String,
    /// Seed of the episodes (`trainer-host eval --seed`'s episodes).
    pub seed: u64,
    /// Episodes run.
    pub episodes: u32,
    /// Share of episodes without a collision.
    pub success_rate: f64,
    /// Goals per episode.
    pub goals_per_episode: f64,
    /// Mean steps per goal reached (none with no goal).
    pub steps_per_goal: Option<f64>,
    /// Mean simulated seconds per goal reached (none with no goal).
    pub seconds_per_goal: Option<f64>,
    /// Periods without an answer, over all episodes.
    pub missed_commands: u32,
    /// Safety stops the controller sent, over all episodes.
    pub safety_stops: u32,
    /// Each episode, in order.
    pub per_episode: Vec<BusEpisode>,
    /// Scan-to-command latency (none without an answered scan).
    pub latency_us: Option<Latency>,
}

/// One episode of [`BusFigures`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct BusEpisode {
    /// Steps run.
    pub steps: u32,
    /// Goals reached.
    pub goals: u32,
    /// Whether it ended in a collision.
    pub collision: bool,
    /// Periods without an answer (the robot stopped).
    pub missed_commands: u32,
    /// Safety stops the controller sent.
    pub safety_stops: u32,
}

/// Percentiles of the time from sending a scan's last segment to receiving its wheel command (us,
/// nearest rank).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Latency {
    /// Answered scans.
    pub samples: usize,
    /// Fastest answer.
    pub min: u64,
    /// Median.
    pub median: u64,
    /// 90th percentile.
    pub p90: u64,
    /// 99th percentile.
    pub p99: u64,
    /// Slowest answer.
    pub max: u64,
}

impl RobotReport {
    /// The run's figures (`config` names the scenario and seed).
    pub fn figures(&self, config: &RobotConfig) -> BusFigures {
        let stats: RolloutStats = self.episodes.iter().map(|e| &e.stats).collect();
        let steps_per_goal = Some(stats.steps_per_goal()).filter(|s| s.is_finite());
        BusFigures {
            scenario: config.scenario.clone(),
            seed: config.seed,
            episodes: self.episodes.len() as u32,
            success_rate: stats.success_rate(),
            goals_per_episode: stats.goals_per_episode(),
            steps_per_goal,
            seconds_per_goal: steps_per_goal.map(|s| s * f64::from(self.control_period)),
            missed_commands: self.episodes.iter().map(|e| e.missed_commands).sum(),
            safety_stops: self.episodes.iter().map(|e| e.safety_stops).sum(),
            per_episode: self
                .episodes
                .iter()
                .map(|e| BusEpisode {
                    steps: e.stats.steps,
                    goals: e.stats.goals,
                    collision: e.stats.collision,
                    missed_commands: e.missed_commands,
                    safety_stops: e.safety_stops,
                })
                .collect(),
            latency_us: self.latency(),
        }
    }

    /// The latency percentiles (`None` without samples).
    pub fn latency(&self) -> Option<Latency> {
        if self.latency_us.is_empty() {
            return None;
        }
        let mut v = self.latency_us.clone();
        v.sort_unstable();
        let q = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
        Some(Latency {
            samples: v.len(),
            min: v[0],
            median: q(0.5),
            p90: q(0.9),
            p99: q(0.99),
            max: v[v.len() - 1],
        })
    }
}

impl BusFigures {
    /// One line with the figures of `trainer-host eval` (success rate = share of episodes
    /// without a collision; goals per episode; steps and seconds per goal reached), for people.
    pub fn summary(&self) -> String {
        format!(
            "robot/bus: episodes {} success_rate {:.1}% goals/episode {:.2} steps/goal {:.1} \
             s/goal {:.1} missed_commands {}",
            self.episodes,
            100.0 * self.success_rate,
            self.goals_per_episode,
            self.steps_per_goal.unwrap_or(f64::NAN),
            self.seconds_per_goal.unwrap_or(f64::NAN),
            self.missed_commands,
        )
    }

    /// The latency percentiles, one line for people (`None` without samples).
    pub fn latency_summary(&self) -> Option<String> {
        let l = self.latency_us?;
        Some(format!(
            "robot/latency: samples {} min {} median {} p90 {} p99 {} max {} us (last segment sent \
             -> wheel command received)",
            l.samples, l.min, l.median, l.p90, l.p99, l.max
        ))
    }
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
            let (step_no, x, y) = (step.info.step, step.info.pose.x, step.info.pose.y);
            if step.info.goal_reached {
                goals += 1;
                goal_id.set(goal_id.get().wrapping_add(1));
                writeln!(
                    out,
                    "robot/goal: episode {episode} step {step_no} goal {goals} at ({x:.2}, {y:.2})"
                )?;
            }
            if step.info.collision {
                writeln!(
                    out,
                    "robot/collision: episode {episode} step {step_no} at ({x:.2}, {y:.2})"
                )?;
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

#[cfg(test)]
mod tests {
    use super::*;

    fn episode(goals: u32, goal_steps: u64, collision: bool) -> EpisodeReport {
        EpisodeReport {
            stats: EpisodeStats {
                steps: 500,
                goals,
                collision,
                goal_steps,
                ..EpisodeStats::default()
            },
            missed_commands: 0,
            safety_stops: 0,
        }
    }

    #[test]
    fn figures_are_trainer_host_evals_and_the_summary_shows_them() {
        let report = RobotReport {
            episodes: vec![episode(3, 150, false), episode(1, 70, true)],
            latency_us: vec![300, 100, 200],
            control_period: 0.2,
        };
        let config = RobotConfig {
            iface: "vcan0".into(),
            scenario: "static".into(),
            seed: 4,
            episodes: 2,
            max_steps: 500,
            clock: RobotClock::LockStep,
            command_timeout_s: 2.0,
            give_up_after: 10,
            trajectory: None,
            report: None,
        };
        let figures = report.figures(&config);
        assert_eq!((figures.scenario.as_str(), figures.seed), ("static", 4));
        assert_eq!(figures.episodes, 2);
        assert_eq!(figures.success_rate, 0.5);
        assert_eq!(figures.goals_per_episode, 2.0);
        // (150 + 70) steps / 4 goals; 0.2 s per step.
        assert_eq!(figures.steps_per_goal, Some(55.0));
        assert!((figures.seconds_per_goal.unwrap() - 11.0).abs() < 1e-6);
        assert_eq!(figures.per_episode[1].goals, 1);
        assert!(figures.per_episode[1].collision);
        let latency = figures.latency_us.unwrap();
        assert_eq!((latency.min, latency.median, latency.max), (100, 200, 300));
        assert_eq!(
            figures.summary(),
            "robot/bus: episodes 2 success_rate 50.0% goals/episode 2.00 steps/goal 55.0 s/goal 11.0 missed_commands 0"
        );
        assert_eq!(
            figures.latency_summary().unwrap(),
            "robot/latency: samples 3 min 100 median 200 p90 300 p99 300 max 300 us (last segment sent -> wheel command received)"
        );
        let json = serde_json::to_string(&figures).unwrap();
        assert_eq!(serde_json::from_str::<BusFigures>(&json).unwrap(), figures);
        assert!(json.contains("\"steps_per_goal\":55.0"), "{json}");
        let empty = RobotReport::default().figures(&config);
        assert_eq!((empty.steps_per_goal, empty.latency_us), (None, None));
    }
}
