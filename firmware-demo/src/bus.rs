//! The control loop over any CAN controller that implements `embedded-can`'s non-blocking
//! traits (SocketCAN on the host, a bxCAN/FDCAN driver on the Cortex-M7).
//!
//! [`spin_once`] is one turn of the loop: take one frame if there is one, feed the controller,
//! run its safety timer, send what it answers. A driver whose `receive` blocks for a short while
//! before `WouldBlock` (SocketCAN with a read timeout) makes the loop sleep without adding
//! latency; on a microcontroller, call it from the CAN interrupt and a timer.

use embedded_can::{Frame as _, Id};
use policy_core::can::Frame;

use crate::controller::{Controller, Policy, Reply, RxId};

/// How many times a frame is offered to a full transmit queue before it is dropped.
pub const TRANSMIT_TRIES: u32 = 64;

/// A monotonic clock in microseconds.
pub trait Clock {
    /// Microseconds since any fixed origin.
    fn now_us(&mut self) -> u64;
}

/// Sees every frame that crosses the bus, for logs (candump) and telemetry. All methods do
/// nothing by default.
pub trait BusObserver<F> {
    /// A frame was received at `now_us`.
    fn received(&mut self, _now_us: u64, _frame: &F) {}
    /// A frame was sent at `now_us`.
    fn sent(&mut self, _now_us: u64, _frame: &F) {}
    /// The controller answered with `reply` at `now_us` (before its frames are sent).
    fn replied(&mut self, _now_us: u64, _reply: &Reply) {}
}

/// An observer that sees nothing.
pub struct NoObserver;

impl<F> BusObserver<F> for NoObserver {}

/// What one turn of the loop did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Turn {
    /// A frame was received.
    pub received: bool,
    /// The controller answered (a command and its status frames were offered to the bus).
    pub replied: bool,
    /// Frames dropped because the transmit queue stayed full.
    pub transmit_dropped: u32,
}

/// One turn of the control loop. Errors of the controller's `receive`/`transmit` other than
/// `WouldBlock` are returned (the frames of a reply still go out after a receive error).
pub fn spin_once<C, P, K, O>(
    can: &mut C,
    controller: &mut Controller<P>,
    clock: &mut K,
    observer: &mut O,
) -> Result<Turn, C::Error>
where
    C: embedded_can::nb::Can,
    P: Policy,
    K: Clock,
    O: BusObserver<C::Frame>,
{
    let mut turn = Turn::default();
    let received = match can.receive() {
        Ok(frame) => Some(frame),
        Err(nb::Error::WouldBlock) => None,
        Err(nb::Error::Other(e)) => return Err(e),
    };
    let now = clock.now_us();
    let mut replies: [Option<Reply>; 2] = [None, None];
    if let Some(frame) = received {
        turn.received = true;
        observer.received(now, &frame);
        let id = match frame.id() {
            Id::Standard(id) => RxId::Standard(id.as_raw()),
            Id::Extended(id) => RxId::Extended(id.as_raw()),
        };
        replies[0] = controller.on_frame(id, frame.data(), frame.is_remote_frame(), now);
    }
    replies[1] = controller.poll(now);
    for reply in replies.into_iter().flatten() {
        turn.replied = true;
        observer.replied(now, &reply);
        for frame in reply.frames() {
            if !send(can, &frame, clock, observer)? {
                turn.transmit_dropped += 1;
            }
        }
    }
    Ok(turn)
}

/// Sends one bus frame; `Ok(false)` when the queue stayed full for [`TRANSMIT_TRIES`] tries.
fn send<C, K, O>(
    can: &mut C,
    frame: &Frame,
    clock: &mut K,
    observer: &mut O,
) -> Result<bool, C::Error>
where
    C: embedded_can::nb::Can,
    K: Clock,
    O: BusObserver<C::Frame>,
{
    let Some(id) = embedded_can::StandardId::new(frame.id()) else {
        return Ok(false);
    };
    let Some(out) = C::Frame::new(id, &frame.encode()) else {
        return Ok(false);
    };
    for _ in 0..TRANSMIT_TRIES {
        match can.transmit(&out) {
            Ok(_) => {
                observer.sent(clock.now_us(), &out);
                return Ok(true);
            }
            Err(nb::Error::WouldBlock) => continue,
            Err(nb::Error::Other(e)) => return Err(e),
        }
    }
    Ok(false)
}

#[cfg(all(test, feature = "std"))]
mod tests {
    use super::*;
    use crate::controller::ControllerConfig;
    use crate::memcan::{BusFrame, MemoryCan};
    use policy_core::Model;
    use policy_core::can::{Goal, LidarSegment, Odometry, WheelCommandFrame};

    /// The in-memory bus of these tests: room for a whole scan in, a turn's replies out.
    type TestCan = MemoryCan<16, 8>;

    /// Every frame sent so far, oldest first (emptying the transmit queue).
    fn sent(can: &mut TestCan) -> Vec<BusFrame> {
        core::iter::from_fn(|| can.tx.pop_front()).collect()
    }

    struct StepClock(u64);

    impl Clock for StepClock {
        fn now_us(&mut self) -> u64 {
            self.0 += 10;
            self.0
        }
    }

    fn push(can: &mut TestCan, frame: Frame) {
        let bus_frame = BusFrame::from_raw(frame.id().into(), false, false, &frame.encode());
        can.rx.push_back(bus_frame.unwrap()).unwrap();
    }

    #[test]
    fn a_scan_in_gives_command_status_and_faults_out() {
        let bytes = crate::demo::demo_model_bytes().unwrap();
        let mut ctrl = Controller::new(
            Model::from_bytes(&bytes).unwrap(),
            ControllerConfig::default(),
            0,
        );
        let mut can = TestCan::default();
        let mut clock = StepClock(0);
        push(&mut can, Frame::Goal(Goal::from_xy(1.0, 0.0, 0).unwrap()));
        push(
            &mut can,
            Frame::Odometry(Odometry::from_pose(policy_core::Pose::default(), 3).unwrap()),
        );
        for s in LidarSegment::split_scan(3, &[2.0; policy_core::N_RAYS]) {
            push(&mut can, Frame::LidarSegment(s));
        }
        let mut turns = Vec::new();
        loop {
            let turn = spin_once(&mut can, &mut ctrl, &mut clock, &mut NoObserver).unwrap();
            if !turn.received {
                break;
            }
            turns.push(turn);
        }
        assert_eq!(turns.len(), 10);
        assert_eq!(turns.iter().filter(|t| t.replied).count(), 1);
        assert!(turns[9].replied, "the answer follows the last segment");
        let tx = sent(&mut can);
        let ids: Vec<Id> = tx.iter().map(|f| f.id()).collect();
        let std_id = |i| Id::Standard(embedded_can::StandardId::new(i).unwrap());
        assert_eq!(ids, [std_id(0x080), std_id(0x081), std_id(0x082)]);
        let Ok(Frame::WheelCommand(WheelCommandFrame { action, seq, .. })) =
            Frame::decode(0x080, tx[0].data())
        else {
            panic!("not a wheel command");
        };
        assert_eq!((action, seq), (2, 3));
    }

    #[test]
    fn a_full_transmit_queue_is_retried_then_the_frame_dropped() {
        let bytes = crate::demo::demo_model_bytes().unwrap();
        let mut ctrl = Controller::new(
            Model::from_bytes(&bytes).unwrap(),
            ControllerConfig::default(),
            0,
        );
        let mut can = TestCan {
            busy: TRANSMIT_TRIES - 1,
            ..TestCan::default()
        };
        // No scan: the first turn after the timeout sends a safety stop.
        let mut clock = StepClock(ctrl.deadline_us());
        let turn = spin_once(&mut can, &mut ctrl, &mut clock, &mut NoObserver).unwrap();
        assert!(turn.replied && !turn.received);
        assert_eq!(
            (turn.transmit_dropped, sent(&mut can).len()),
            (0, 3),
            "retried until accepted"
        );
        can.busy = 3 * TRANSMIT_TRIES;
        clock.0 += ctrl.period_us();
        let turn = spin_once(&mut can, &mut ctrl, &mut clock, &mut NoObserver).unwrap();
        assert_eq!((turn.transmit_dropped, sent(&mut can).len()), (3, 0));
        // Remote and extended frames are counted as malformed.
        let remote = BusFrame::from_raw(0x200, false, true, &[0; 8]).unwrap();
        let extended = BusFrame::from_raw(0x200, true, false, &[0; 8]).unwrap();
        can.rx.push_back(remote).unwrap();
        can.rx.push_back(extended).unwrap();
        spin_once(&mut can, &mut ctrl, &mut clock, &mut NoObserver).unwrap();
        spin_once(&mut can, &mut ctrl, &mut clock, &mut NoObserver).unwrap();
        assert_eq!(ctrl.counters().0.frames_malformed, 2);
    }
}
