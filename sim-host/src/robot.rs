//! `sim-host robot`: the simulated TurtleBot3 as the robot on a CAN bus, the one that
//! `firmware-demo`'s controller and the bus tests drive (frames in `tools/can/turtlebot3.dbc`,
//! codec `policy_core::can`).
//!
//! Every control period the robot publishes the [`period_frames`] of the current observation (goal,
//! odometry, the 8 LIDAR segments, the 24 ranges in mm, pooled on the LIDAR's side for a real
//! sensor's beams, all tagged with the scan's sequence number); then it takes the
//! [`WheelCommandFrame`] that answers that scan and steps the world with it
//! ([`Command::Wheels`]). Clocks, episodes and figures: [`crate::robot_loop`], whose
//! [`Transport`] this module's [`RobotBus`] is.

use std::io::Write;
use std::time::{Duration, Instant};

use embedded_can::{Frame as _, Id, StandardId};
use policy_core::can::{CanError, Frame, WheelCommandFrame, id};
use socketcan::{CanFilter, CanFrame, CanSocket, Socket, SocketOptions};

use crate::robot_frames::period_frames;
pub use crate::robot_loop::RobotClock;
use crate::robot_loop::{RobotEnvError, RobotLoopConfig, Transport};
pub use crate::robot_report::{BusEpisode, BusFigures, EpisodeReport, Latency, RobotReport};
use crate::rollout::Command;
use crate::sensor::{DriveModel, ScanModel};
use crate::trajectory::TrajectoryError;
use crate::{Env, Observation};

/// Why a bus run stopped.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RobotError {
    /// The world could not be made (the scenario, or a sensor or drive option).
    #[error(transparent)]
    Env(#[from] RobotEnvError),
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

/// Settings of `sim-host robot`.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::Args))]
pub struct RobotConfig {
    /// CAN interface. Default `vcan0` (the bus tests' virtual CAN).
    #[cfg_attr(feature = "cli", arg(long, default_value = "vcan0"))]
    pub iface: String,
    /// The LIDAR whose beams are pooled into the 24 ranges the bus carries: a preset (`paper`,
    /// `lds01`, `lds02`) or a TOML inline table (docs/SPEC.md section 22). Default: the
    /// scenario file's, else `paper` (the paper's 24 exact rays).
    #[cfg_attr(feature = "cli", arg(long, default_value = "paper", value_parser = ScanModel::parse_arg))]
    pub scan: ScanModel,
    /// Command latency, wheel noise, odometry drift (docs/SPEC.md section 22). Default: the
    /// scenario file's, else none.
    #[cfg_attr(feature = "cli", arg(long, default_value = "none", value_parser = DriveModel::parse_arg))]
    pub drive: DriveModel,
    /// Scenario, seed, episodes, clock, trajectory, report.
    #[cfg_attr(feature = "cli", command(flatten))]
    #[serde(flatten)]
    pub run: RobotLoopConfig,
}

/// The robot's end of the bus.
pub struct RobotBus {
    socket: CanSocket,
    iface: String,
    /// Sequence number of the next scan, and of the last one sent (what an answer must carry).
    next_seq: u8,
    sent_seq: u8,
    /// Safety stops seen since [`Transport::take_safety_stops`].
    safety_stops: u32,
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
        Ok(Self {
            socket,
            iface: iface.to_owned(),
            next_seq: 0,
            sent_seq: 0,
            safety_stops: 0,
        })
    }

    fn send_frame(&mut self, frame: &Frame) -> std::io::Result<()> {
        let id = StandardId::new(frame.id()).expect("bus ids are 11-bit");
        let out = CanFrame::new(id, &frame.encode()).expect("8 bytes fit a classic frame");
        self.socket.write_frame_insist(&out)
    }

    /// Waits until `deadline` for the command answering scan `seq`; counts safety stops seen.
    /// Frames that do not decode are ignored here (the controller's own tests cover them).
    fn wait_answer(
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

impl Transport for RobotBus {
    type Error = RobotError;

    fn send(&mut self, _: &Env, obs: &Observation, goal_id: u8) -> Result<(), RobotError> {
        // An answer must carry this scan's number: the previous one's stragglers do not match.
        self.sent_seq = self.next_seq;
        self.next_seq = self.next_seq.wrapping_add(1);
        for frame in period_frames(obs, self.sent_seq, goal_id)? {
            self.send_frame(&frame)?;
        }
        Ok(())
    }

    fn answer(&mut self, _: &Env, deadline: Instant) -> Result<Option<Command>, RobotError> {
        let (seq, mut stops) = (self.sent_seq, 0);
        let answer = self.wait_answer(seq, deadline, &mut stops)?;
        self.safety_stops += stops;
        Ok(answer.map(|c| Command::Wheels(c.wheels())))
    }

    fn take_safety_stops(&mut self) -> u32 {
        std::mem::take(&mut self.safety_stops)
    }

    fn lost(&self, scans: u32) -> RobotError {
        RobotError::NoController {
            scans,
            iface: self.iface.clone(),
        }
    }
}

/// Runs the robot on the bus; prints goals and collisions as they happen.
pub fn run(config: &RobotConfig, out: &mut impl Write) -> Result<RobotReport, RobotError> {
    let mut env = config.run.env(config.scan, config.drive)?;
    let mut bus = RobotBus::open(&config.iface)?;
    crate::robot_loop::run(&config.run, config, &mut env, &mut bus, out)
}
