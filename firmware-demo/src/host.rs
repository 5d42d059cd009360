//! Host only (feature `std`): the control loop on Linux SocketCAN, a candump-format bus log and
//! the loop's run-until-stopped driver.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use embedded_can::{Frame as _, Id};
use socketcan::{CanFrame, CanSocket, Socket};

use crate::bus::{BusObserver, Clock, spin_once};
use crate::controller::{Controller, Policy, Reply};

/// Longest a receive waits before the loop runs its safety timer (SO_RCVTIMEO).
pub const RECEIVE_WAIT: Duration = Duration::from_millis(5);

/// `Instant`-based monotonic clock.
pub struct MonotonicClock(Instant);

impl Default for MonotonicClock {
    fn default() -> Self {
        Self(Instant::now())
    }
}

impl Clock for MonotonicClock {
    fn now_us(&mut self) -> u64 {
        self.0.elapsed().as_micros() as u64
    }
}

/// One line of a bus log in `candump -L` format: `(seconds.micros) iface ID#DATA`, the id as 3 hex
/// digits (8 for extended ids), `R` for remote frames. `canplayer` and `socketcan::dump` read it.
pub fn candump_line(unix_us: u128, iface: &str, frame: &impl embedded_can::Frame) -> String {
    use std::fmt::Write as _;
    let mut line = format!(
        "({}.{:06}) {iface} ",
        unix_us / 1_000_000,
        unix_us % 1_000_000
    );
    match frame.id() {
        Id::Standard(id) => write!(line, "{:03X}#", id.as_raw()),
        Id::Extended(id) => write!(line, "{:08X}#", id.as_raw()),
    }
    .ok();
    if frame.is_remote_frame() {
        line.push('R');
    } else {
        for b in frame.data() {
            write!(line, "{b:02X}").ok();
        }
    }
    line
}

/// Logs frames (optionally to a candump file) and replies (to stderr when verbose).
pub struct HostObserver {
    iface: String,
    candump: Option<BufWriter<File>>,
    verbose: bool,
    /// Replies seen so far.
    pub replies: u64,
    /// Microseconds from taking the frame that completed a scan off the socket to handing its
    /// wheel command to the socket, per command that answered a scan.
    pub processing_us: Vec<u32>,
    pending_since: Option<u64>,
}

impl HostObserver {
    /// An observer for interface `iface`, writing a candump log to `candump` if given.
    pub fn new(iface: &str, candump: Option<&Path>, verbose: bool) -> std::io::Result<Self> {
        let candump = match candump {
            Some(path) => Some(BufWriter::new(File::create(path)?)),
            None => None,
        };
        Ok(Self {
            iface: iface.to_owned(),
            candump,
            verbose,
            replies: 0,
            processing_us: Vec::new(),
            pending_since: None,
        })
    }

    fn log(&mut self, frame: &CanFrame) {
        if let Some(out) = &mut self.candump {
            let unix_us = SystemTime::now()
                .duration_since(UNIX_EPOCH)
                .unwrap_or_default()
                .as_micros();
            // A log that cannot be written must not stop the robot: drop the log instead.
            if writeln!(out, "{}", candump_line(unix_us, &self.iface, frame)).is_err() {
                eprintln!("firmware-demo: candump log write failed; log stopped");
                self.candump = None;
            }
        }
    }

    /// Median, 99th percentile and largest of [`Self::processing_us`].
    pub fn processing_summary(&self) -> Option<(u32, u32, u32)> {
        let mut v = self.processing_us.clone();
        v.sort_unstable();
        let last = *v.last()?;
        let q = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
        Some((q(0.5), q(0.99), last))
    }

    /// Flushes the candump log.
    pub fn flush(&mut self) {
        if let Some(out) = &mut self.candump {
            out.flush().ok();
        }
    }
}

impl BusObserver<CanFrame> for HostObserver {
    fn received(&mut self, _now_us: u64, frame: &CanFrame) {
        self.log(frame);
    }
    fn sent(&mut self, now_us: u64, frame: &CanFrame) {
        if let Some(since) = self.pending_since.take() {
            self.processing_us
                .push(now_us.saturating_sub(since).min(u64::from(u32::MAX)) as u32);
        }
        self.log(frame);
    }
    fn replied(&mut self, now_us: u64, reply: &Reply) {
        self.replies += 1;
        let c = &reply.command;
        if !c.timeout_stop {
            self.pending_since = Some(now_us);
        }
        if c.timeout_stop {
            eprintln!(
                "[{:>10.3}] safety stop: no complete scan for the timeout",
                now_us as f64 * 1e-6
            );
        } else if self.verbose {
            let w = c.wheels();
            eprintln!(
                "[{:>10.3}] scan {:>3} action {:>3} wheels {:+.4} {:+.4} rad/s mode {:?}",
                now_us as f64 * 1e-6,
                c.seq,
                c.action,
                w.left,
                w.right,
                reply.status.mode
            );
        }
    }
}

/// Opens `iface` for the loop: blocking reads with [`RECEIVE_WAIT`] timeout.
pub fn open(iface: &str) -> std::io::Result<CanSocket> {
    let socket = CanSocket::open(iface)?;
    socket.set_read_timeout(RECEIVE_WAIT)?;
    Ok(socket)
}

/// Runs the loop until `stop` is set, then sends one last stop command. Returns the controller
/// for its counters.
pub fn run<P: Policy>(
    socket: &mut CanSocket,
    mut controller: Controller<P>,
    clock: &mut MonotonicClock,
    observer: &mut HostObserver,
    stop: &AtomicBool,
) -> Result<Controller<P>, socketcan::Error> {
    while !stop.load(Ordering::Relaxed) {
        let turn = spin_once(socket, &mut controller, clock, observer);
        match turn {
            Ok(turn) if turn.transmit_dropped > 0 => {
                eprintln!(
                    "firmware-demo: transmit queue full, {} frames dropped",
                    turn.transmit_dropped
                );
            }
            Ok(_) => {}
            // A bus error frame (only delivered when error frames are enabled) is not fatal.
            Err(socketcan::Error::Can(e)) => eprintln!("firmware-demo: bus error: {e}"),
            Err(e) => return Err(e),
        }
    }
    let now = clock.now_us();
    let reply = controller.shutdown_stop();
    observer.replied(now, &reply);
    for frame in reply.frames() {
        if let Some(id) = embedded_can::StandardId::new(frame.id())
            && let Some(out) = CanFrame::new(id, &frame.encode())
        {
            embedded_can::blocking::Can::transmit(socket, &out)?;
            observer.sent(clock.now_us(), &out);
        }
    }
    observer.flush();
    Ok(controller)
}

#[cfg(test)]
mod tests {
    use super::*;
    use socketcan::{CanDataFrame, CanRemoteFrame, ExtendedId, StandardId};

    #[test]
    fn candump_lines_match_can_utils_format() {
        let f = CanDataFrame::new(StandardId::new(0x80).unwrap(), &[0x05, 0x47, 0xff]).unwrap();
        assert_eq!(
            candump_line(1_700_000_000_000_042, "vcan0", &f),
            "(1700000000.000042) vcan0 080#0547FF"
        );
        let f = CanDataFrame::new(ExtendedId::new(0x1234567).unwrap(), &[]).unwrap();
        assert_eq!(candump_line(5, "can1", &f), "(0.000005) can1 01234567#");
        let f = CanRemoteFrame::new_remote(StandardId::new(0x7ff).unwrap(), 0).unwrap();
        assert_eq!(
            candump_line(1_000_000, "vcan0", &f),
            "(1.000000) vcan0 7FF#R"
        );
        // socketcan's own candump parser reads our lines back.
        let line = candump_line(
            1_000_000,
            "vcan0",
            &CanDataFrame::new(StandardId::new(0x200).unwrap(), &[1, 2]).unwrap(),
        );
        let mut reader = socketcan::dump::Reader::from_reader(line.as_bytes());
        let rec = reader.next_record().unwrap().unwrap();
        assert_eq!(rec.device, "vcan0");
        assert_eq!(rec.to_string(), line);
    }
}
