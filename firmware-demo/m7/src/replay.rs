//! Replays recorded bus frames through `firmware-demo`'s control loop: each received frame is put
//! on a [`MemoryCan`] at its recorded time and one turn of [`firmware_demo::spin_once`] runs, so
//! the [`Controller`] (scan assembly, safety stop, state, policy, wheel limits) sees the same
//! frames, in the same order, at the same times on the host and on the Cortex-M7.

use firmware_demo::bus::NoObserver;
use firmware_demo::{Clock, Controller, ControllerConfig, Policy, spin_once};

use crate::memcan::MemoryCan;
use crate::vectors::FrameRecord;

/// Frames one turn can send: one reply to the frame and one from the safety timer, 3 frames each.
pub const TX_PER_TURN: usize = 6;

/// The replay's clock: the time of the record being replayed.
struct RecordClock(u64);

impl Clock for RecordClock {
    fn now_us(&mut self) -> u64 {
        self.0
    }
}

/// What a replay did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ReplayStats {
    /// Frames received.
    pub received: u32,
    /// Turns in which the controller answered.
    pub replies: u32,
    /// Frames sent.
    pub sent: u32,
    /// Frames dropped at a full transmit queue (never, with [`TX_PER_TURN`] slots).
    pub transmit_dropped: u32,
}

/// Runs `policy` in a controller with the default [`ControllerConfig`] started at time 0, one
/// loop turn per received record; `on_sent` gets every frame the controller sends, in order, with
/// the time of the turn that sent it.
pub fn replay<P: Policy>(
    policy: P,
    rx: impl IntoIterator<Item = FrameRecord>,
    mut on_sent: impl FnMut(FrameRecord),
) -> ReplayStats {
    let mut controller = Controller::new(policy, ControllerConfig::default(), 0);
    let mut can = MemoryCan::<1, TX_PER_TURN>::default();
    let mut stats = ReplayStats::default();
    for record in rx {
        let mut clock = RecordClock(u64::from(record.t_us));
        if can.rx.push_back(record.frame).is_err() {
            continue; // the queue is emptied every turn: cannot happen
        }
        // `MemoryCan` never returns an error other than `WouldBlock`.
        let Ok(turn) = spin_once(&mut can, &mut controller, &mut clock, &mut NoObserver);
        stats.received += u32::from(turn.received);
        stats.replies += u32::from(turn.replied);
        stats.transmit_dropped += turn.transmit_dropped;
        while let Some(frame) = can.tx.pop_front() {
            stats.sent += 1;
            on_sent(FrameRecord {
                t_us: record.t_us,
                frame,
            });
        }
    }
    stats
}
