//! `sim-host robot`: the simulated TurtleBot3 as the robot on a CAN bus (issue 5; frames in
//! `tools/can/turtlebot3.dbc`, codec `policy_core::can`).
//!
//! Every control period the robot publishes the [`Goal`], the [`Odometry`] of the current pose and
//! the 8 [`LidarSegment`]s of the current scan (raw ranges, mm), all tagged with the scan's sequence
//! number; then it takes the [`WheelCommandFrame`] that answers that scan and steps the world with
//! it ([`Env::step_command`]). Two clocks:
//! - [`RobotClock::LockStep`]: the next period starts as soon as the answer arrives (tests; the
//!   simulated time still advances by the control period per step). No answer within
//!   `command_timeout_s` is a stop for that period, counted as a missed command.
//! - [`RobotClock::RealTime`]: one period every `control_period` of wall time (5 Hz, a demo); the
//!   last answer received before the period ends is applied, else a stop.
//!
//! Episode `e` of `--seed S` resets the world with the seed `trainer-host eval --seed S` gives its
//! episode `e` ([`eval_episode_seed`]), so a bus run and a non-bus evaluation of the same model
//! are the same episodes.

use std::io::Write;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use embedded_can::{Frame as _, Id, StandardId};
use policy_core::WheelCommand;
use policy_core::can::{Frame, Goal, LidarSegment, Odometry, WheelCommandFrame, id};
use socketcan::{CanFilter, CanFrame, CanSocket, Socket, SocketOptions};

use crate::{Env, EnvParams, load_scenario};

/// The seed `trainer-host eval` (`train::episode_seed(seed ^ EVAL_SEED, episode)`, SplitMix64)
/// uses for evaluation episode `episode` of run seed `seed`.
pub fn eval_episode_seed(seed: u64, episode: u32) -> u64 {
    const EVAL_SEED: u64 = 0xE7A1;
    let mut z = (seed ^ EVAL_SEED)
        .wrapping_mul(0x9E37_79B9_7F4A_7C15)
        .wrapping_add(u64::from(episode) + 1);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// How the robot paces its control periods.
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "kebab-case")]
pub enum RobotClock {
    /// One period every control period of wall time (5 Hz).
    RealTime,
    /// As fast as the controller answers.
    LockStep,
}

/// Settings of `sim-host robot`.
#[derive(Clone, Debug, clap::Args, serde::Serialize, serde::Deserialize)]
pub struct RobotConfig {
    /// CAN interface. Default `vcan0` (the bus tests' virtual CAN).
    #[arg(long, default_value = "vcan0")]
    pub iface: String,
    /// Builtin scenario (static, dynamic, complex) or path to a .toml scenario file. Default: static.
    #[arg(long, default_value = "static")]
    pub scenario: String,
    /// Run seed; episode e resets the world as `trainer-host eval --seed` does. Default 1
    /// (trainer-host eval's default).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Episodes to run. Default 1.
    #[arg(long, default_value_t = 1)]
    pub episodes: u32,
    /// Steps per episode. Default 500: SPEC section 4.
    #[arg(long, default_value_t = 500)]
    pub max_steps: u32,
    /// Pacing: real-time (5 Hz, a demo) or lock-step (as fast as the controller answers, tests).
    /// Default real-time.
    #[arg(long, value_enum, default_value_t = RobotClock::RealTime)]
    pub clock: RobotClock,
    /// Lock-step: longest wait for the command answering a scan (s) before the robot stops for
    /// that period. Default 2 s (a controller under emulation answers in well under 0.1 s).
    #[arg(long, default_value_t = 2.0)]
    pub command_timeout_s: f32,
    /// Lock-step: give up (an error) after this many scans in a row without an answer, when no
    /// controller is on the bus. Default 10.
    #[arg(long, default_value_t = 10)]
    pub give_up_after: u32,
    /// Trajectory CSV to write (`sim-host render --trajectory`, sim-host README), with this
    /// config next to it (`NAME.config.toml`). Default: none.
    #[arg(long)]
    pub trajectory: Option<PathBuf>,
}

/// Outcome of one episode on the bus.
#[derive(Clone, Debug, PartialEq)]
pub struct EpisodeReport {
    /// Episode index.
    pub episode: u32,
    /// Steps taken.
    pub steps: u32,
    /// Goals reached.
    pub goals: u32,
    /// Ended in a collision.
    pub collision: bool,
    /// Steps since the episode start or the previous goal, summed over goals reached.
    pub goal_steps: u64,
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

impl RobotReport {
    /// One line with the figures of `trainer-host eval` (success rate = share of episodes without
    /// a collision; goals per episode; steps and seconds per goal reached).
    pub fn summary(&self) -> String {
        let n = self.episodes.len().max(1) as f64;
        let collisions = self.episodes.iter().filter(|e| e.collision).count() as f64;
        let goals: u64 = self.episodes.iter().map(|e| u64::from(e.goals)).sum();
        let goal_steps: u64 = self.episodes.iter().map(|e| e.goal_steps).sum();
        let steps_per_goal = if goals > 0 {
            goal_steps as f64 / goals as f64
        } else {
            f64::NAN
        };
        let missed: u32 = self.episodes.iter().map(|e| e.missed_commands).sum();
        format!(
            "robot/bus: episodes {} success_rate {:.1}% goals/episode {:.2} steps/goal {:.1} s/goal {:.1} \
             missed_commands {missed}",
            self.episodes.len(),
            100.0 * (n - collisions) / n,
            goals as f64 / n,
            steps_per_goal,
            steps_per_goal * f64::from(self.control_period),
        )
    }

    /// Latency percentiles, one line (`None` without samples).
    pub fn latency_summary(&self) -> Option<String> {
        if self.latency_us.is_empty() {
            return None;
        }
        let mut v = self.latency_us.clone();
        v.sort_unstable();
        let q = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
        Some(format!(
            "robot/latency: samples {} min {} median {} p90 {} p99 {} max {} us (last segment sent -> wheel command received)",
            v.len(),
            v[0],
            q(0.5),
            q(0.9),
            q(0.99),
            v[v.len() - 1]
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

    /// Publishes goal, odometry and the scan of `obs` as scan `seq`.
    fn publish(&mut self, obs: &crate::Observation, seq: u8, goal_id: u8) -> anyhow::Result<()> {
        let goal = Goal::from_xy(obs.goal.0, obs.goal.1, goal_id)?;
        self.send(&Frame::Goal(goal))?;
        self.send(&Frame::Odometry(Odometry::from_pose(obs.pose, seq)?))?;
        for segment in LidarSegment::split_scan(seq, &obs.ranges) {
            self.send(&Frame::LidarSegment(segment))?;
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
pub fn run(config: &RobotConfig, out: &mut impl Write) -> anyhow::Result<RobotReport> {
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
            let mut w = std::io::BufWriter::new(std::fs::File::create(path)?);
            writeln!(w, "episode,step,x,y,yaw,goal_x,goal_y")?;
            Some(w)
        }
        None => None,
    };
    let mut seq: u8 = 0;
    let mut goal_id: u8 = 0;
    let mut tick = Instant::now();
    let mut missed_in_a_row = 0u32;
    for episode in 0..config.episodes {
        let mut obs = env.reset(eval_episode_seed(config.seed, episode));
        let mut ep = EpisodeReport {
            episode,
            steps: 0,
            goals: 0,
            collision: false,
            goal_steps: 0,
            missed_commands: 0,
            safety_stops: 0,
        };
        let mut since_goal = 0u64;
        loop {
            if let Some(w) = &mut trajectory {
                writeln!(
                    w,
                    "{episode},{},{:.4},{:.4},{:.4},{:.3},{:.3}",
                    ep.steps, obs.pose.x, obs.pose.y, obs.pose.yaw, obs.goal.0, obs.goal.1
                )?;
            }
            bus.publish(&obs, seq, goal_id)?;
            let sent = Instant::now();
            let deadline = match config.clock {
                RobotClock::LockStep => sent + Duration::from_secs_f32(config.command_timeout_s),
                RobotClock::RealTime => {
                    tick += period;
                    tick
                }
            };
            let answer = bus.answer(seq, deadline, &mut ep.safety_stops)?;
            let command = match answer {
                Some(c) => {
                    report.latency_us.push(sent.elapsed().as_micros() as u64);
                    c.wheels()
                }
                None => {
                    ep.missed_commands += 1;
                    missed_in_a_row += 1;
                    if config.clock == RobotClock::LockStep
                        && missed_in_a_row >= config.give_up_after
                    {
                        anyhow::bail!(
                            "no answer to {missed_in_a_row} scans in a row: is a controller on {}?",
                            config.iface
                        );
                    }
                    WheelCommand::STOP
                }
            };
            if answer.is_some() {
                missed_in_a_row = 0;
            }
            if config.clock == RobotClock::RealTime {
                std::thread::sleep(deadline.saturating_duration_since(Instant::now()));
            }
            let step = env.step_command(command);
            seq = seq.wrapping_add(1);
            ep.steps += 1;
            since_goal += 1;
            if step.info.goal_reached {
                ep.goals += 1;
                ep.goal_steps += since_goal;
                since_goal = 0;
                goal_id = goal_id.wrapping_add(1);
                writeln!(
                    out,
                    "robot/goal: episode {episode} step {} goal {} at ({:.2}, {:.2})",
                    ep.steps, ep.goals, step.info.pose.x, step.info.pose.y
                )?;
            }
            if step.terminated || step.truncated {
                ep.collision = step.info.collision;
                if ep.collision {
                    writeln!(
                        out,
                        "robot/collision: episode {episode} step {} at ({:.2}, {:.2})",
                        ep.steps, step.info.pose.x, step.info.pose.y
                    )?;
                }
                if let Some(w) = &mut trajectory {
                    let o = &step.obs;
                    writeln!(
                        w,
                        "{episode},{},{:.4},{:.4},{:.4},{:.3},{:.3}",
                        ep.steps, o.pose.x, o.pose.y, o.pose.yaw, o.goal.0, o.goal.1
                    )?;
                }
                break;
            }
            obs = step.obs;
        }
        writeln!(
            out,
            "robot/episode: {episode} steps {} goals {} collision {} missed_commands {} safety_stops {}",
            ep.steps, ep.goals, ep.collision, ep.missed_commands, ep.safety_stops
        )?;
        report.episodes.push(ep);
    }
    if let Some(w) = &mut trajectory {
        w.flush()?;
    }
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn episode(goals: u32, goal_steps: u64, collision: bool) -> EpisodeReport {
        EpisodeReport {
            episode: 0,
            steps: 500,
            goals,
            collision,
            goal_steps,
            missed_commands: 0,
            safety_stops: 0,
        }
    }

    #[test]
    fn summary_has_trainer_host_evals_figures() {
        let report = RobotReport {
            episodes: vec![episode(3, 150, false), episode(1, 70, true)],
            latency_us: vec![300, 100, 200],
            control_period: 0.2,
        };
        assert_eq!(
            report.summary(),
            "robot/bus: episodes 2 success_rate 50.0% goals/episode 2.00 steps/goal 55.0 s/goal 11.0 missed_commands 0"
        );
        assert_eq!(
            report.latency_summary().unwrap(),
            "robot/latency: samples 3 min 100 median 200 p90 300 p99 300 max 300 us (last segment sent -> wheel command received)"
        );
        assert_eq!(RobotReport::default().latency_summary(), None);
    }

    #[test]
    fn episode_seeds_are_trainer_host_evals() {
        // SplitMix64 of (seed ^ 0xE7A1) and the episode index, computed independently (Python).
        assert_eq!(eval_episode_seed(1, 0), 0xbb12_0e4d_133e_3d64);
        assert_eq!(eval_episode_seed(1, 1), 0xd4ae_ca32_0645_2851);
    }
}
