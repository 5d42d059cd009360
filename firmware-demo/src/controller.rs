//! The controller: frames in, wheel commands out. Pure logic, no I/O, no allocation; time is
//! passed in as microseconds from any monotonic clock.
//!
//! - Each complete scan (see [`crate::assembler`]) whose odometry frame carries the same sequence
//!   number, with a goal known, becomes a state ([`policy_core::assemble_state`]), an action
//!   ([`Policy::act`]) and a wheel command saturated by [`RobotLimits`]. A complete scan without
//!   its pose or without a goal gets a stop (action [`ACTION_NONE`]).
//! - A policy trained on the state with motion ([`StateLayout::History`]) gets it from a
//!   [`StateHistory`] fed every such state in fixed memory: the range changes start over after a
//!   stop for a missing pose or goal, after the safety stop, after a scan lost in between (a gap
//!   in the sequence numbers), and when the pose jumps (an episode reset in the simulator). The
//!   state with the last commands ([`StateLayout::MotionCommands`]) also holds the actions sent
//!   since then. No frame changes: the bus carries the same scans.
//! - No complete scan for [`ControllerConfig::timeout_periods`] control periods: a zero-velocity
//!   command flagged `timeout_stop`, repeated every period until scans come back.
//! - Any malformed frame (wrong length, unknown id, extended or remote frame, reserved bits, value
//!   out of range) is dropped and counted. Nothing that arrives can panic the controller.
//!
//! Every command is followed by a [`ControllerStatus`] and a [`ControllerFaults`] frame.

use policy_core::can::{
    ACTION_NONE, ControllerFaults, ControllerStatus, Frame, Goal, Mode, Odometry, WheelCommandFrame,
};
use policy_core::{
    ActionTable, LidarLimits, Model, RobotLimits, StateHistory, StateLayout, WheelCommand,
    assemble_state,
};

use crate::assembler::{AssemblyFaults, Scan, ScanAssembler};

/// What the controller runs to pick an action.
pub trait Policy {
    /// The greedy action for `state` (of [`Self::layout`]'s length), `0..N_ACTIONS` (anything
    /// else is commanded as a stop).
    fn act(&self, state: &[f32]) -> usize;
    /// The state the policy takes.
    fn layout(&self) -> StateLayout;
    /// The action table the policy was trained with.
    fn actions(&self) -> ActionTable;
    /// Seconds between two actions.
    fn control_period_s(&self) -> f32;
}

impl Policy for Model<'_> {
    fn act(&self, state: &[f32]) -> usize {
        // A state of the other layout (never built here: see `Controller::on_scan`) is a stop.
        self.infer(state).map_or(usize::MAX, |i| i.action)
    }
    fn layout(&self) -> StateLayout {
        Model::layout(self)
    }
    fn actions(&self) -> ActionTable {
        *self.action_table()
    }
    fn control_period_s(&self) -> f32 {
        self.control_period()
    }
}

/// Settings of the controller.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControllerConfig {
    /// Wheel geometry and speed limit. Default [`RobotLimits::BURGER`] (docs/SPEC.md section 1).
    pub robot: RobotLimits,
    /// LIDAR range limits for the state's cleaning rule. Default [`LidarLimits::LDS01`].
    pub lidar: LidarLimits,
    /// Control periods without a complete scan before the safety stop. Default 3 (docs/SPEC.md
    /// sections 17, 20).
    pub timeout_periods: u32,
}

impl Default for ControllerConfig {
    fn default() -> Self {
        Self {
            robot: RobotLimits::BURGER,
            lidar: LidarLimits::LDS01,
            timeout_periods: 3,
        }
    }
}

/// The frames the controller sends in answer to one event, in sending order.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reply {
    /// The wheel command.
    pub command: WheelCommandFrame,
    /// The heartbeat.
    pub status: ControllerStatus,
    /// The fault counters.
    pub faults: ControllerFaults,
}

impl Reply {
    /// The three frames, command first.
    pub fn frames(&self) -> [Frame; 3] {
        [
            Frame::WheelCommand(self.command),
            Frame::ControllerStatus(self.status),
            Frame::ControllerFaults(self.faults),
        ]
    }
}

/// An 11-bit or 29-bit frame id as it came off the bus.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RxId {
    /// Standard (11-bit) id.
    Standard(u16),
    /// Extended (29-bit) id: never one of the bus's frames.
    Extended(u32),
}

/// The controller state machine.
#[derive(Clone, Debug)]
pub struct Controller<P> {
    policy: P,
    config: ControllerConfig,
    actions: ActionTable,
    period_us: u64,
    assembler: ScanAssembler,
    history: StateHistory,
    pose: Option<Odometry>,
    goal: Option<Goal>,
    last_complete_us: u64,
    next_stop_us: u64,
    timed_out: bool,
    last_seq: u8,
    mode: Mode,
    command_counter: u8,
    heartbeat_counter: u8,
    scans_used: u16,
    frames_malformed: u16,
    timeout_stops: u16,
}

impl<P: Policy> Controller<P> {
    /// A controller that starts waiting at `now_us`; the safety stop counts from then. The
    /// control period is the policy's (clamped to at least 1 ms).
    pub fn new(policy: P, config: ControllerConfig, now_us: u64) -> Self {
        let period = policy.control_period_s();
        let period_us = if period.is_finite() && period > 0.001 {
            (period * 1e6) as u64
        } else {
            1000
        };
        Self {
            actions: policy.actions(),
            history: StateHistory::new(policy.layout()),
            policy,
            config,
            period_us,
            assembler: ScanAssembler::new(),
            pose: None,
            goal: None,
            last_complete_us: now_us,
            next_stop_us: 0,
            timed_out: false,
            last_seq: 0,
            mode: Mode::Waiting,
            command_counter: 0,
            heartbeat_counter: 0,
            scans_used: 0,
            frames_malformed: 0,
            timeout_stops: 0,
        }
    }

    /// The control period in microseconds.
    pub fn period_us(&self) -> u64 {
        self.period_us
    }

    /// The current mode.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// The counters as they would be sent now.
    pub fn counters(&self) -> (ControllerStatus, ControllerFaults) {
        (self.status(), self.faults())
    }

    /// The latest time at which [`Self::poll`] must be called for the safety stop to be on time.
    pub fn deadline_us(&self) -> u64 {
        if self.timed_out {
            self.next_stop_us
        } else {
            self.last_complete_us.saturating_add(
                self.period_us
                    .saturating_mul(self.config.timeout_periods.into()),
            )
        }
    }

    /// Handles one received frame; `data` is its payload, `remote` whether it was a remote frame.
    pub fn on_frame(&mut self, id: RxId, data: &[u8], remote: bool, now_us: u64) -> Option<Reply> {
        let RxId::Standard(id) = id else {
            return self.malformed();
        };
        if remote {
            return self.malformed();
        }
        match Frame::decode(id, data) {
            Err(_) => self.malformed(),
            Ok(Frame::LidarSegment(segment)) => {
                let scan = self.assembler.push(&segment)?;
                Some(self.on_scan(&scan, now_us))
            }
            Ok(Frame::Odometry(odometry)) => {
                self.pose = Some(odometry);
                None
            }
            Ok(Frame::Goal(goal)) => {
                self.goal = Some(goal);
                None
            }
            // Another controller's frames: valid, not ours to act on.
            Ok(
                Frame::WheelCommand(_) | Frame::ControllerStatus(_) | Frame::ControllerFaults(_),
            ) => None,
        }
    }

    /// Runs the safety timer: returns a stop when no complete scan came for the timeout, then
    /// once every control period while none comes.
    pub fn poll(&mut self, now_us: u64) -> Option<Reply> {
        if now_us < self.deadline_us() {
            return None;
        }
        if !self.timed_out {
            self.timed_out = true;
            // The scan before the gap is stale: no range change against it.
            self.history.reset();
            self.timeout_stops = self.timeout_stops.wrapping_add(1);
        }
        self.next_stop_us = now_us.saturating_add(self.period_us);
        self.mode = Mode::TimeoutStop;
        let command = self.command(WheelCommand::STOP, ACTION_NONE, true, false);
        Some(self.reply(command))
    }

    /// A last stop before the controller shuts down (action [`ACTION_NONE`], mode waiting).
    pub fn shutdown_stop(&mut self) -> Reply {
        self.mode = Mode::Waiting;
        let command = self.command(WheelCommand::STOP, ACTION_NONE, false, false);
        self.reply(command)
    }

    fn malformed(&mut self) -> Option<Reply> {
        self.frames_malformed = self.frames_malformed.wrapping_add(1);
        None
    }

    fn on_scan(&mut self, scan: &Scan, now_us: u64) -> Reply {
        self.last_complete_us = now_us;
        self.timed_out = false;
        // A scan lost in between (incomplete, dropped): the change would span two periods, which
        // the policy never saw in training.
        if scan.seq != self.last_seq.wrapping_add(1) {
            self.history.reset();
        }
        self.last_seq = scan.seq;
        let pose = self.pose.filter(|p| p.seq == scan.seq);
        let (Some(pose), Some(goal)) = (pose, self.goal) else {
            self.history.reset();
            self.mode = Mode::Waiting;
            let command = self.command(WheelCommand::STOP, ACTION_NONE, false, false);
            return self.reply(command);
        };
        let pose = pose.pose();
        let state = assemble_state(&scan.ranges_m(), pose, goal.xy(), &self.config.lidar);
        let action = self.policy.act(self.history.push(&state, pose));
        let (wheels, action_code, saturated) = match self.actions.twist(action) {
            Some((v, w)) => {
                // The state with the last commands holds the one sent now (ignored by the others).
                self.history.record_command(action);
                let robot = &self.config.robot;
                let command = robot.wheels(v, w);
                let half = 0.5 * robot.wheel_separation;
                let peak = ((v - w * half) / robot.wheel_radius)
                    .abs()
                    .max(((v + w * half) / robot.wheel_radius).abs());
                (command, action as u8, peak > robot.max_wheel_speed)
            }
            None => {
                // No action, a stop: the history starts over, as after every other stop.
                self.history.reset();
                (WheelCommand::STOP, ACTION_NONE, false)
            }
        };
        self.scans_used = self.scans_used.wrapping_add(1);
        self.mode = Mode::Running;
        let command = self.command(wheels, action_code, false, saturated);
        self.reply(command)
    }

    fn command(
        &mut self,
        wheels: WheelCommand,
        action: u8,
        timeout_stop: bool,
        saturated: bool,
    ) -> WheelCommandFrame {
        let mut frame = WheelCommandFrame {
            action,
            seq: self.last_seq,
            timeout_stop,
            saturated,
            counter: self.command_counter,
            ..WheelCommandFrame::default()
        };
        // Limits again at the last step: whatever produced `wheels`, the frame stays within them.
        let max = self.config.robot.max_wheel_speed;
        frame.set_wheels(WheelCommand {
            left: clamp_finite(wheels.left, max),
            right: clamp_finite(wheels.right, max),
        });
        self.command_counter = self.command_counter.wrapping_add(1);
        frame
    }

    fn status(&self) -> ControllerStatus {
        ControllerStatus {
            counter: self.heartbeat_counter,
            mode: self.mode,
            scans_used: self.scans_used,
            scans_dropped: self.assembler.faults().total(),
            frames_malformed: self.frames_malformed,
        }
    }

    fn faults(&self) -> ControllerFaults {
        let AssemblyFaults {
            mixed,
            incomplete,
            out_of_order,
        } = self.assembler.faults();
        ControllerFaults {
            scans_mixed: mixed,
            scans_incomplete: incomplete,
            segments_out_of_order: out_of_order,
            timeout_stops: self.timeout_stops,
        }
    }

    fn reply(&mut self, command: WheelCommandFrame) -> Reply {
        let reply = Reply {
            command,
            status: self.status(),
            faults: self.faults(),
        };
        self.heartbeat_counter = self.heartbeat_counter.wrapping_add(1);
        reply
    }
}

fn clamp_finite(v: f32, max: f32) -> f32 {
    if v.is_finite() {
        v.clamp(-max, max)
    } else {
        0.0
    }
}

#[cfg(all(test, feature = "std"))]
mod tests {
    use super::*;
    use policy_core::can::{LidarSegment, id};
    use policy_core::{N_RAYS, Pose};

    use crate::demo::demo_model_bytes;

    /// The demo model (a real int8 model from policy-core's writer): straight for a goal ahead,
    /// hardest left turn for a goal on the left.
    fn demo_bytes() -> Vec<u8> {
        demo_model_bytes().unwrap()
    }

    fn controller(bytes: &[u8], now: u64) -> Controller<Model<'_>> {
        Controller::new(
            Model::from_bytes(bytes).unwrap(),
            ControllerConfig::default(),
            now,
        )
    }

    const P: u64 = 200_000;

    fn send(c: &mut Controller<Model<'_>>, f: Frame, now: u64) -> Option<Reply> {
        c.on_frame(RxId::Standard(f.id()), &f.encode(), false, now)
    }

    fn period(
        c: &mut Controller<Model<'_>>,
        seq: u8,
        pose: Pose,
        goal: (f32, f32),
        now: u64,
    ) -> Option<Reply> {
        assert_eq!(
            send(
                c,
                Frame::Goal(Goal::from_xy(goal.0, goal.1, 0).unwrap()),
                now
            ),
            None
        );
        assert_eq!(
            send(
                c,
                Frame::Odometry(Odometry::from_pose(pose, seq).unwrap()),
                now
            ),
            None
        );
        let mut out = None;
        for s in LidarSegment::split_scan(seq, &[2.0; N_RAYS]) {
            if let Some(r) = send(c, Frame::LidarSegment(s), now) {
                assert!(out.is_none());
                out = Some(r);
            }
        }
        out
    }

    #[test]
    fn complete_scan_with_pose_and_goal_commands_the_policy() {
        let bytes = demo_bytes();
        let mut c = controller(&bytes, 0);
        // Goal on the left (bearing pi/2): hardest left turn, saturated.
        let r = period(&mut c, 4, Pose::default(), (0.0, 1.0), 10).unwrap();
        assert_eq!(r.command.action, 4);
        assert_eq!(r.command.seq, 4);
        assert!(r.command.saturated && !r.command.timeout_stop);
        let expected = RobotLimits::BURGER.command(&ActionTable::PAPER, 4);
        let got = r.command.wheels();
        assert!(
            (got.left - expected.left).abs() < 0.00025
                && (got.right - expected.right).abs() < 0.00025
        );
        assert!(got.right.abs() <= RobotLimits::BURGER.max_wheel_speed);
        assert_eq!(r.status.mode, Mode::Running);
        assert_eq!(r.status.scans_used, 1);
        // Goal ahead: straight, not saturated.
        let r = period(&mut c, 5, Pose::default(), (1.0, 0.0), 20).unwrap();
        assert_eq!((r.command.action, r.command.saturated), (2, false));
        assert_eq!(r.command.counter, 1);
        assert_eq!(r.status.counter, 1);
    }

    #[test]
    fn scan_without_matching_pose_or_goal_is_a_stop() {
        let bytes = demo_bytes();
        let mut c = controller(&bytes, 0);
        let mut out = None;
        for s in LidarSegment::split_scan(1, &[2.0; N_RAYS]) {
            out = out.or(send(&mut c, Frame::LidarSegment(s), 0));
        }
        let r = out.unwrap();
        assert_eq!(
            (r.command.action, r.command.left, r.command.right),
            (ACTION_NONE, 0, 0)
        );
        assert_eq!(r.status.mode, Mode::Waiting);
        // Pose of another scan: still a stop.
        send(&mut c, Frame::Goal(Goal::from_xy(1.0, 0.0, 0).unwrap()), 0);
        send(
            &mut c,
            Frame::Odometry(Odometry::from_pose(Pose::default(), 7).unwrap()),
            0,
        );
        let mut out = None;
        for s in LidarSegment::split_scan(8, &[2.0; N_RAYS]) {
            out = out.or(send(&mut c, Frame::LidarSegment(s), 0));
        }
        assert_eq!(out.unwrap().command.action, ACTION_NONE);
        assert_eq!(c.counters().0.scans_used, 0);
    }

    #[test]
    fn silence_for_three_periods_stops_the_robot_then_repeats_every_period() {
        let bytes = demo_bytes();
        let mut c = controller(&bytes, 0);
        assert!(period(&mut c, 0, Pose::default(), (0.0, 1.0), 1_000).is_some());
        assert_eq!(c.poll(1_000 + 3 * P - 1), None);
        assert_eq!(c.deadline_us(), 1_000 + 3 * P);
        let r = c.poll(1_000 + 3 * P).unwrap();
        assert!(r.command.timeout_stop);
        assert_eq!(
            (r.command.left, r.command.right, r.command.action),
            (0, 0, ACTION_NONE)
        );
        assert_eq!(r.status.mode, Mode::TimeoutStop);
        assert_eq!(r.faults.timeout_stops, 1);
        assert_eq!(c.poll(1_000 + 4 * P - 1), None);
        let r = c.poll(1_000 + 4 * P).unwrap();
        assert!(r.command.timeout_stop);
        assert_eq!(r.faults.timeout_stops, 1, "one timeout, two stops");
        // Scans come back: running again.
        let r = period(&mut c, 1, Pose::default(), (0.0, 1.0), 1_000 + 5 * P).unwrap();
        assert_eq!((r.command.action, r.status.mode), (4, Mode::Running));
        assert_eq!(c.poll(1_000 + 8 * P - 1), None);
    }

    /// A policy that records every state it is given: on the state with motion, always straight
    /// ahead; on the state with the last commands, action `k % 5` on its `k`-th state.
    struct Recorder(std::cell::RefCell<Vec<Vec<f32>>>, StateLayout);

    impl Policy for &Recorder {
        fn act(&self, state: &[f32]) -> usize {
            let mut states = self.0.borrow_mut();
            states.push(state.to_vec());
            match self.1 {
                StateLayout::MotionCommands => (states.len() - 1) % 5,
                _ => 2,
            }
        }
        fn layout(&self) -> StateLayout {
            self.1
        }
        fn actions(&self) -> ActionTable {
            ActionTable::PAPER
        }
        fn control_period_s(&self) -> f32 {
            0.2
        }
    }

    /// Sends a goal, the odometry of scan `seq` at `x` and the scan (2 m everywhere, `ahead` on
    /// ray 0); returns the action answered.
    fn send_scan(c: &mut Controller<&Recorder>, seq: u8, x: f32, ahead: f32, now: u64) -> u8 {
        let goal = Goal::from_xy(1.0, 0.0, 0).unwrap();
        c.on_frame(
            RxId::Standard(id::GOAL),
            &Frame::Goal(goal).encode(),
            false,
            now,
        );
        let pose = Pose {
            x,
            ..Pose::default()
        };
        let odometry = Frame::Odometry(Odometry::from_pose(pose, seq).unwrap());
        c.on_frame(
            RxId::Standard(odometry.id()),
            &odometry.encode(),
            false,
            now,
        );
        let mut ranges = [2.0; N_RAYS];
        ranges[0] = ahead;
        let mut out = None;
        for s in LidarSegment::split_scan(seq, &ranges) {
            let f = Frame::LidarSegment(s);
            out = out.or(c.on_frame(RxId::Standard(f.id()), &f.encode(), false, now));
        }
        out.unwrap().command.action
    }

    #[test]
    fn a_policy_on_the_state_with_motion_gets_range_changes_that_restart_after_a_stop() {
        use policy_core::{HISTORY_STATE_LEN, STATE_LEN};
        let recorder = Recorder(Default::default(), StateLayout::History);
        let mut c = Controller::new(&recorder, ControllerConfig::default(), 0);
        let scan = |c: &mut Controller<&Recorder>, seq: u8, x: f32, ahead: f32, now: u64| {
            assert_eq!(send_scan(c, seq, x, ahead, now), 2);
        };
        let change_ahead = |k: usize| {
            let states = recorder.0.borrow();
            assert_eq!(states[k].len(), HISTORY_STATE_LEN);
            states[k][STATE_LEN]
        };
        scan(&mut c, 0, 0.0, 1.5, 0);
        scan(&mut c, 1, 0.03, 1.4, P);
        scan(&mut c, 2, 0.06, 1.25, 2 * P);
        assert_eq!(change_ahead(0), 0.0, "no scan before the first");
        assert!((change_ahead(1) + 0.1).abs() < 1e-3, "{}", change_ahead(1));
        assert!((change_ahead(2) + 0.15).abs() < 1e-3, "{}", change_ahead(2));
        // The safety stop: the next scan compares with nothing.
        assert!(c.poll(5 * P).unwrap().command.timeout_stop);
        scan(&mut c, 3, 0.06, 1.0, 6 * P);
        assert_eq!(change_ahead(3), 0.0);
        // A pose that jumps (an episode reset in the simulator) starts over too.
        scan(&mut c, 4, 1.06, 0.9, 7 * P);
        assert_eq!(change_ahead(4), 0.0);
        scan(&mut c, 5, 1.08, 0.8, 8 * P);
        assert!((change_ahead(5) + 0.1).abs() < 1e-3, "{}", change_ahead(5));
        // A scan lost in between (sequence 6 never completes): no change across the gap.
        scan(&mut c, 7, 1.1, 0.6, 10 * P);
        assert_eq!(change_ahead(6), 0.0);
    }

    #[test]
    fn a_policy_on_the_state_with_the_last_commands_gets_the_actions_it_sent() {
        use policy_core::state::IDX_LAST_COMMAND;
        let recorder = Recorder(Default::default(), StateLayout::MotionCommands);
        let mut c = Controller::new(&recorder, ControllerConfig::default(), 0);
        for k in 0..6u8 {
            assert_eq!(
                send_scan(&mut c, k, 0.03 * f32::from(k), 1.5, u64::from(k) * P),
                k % 5
            );
        }
        let commands = |k: usize| recorder.0.borrow()[k][IDX_LAST_COMMAND..].to_vec();
        assert_eq!(commands(0), [0.0; 4], "nothing sent before the first scan");
        assert_eq!(commands(1), [-1.0, 0.0, 0.0, 0.0]);
        assert_eq!(commands(5), [1.0, 0.5, 0.0, -0.5], "newest first");
        // The safety stop sends no action: the next state starts over.
        assert!(c.poll(10 * P).unwrap().command.timeout_stop);
        send_scan(&mut c, 6, 0.18, 1.5, 11 * P);
        assert_eq!(commands(6), [0.0; 4]);
    }

    #[test]
    fn no_scan_ever_is_a_timeout_from_start() {
        let bytes = demo_bytes();
        let mut c = controller(&bytes, 500);
        assert_eq!(c.poll(500 + 3 * P - 1), None);
        assert!(c.poll(500 + 3 * P).unwrap().command.timeout_stop);
    }

    #[test]
    fn malformed_frames_are_dropped_and_counted() {
        let bytes = demo_bytes();
        let mut c = controller(&bytes, 0);
        let seg = Frame::LidarSegment(LidarSegment::default()).encode();
        assert_eq!(c.on_frame(RxId::Standard(0x7ff), &seg, false, 0), None);
        assert_eq!(
            c.on_frame(RxId::Standard(id::LIDAR_SEGMENT), &seg[..3], false, 0),
            None
        );
        assert_eq!(
            c.on_frame(RxId::Extended(id::LIDAR_SEGMENT.into()), &seg, false, 0),
            None
        );
        assert_eq!(
            c.on_frame(RxId::Standard(id::LIDAR_SEGMENT), &seg, true, 0),
            None
        );
        let mut bad = seg;
        bad[1] = 0xf8;
        assert_eq!(
            c.on_frame(RxId::Standard(id::LIDAR_SEGMENT), &bad, false, 0),
            None
        );
        assert_eq!(c.counters().0.frames_malformed, 5);
        // The controller still works.
        assert!(period(&mut c, 3, Pose::default(), (1.0, 0.0), 0).is_some());
    }

    #[test]
    fn any_bytes_never_panic_nor_command_out_of_limits() {
        // A deterministic stream of arbitrary frames (xorshift), interleaved with good periods.
        let bytes = demo_bytes();
        let mut c = controller(&bytes, 0);
        let mut x: u64 = 0x9e37_79b9_7f4a_7c15;
        let mut now = 0;
        let max = RobotLimits::BURGER.max_wheel_speed;
        for i in 0..20_000u32 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let ids = [
                0x080,
                0x081,
                0x082,
                0x200,
                0x210,
                0x220,
                (x >> 40) as u16 & 0x7ff,
            ];
            let id = ids[(x % 7) as usize];
            let len = ((x >> 8) % 10) as usize;
            let bytes = x.to_le_bytes();
            let data = [&bytes[..], &[0u8; 2][..]].concat();
            now += 1_000;
            let mut replies = [
                c.on_frame(RxId::Standard(id), &data[..len], false, now),
                c.poll(now),
            ];
            if i % 100 == 0 {
                replies[0] = period(
                    &mut c,
                    (i / 100) as u8,
                    Pose {
                        x: 0.1,
                        y: -0.2,
                        yaw: 1.0,
                    },
                    (1.0, 0.5),
                    now,
                );
            }
            for r in replies.into_iter().flatten() {
                let w = r.command.wheels();
                assert!(w.left.abs() <= max && w.right.abs() <= max);
                assert!(
                    Frame::decode(id::WHEEL_COMMAND, &Frame::WheelCommand(r.command).encode())
                        .is_ok()
                );
            }
        }
        assert!(c.counters().0.frames_malformed > 1000);
    }
}
