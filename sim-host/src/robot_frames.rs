//! What the robot puts on the bus each control period (docs/SPEC.md section 17,
//! `tools/can/turtlebot3.dbc`): the goal, the odometry of the current pose and the 8 LIDAR segments
//! of the current scan, all of scan `seq`. Shared by `sim-host robot` (over SocketCAN) and by an
//! in-process evaluation that runs the controller on the same frames (`trainer-host eval
//! --bus-codec`), so both quantise alike.

use policy_core::can::{CanError, Frame, Goal, LidarSegment, Odometry, SEGMENT_COUNT};

use crate::Observation;

/// Frames per control period: goal, odometry, then the scan's segments.
pub const FRAMES_PER_PERIOD: usize = 2 + SEGMENT_COUNT;

/// The frames of one control period, in the order they are sent.
pub fn period_frames(
    obs: &Observation,
    seq: u8,
    goal_id: u8,
) -> Result<[Frame; FRAMES_PER_PERIOD], CanError> {
    let goal = Frame::Goal(Goal::from_xy(obs.goal.0, obs.goal.1, goal_id)?);
    let odometry = Frame::Odometry(Odometry::from_pose(obs.odom, seq)?);
    let segments = LidarSegment::split_scan(seq, &obs.ranges);
    Ok(core::array::from_fn(|i| match i {
        0 => goal,
        1 => odometry,
        _ => Frame::LidarSegment(segments[i - 2]),
    }))
}
