//! The node's rules on a committed model, without DDS: every safety stop, bad and out-of-order
//! input, and the command it drives with.

use policy_core::scan::{ScanGeometry, pool_sectors};
use policy_core::state::{LidarLimits, Pose, assemble_state};
use policy_core::{ActionTable, Model, RobotLimits};
use turtlenav_ros2::msgs::{
    Header, LaserScan, Odometry, Point, PoseStamped, PoseWithCovariance, Quaternion, Time,
};
use turtlenav_ros2::{NodeSettings, PolicyNode, StopReason};

fn model_bytes() -> Vec<u8> {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../models/per-d2mqn-static.postcard"
    );
    std::fs::read(path).expect("the committed static model")
}

fn stamp(seconds: f64) -> Time {
    Time::from_seconds(seconds)
}

/// A full-turn scan of `n` beams reading `range`, stamped `t`.
fn scan(n: usize, range: f32, t: f64) -> LaserScan {
    let inc = core::f32::consts::TAU / n as f32;
    LaserScan {
        header: Header {
            stamp: stamp(t),
            frame_id: "base_scan".into(),
        },
        angle_min: 0.0,
        angle_max: inc * (n - 1) as f32,
        angle_increment: inc,
        scan_time: 0.2,
        range_min: 0.12,
        range_max: 3.5,
        ranges: vec![range; n],
        ..LaserScan::default()
    }
}

fn odometry(x: f64, y: f64, yaw: f64, t: f64) -> Odometry {
    Odometry {
        header: Header {
            stamp: stamp(t),
            frame_id: "odom".into(),
        },
        child_frame_id: "base_footprint".into(),
        pose: PoseWithCovariance {
            pose: turtlenav_ros2::msgs::Pose {
                position: Point { x, y, z: 0.0 },
                orientation: Quaternion::from_yaw(yaw),
            },
            ..PoseWithCovariance::default()
        },
        ..Odometry::default()
    }
}

fn goal(x: f64, y: f64, frame: &str) -> PoseStamped {
    PoseStamped {
        header: Header {
            stamp: stamp(0.0),
            frame_id: frame.into(),
        },
        pose: turtlenav_ros2::msgs::Pose {
            position: Point { x, y, z: 0.0 },
            ..Default::default()
        },
    }
}

#[test]
fn it_drives_only_with_a_goal_odometry_and_a_usable_scan() {
    let bytes = model_bytes();
    let mut node = PolicyNode::new(Model::from_bytes(&bytes).unwrap(), NodeSettings::default());
    let stop = |d: Option<turtlenav_ros2::Decision>| {
        let d = d.expect("a decision");
        assert!(d.twist.is_zero(), "{d:?}");
        d.reason.expect("a stop reason")
    };
    assert_eq!(
        stop(node.on_scan(&scan(360, 2.0, 0.0), 0.0)),
        StopReason::NoOdometry
    );
    node.on_odometry(&odometry(0.0, 0.0, 0.0, 0.1), 0.1);
    assert_eq!(
        stop(node.on_scan(&scan(360, 2.0, 0.2), 0.2)),
        StopReason::NoGoal
    );
    node.on_goal(&goal(1.0, 0.5, "odom"), 0.0).unwrap();
    let d = node.on_scan(&scan(360, 2.0, 0.3), 0.3).unwrap();
    assert_eq!(d.status, "driving");
    let action = d.action.unwrap();
    // The command is the action's saturated twist, as the simulator drives it.
    let robot = RobotLimits::BURGER;
    let (v, w) = robot.twist(robot.command(&ActionTable::PAPER, action));
    assert_eq!(
        (d.twist.linear.x, d.twist.angular.z),
        (f64::from(v), f64::from(w))
    );
    assert_eq!(d.stamp, Some(stamp(0.3)));
    // The same decision as the model on the state assembled by hand.
    let model = Model::from_bytes(&bytes).unwrap();
    let ranges = pool_sectors(
        &[2.0; 360],
        ScanGeometry::full_turn(360),
        &LidarLimits::LDS01,
    )
    .unwrap();
    let state = assemble_state(&ranges, Pose::default(), (1.0, 0.5), &LidarLimits::LDS01);
    assert_eq!(model.infer(&state).unwrap().action, action);
    assert_eq!(node.counters.scans, 3);
}

#[test]
fn nan_and_zero_beams_are_no_return_as_on_the_robot() {
    let bytes = model_bytes();
    let settings = NodeSettings::default();
    let mut node = PolicyNode::new(Model::from_bytes(&bytes).unwrap(), settings.clone());
    let mut clean = PolicyNode::new(Model::from_bytes(&bytes).unwrap(), settings);
    for n in [&mut node, &mut clean] {
        n.on_odometry(&odometry(-0.5, 0.2, 0.7, 0.0), 0.0);
        n.on_goal(&goal(1.2, -0.8, ""), 0.0).unwrap();
    }
    // An LDS-02 scan of 455 beams: NaN bins, 0.0 invalid returns, a near wall ahead.
    let mut faulty = scan(455, 1.5, 0.1);
    for (k, r) in faulty.ranges.iter_mut().enumerate() {
        if k % 7 == 0 {
            *r = f32::NAN;
        } else if k % 11 == 0 {
            *r = 0.0;
        } else if k < 10 {
            *r = 0.4;
        }
    }
    // The same scan with every invalid beam read as "nothing within 3.5 m".
    let mut valid = faulty.clone();
    for r in &mut valid.ranges {
        if r.is_nan() || *r <= 0.0 {
            *r = 3.5;
        }
    }
    let a = node.on_scan(&faulty, 0.1).unwrap();
    let b = clean.on_scan(&valid, 0.1).unwrap();
    assert_eq!(a.status, "driving");
    assert_eq!(a, b);
}

#[test]
fn stale_odometry_and_missing_scans_stop_the_robot() {
    let bytes = model_bytes();
    let mut node = PolicyNode::new(Model::from_bytes(&bytes).unwrap(), NodeSettings::default());
    // Three periods of 0.2 s.
    node.on_odometry(&odometry(0.0, 0.0, 0.0, 0.0), 0.0);
    node.on_goal(&goal(1.0, 0.0, "odom"), 0.0).unwrap();
    assert_eq!(
        node.on_scan(&scan(360, 2.0, 0.5), 0.59).unwrap().status,
        "driving"
    );
    let d = node.on_scan(&scan(360, 2.0, 0.7), 0.61).unwrap();
    assert_eq!(d.reason, Some(StopReason::StaleOdometry));
    assert!(d.twist.is_zero());
    // The tick stops the robot once no scan came for 3 periods, and not before.
    assert_eq!(node.on_tick(1.2), None);
    let d = node.on_tick(1.22).unwrap();
    assert_eq!(d.reason, Some(StopReason::StaleScan));
    assert!(d.twist.is_zero());
    // Before any scan, every tick is a stop.
    let mut fresh = PolicyNode::new(Model::from_bytes(&bytes).unwrap(), NodeSettings::default());
    assert_eq!(
        fresh.on_tick(0.0).unwrap().reason,
        Some(StopReason::StaleScan)
    );
    assert_eq!(node.shutdown().reason, Some(StopReason::Shutdown));
}

#[test]
fn a_reached_goal_stops_the_robot_until_the_next_goal() {
    let bytes = model_bytes();
    let mut node = PolicyNode::new(Model::from_bytes(&bytes).unwrap(), NodeSettings::default());
    node.on_goal(&goal(1.0, 1.0, "odom"), 0.0).unwrap();
    node.on_odometry(&odometry(0.9, 0.95, 0.0, 0.0), 0.0);
    let d = node.on_scan(&scan(360, 2.0, 0.0), 0.0).unwrap();
    assert_eq!(d.reason, Some(StopReason::GoalReached));
    assert!(d.goal_distance.unwrap() < 0.2);
    // Moving away again does not restart the spent goal.
    node.on_odometry(&odometry(0.0, 0.0, 0.0, 0.1), 0.1);
    let d = node.on_scan(&scan(360, 2.0, 0.1), 0.1).unwrap();
    assert_eq!(d.reason, Some(StopReason::GoalReached));
    // A new goal is news; the same goal sent again is not.
    assert!(node.on_goal(&goal(-1.0, 0.0, "odom"), 0.0).unwrap());
    assert!(!node.on_goal(&goal(-1.0, 0.0, "odom"), 0.0).unwrap());
    assert_eq!(
        node.on_scan(&scan(360, 2.0, 0.2), 0.2).unwrap().status,
        "driving"
    );
}

#[test]
fn bad_input_is_refused_or_ignored_and_never_drives() {
    let bytes = model_bytes();
    let mut node = PolicyNode::new(Model::from_bytes(&bytes).unwrap(), NodeSettings::default());
    node.on_odometry(&odometry(0.0, 0.0, 0.0, 1.0), 1.0);
    node.on_goal(&goal(1.0, 0.0, "odom"), 0.0).unwrap();
    // Scans that cannot be pooled: empty, zero increment, NaN angle, half a turn.
    let bad = [
        LaserScan {
            ranges: Vec::new(),
            ..scan(360, 2.0, 1.0)
        },
        LaserScan {
            angle_increment: 0.0,
            ..scan(360, 2.0, 1.0)
        },
        LaserScan {
            angle_min: f32::NAN,
            ..scan(360, 2.0, 1.0)
        },
        LaserScan {
            ranges: vec![2.0; 180],
            ..scan(360, 2.0, 1.0)
        },
    ];
    for s in &bad {
        let d = node.on_scan(s, 1.0).unwrap();
        assert_eq!(d.reason, Some(StopReason::BadScan), "{s:?}");
        assert!(d.twist.is_zero());
        assert!(d.detail.as_deref().unwrap().contains("not used"), "{d:?}");
    }
    assert_eq!(node.counters.bad_scans, 4);
    // A scan stamped before the last one is ignored: nothing to publish.
    assert!(node.on_scan(&scan(360, 2.0, 0.5), 1.0).is_none());
    // Odometry out of order or non-finite is not taken.
    node.on_odometry(&odometry(5.0, 5.0, 0.0, 0.2), 1.0);
    node.on_odometry(&odometry(f64::NAN, 0.0, 0.0, 1.1), 1.1);
    assert_eq!(node.counters.out_of_order, 2);
    assert_eq!(node.counters.bad_odometry, 1);
    assert_eq!(
        node.on_scan(&scan(360, 2.0, 1.2), 1.2).unwrap().reason,
        Some(StopReason::NoOdometry)
    );
    // Goals in another frame, or not finite, are refused and keep the old goal.
    let e = node.on_goal(&goal(3.0, 3.0, "map"), 0.0).unwrap_err();
    assert!(e.to_string().contains("\"map\""), "{e}");
    assert!(
        node.on_goal(&goal(f64::INFINITY, 0.0, "odom"), 0.0)
            .is_err()
    );
    assert_eq!(node.counters.refused_goals, 2);
    node.on_odometry(&odometry(0.0, 0.0, 0.0, 1.3), 1.3);
    let d = node.on_scan(&scan(360, 2.0, 1.3), 1.3).unwrap();
    assert_eq!(d.status, "driving");
    assert!((d.goal_distance.unwrap() - 1.0).abs() < 1e-6);
}

#[test]
fn a_goal_in_map_is_followed_through_tf_until_the_transform_goes_stale() {
    use turtlenav_ros2::tf::{Planar, TfMessage};
    let bytes = model_bytes();
    let mut node = PolicyNode::new(Model::from_bytes(&bytes).unwrap(), NodeSettings::default());
    node.on_odometry(&odometry(0.0, 0.0, 0.0, 0.0), 0.0);
    // No /tf yet: a map goal is refused, and the status says why while the robot waits.
    let refused = node.on_goal(&goal(2.0, 2.0, "map"), 0.0).unwrap_err();
    assert!(
        refused
            .to_string()
            .contains("no transform names frame `map`"),
        "{refused}"
    );
    let waiting = node.on_scan(&scan(360, 2.0, 0.1), 0.1).unwrap();
    assert_eq!(waiting.reason, Some(StopReason::NoGoal));
    assert!(waiting.detail.unwrap().contains("`map`"));
    // AMCL's map -> odom: odom at (2, 1) in map, turned a quarter left; map's (2, 2) is odom's
    // (1, 0), one metre straight ahead of the robot.
    let header = Header {
        stamp: stamp(0.2),
        frame_id: "map".into(),
    };
    let odom_in_map = Planar {
        x: 2.0,
        y: 1.0,
        yaw: std::f64::consts::FRAC_PI_2,
    };
    node.on_tf(&TfMessage::one(header, "odom", odom_in_map), false, 0.2);
    assert!(node.on_goal(&goal(2.0, 2.0, "map"), 0.2).unwrap());
    let d = node.on_scan(&scan(360, 2.0, 0.3), 0.3).unwrap();
    assert_eq!(d.status, "driving", "{d:?}");
    assert!((d.goal_distance.unwrap() - 1.0).abs() < 1e-6, "{d:?}");
    assert!(d.goal_bearing.unwrap().abs() < 1e-6, "{d:?}");
    // No /tf for longer than the timeout (1 s): stop, and say which transform.
    node.on_odometry(&odometry(0.0, 0.0, 0.0, 1.3), 1.3);
    let stale = node.on_scan(&scan(360, 2.0, 1.4), 1.4).unwrap();
    assert!(stale.twist.is_zero());
    assert_eq!(stale.reason, Some(StopReason::TfError));
    assert!(stale.detail.unwrap().contains("map -> odom"));
    // A fresh one and the robot drives on, to the same goal.
    node.on_tf(
        &TfMessage::one(Header::default(), "odom", odom_in_map),
        false,
        1.45,
    );
    let header = Header {
        stamp: stamp(1.45),
        frame_id: "map".into(),
    };
    node.on_tf(&TfMessage::one(header, "odom", odom_in_map), false, 1.45);
    assert_eq!(node.counters.bad_transforms, 1, "the frameless one");
    let d = node.on_scan(&scan(360, 2.0, 1.5), 1.5).unwrap();
    assert_eq!(d.status, "driving", "{d:?}");
}

#[test]
fn a_goal_in_the_robots_own_frame_is_a_place_not_a_carrot() {
    use turtlenav_ros2::tf::{Planar, TfMessage};
    let bytes = model_bytes();
    let mut node = PolicyNode::new(Model::from_bytes(&bytes).unwrap(), NodeSettings::default());
    let robot_at = |node: &mut PolicyNode<'_>, x: f64, t: f64| {
        node.on_odometry(&odometry(x, 0.0, 0.0, t), t);
        let header = Header {
            stamp: stamp(t),
            frame_id: "odom".into(),
        };
        let pose = Planar {
            x,
            ..Planar::IDENTITY
        };
        node.on_tf(&TfMessage::one(header, "base_footprint", pose), false, t);
    };
    robot_at(&mut node, 0.5, 0.0);
    // "1 m ahead" of the robot at x = 0.5 is odom's x = 1.5, and stays there as it drives.
    node.on_goal(&goal(1.0, 0.0, "base_footprint"), 0.0)
        .unwrap();
    let d = node.on_scan(&scan(360, 2.0, 0.1), 0.1).unwrap();
    assert!((d.goal_distance.unwrap() - 1.0).abs() < 1e-6, "{d:?}");
    robot_at(&mut node, 1.0, 0.2);
    let d = node.on_scan(&scan(360, 2.0, 0.3), 0.3).unwrap();
    assert!((d.goal_distance.unwrap() - 0.5).abs() < 1e-6, "{d:?}");
}

/// A path in `frame` through `points`.
fn path(points: &[(f64, f64)], frame: &str) -> turtlenav_ros2::msgs::Path {
    turtlenav_ros2::msgs::Path {
        header: Header {
            stamp: stamp(0.0),
            frame_id: frame.into(),
        },
        poses: points.iter().map(|&(x, y)| goal(x, y, frame)).collect(),
    }
}

/// Drives a unicycle robot from (0, 0) by the node's commands on scans of 2 m all round (the
/// static model circles where every beam is "no return"), one 0.2 s period a step, until the path
/// ends or `steps` run out; the robot's last pose and the decisions' stop reasons.
fn drive(
    node: &mut PolicyNode<'_>,
    steps: usize,
    t0: f64,
) -> ((f64, f64), Vec<Option<StopReason>>) {
    let (mut x, mut y, mut yaw) = (0.0f64, 0.0f64, 0.0f64);
    let mut reasons = Vec::new();
    for k in 0..steps {
        let t = t0 + 0.2 * k as f64;
        node.on_odometry(&odometry(x, y, yaw, t), t);
        let d = node.on_scan(&scan(360, 2.0, t), t).unwrap();
        reasons.push(d.reason);
        if !node.following() {
            break;
        }
        let (v, w) = (d.twist.linear.x, d.twist.angular.z);
        x += v * yaw.cos() * 0.2;
        y += v * yaw.sin() * 0.2;
        yaw += w * 0.2;
    }
    ((x, y), reasons)
}

#[test]
fn a_path_is_followed_round_a_corner_to_its_end_and_the_robot_then_stays_stopped() {
    use turtlenav_ros2::nav2::{End, error_code};
    let bytes = model_bytes();
    let mut node = PolicyNode::new(Model::from_bytes(&bytes).unwrap(), NodeSettings::default());
    // 1.5 m ahead, then 1.5 m to the left, a pose every 0.1 m (as Nav2's planners space them).
    let mut points: Vec<(f64, f64)> = (0..=15).map(|i| (0.1 * f64::from(i), 0.0)).collect();
    points.extend((1..=15).map(|i| (1.5, 0.1 * f64::from(i))));
    node.on_odometry(&odometry(0.0, 0.0, 0.0, 0.0), 0.0);
    node.on_path(&path(&points, "odom"), 0.0).unwrap();
    assert!(node.following());
    let ((x, y), reasons) = drive(&mut node, 200, 0.1);
    let end = node.take_path_end().expect("the path ended");
    assert_eq!(
        end.end,
        End::Succeeded,
        "{end:?} after {} periods",
        reasons.len()
    );
    assert_eq!(end.error_code, error_code::NONE);
    assert!((x - 1.5).hypot(y - 1.5) <= 0.25 + 0.03, "({x:.2}, {y:.2})");
    assert!(
        reasons[..reasons.len() - 1].iter().all(Option::is_none),
        "{reasons:?}"
    );
    assert_eq!(reasons.last(), Some(&Some(StopReason::GoalReached)));
    // A straight line to the end is 2.1 m, the path 3 m: 0.15 m/s makes that 100 periods.
    assert!(reasons.len() < 150, "{} periods", reasons.len());
    node.on_odometry(&odometry(x, y, 0.0, 60.0), 60.0);
    let after = node.on_scan(&scan(360, 2.0, 60.0), 60.0).unwrap();
    assert!(after.twist.is_zero());
    assert_eq!(after.reason, Some(StopReason::GoalReached));
}

#[test]
fn unusable_paths_end_at_once_with_nav2s_codes() {
    use turtlenav_ros2::nav2::{End, error_code};
    let bytes = model_bytes();
    let mut node = PolicyNode::new(Model::from_bytes(&bytes).unwrap(), NodeSettings::default());
    node.on_odometry(&odometry(0.0, 0.0, 0.0, 0.0), 0.0);
    let end = node.on_path(&path(&[], "odom"), 0.0).unwrap_err();
    assert_eq!(
        (end.end, end.error_code),
        (End::Aborted, error_code::INVALID_PATH)
    );
    let end = node
        .on_path(&path(&[(0.0, 0.0), (f64::NAN, 1.0)], "odom"), 0.0)
        .unwrap_err();
    assert_eq!(end.error_code, error_code::INVALID_PATH);
    assert!(end.error_msg.contains("pose 1"), "{end:?}");
    let end = node
        .on_path(&path(&[(1.0, 0.0)], "nowhere"), 0.0)
        .unwrap_err();
    assert_eq!(end.error_code, error_code::TF_ERROR);
    assert!(end.error_msg.contains("nowhere"), "{end:?}");
    assert!(!node.following());
    assert_eq!(
        node.take_path_end(),
        None,
        "returned, not also left for the server"
    );
    let d = node.on_scan(&scan(360, 2.0, 0.1), 0.1).unwrap();
    assert_eq!(d.reason, Some(StopReason::NoGoal));
    assert!(d.detail.unwrap().contains("nowhere"));
}

#[test]
fn a_path_ends_on_a_stale_transform_stale_scans_and_no_progress_and_a_goal_replaces_it() {
    use turtlenav_ros2::nav2::{End, error_code};
    use turtlenav_ros2::tf::{Planar, TfMessage};
    let bytes = model_bytes();
    let mut node = PolicyNode::new(Model::from_bytes(&bytes).unwrap(), node_settings(10.0));
    let line = path(&[(0.0, 0.0), (1.0, 0.0), (2.0, 0.0)], "map");
    // map -> odom once, then never again: the path is taken, and ends when it goes stale (1 s).
    let map = Header {
        stamp: stamp(0.0),
        frame_id: "map".into(),
    };
    node.on_tf(&TfMessage::one(map, "odom", Planar::IDENTITY), false, 0.0);
    node.on_odometry(&odometry(0.0, 0.0, 0.0, 0.0), 0.0);
    node.on_path(&line, 0.0).unwrap();
    let ((_, _), reasons) = drive(&mut node, 20, 0.1);
    assert_eq!(
        reasons.last(),
        Some(&Some(StopReason::TfError)),
        "{reasons:?}"
    );
    let end = node.take_path_end().unwrap();
    assert_eq!(
        (end.end, end.error_code),
        (End::Aborted, error_code::TF_ERROR)
    );

    // A robot that never moves (blocked): no progress within 2 s.
    let mut node = PolicyNode::new(Model::from_bytes(&bytes).unwrap(), node_settings(2.0));
    node.on_odometry(&odometry(0.0, 0.0, 0.0, 0.0), 0.0);
    node.on_path(&path(&[(0.0, 0.0), (2.0, 0.0)], ""), 0.0)
        .unwrap();
    let mut last = None;
    for k in 1..=15 {
        let t = 0.2 * f64::from(k);
        node.on_odometry(&odometry(0.0, 0.0, 0.0, t), t);
        last = node.on_scan(&scan(360, 2.0, t), t);
        if !node.following() {
            assert!(t > 2.0, "gave up at {t} s");
            break;
        }
    }
    let last = last.unwrap();
    assert!(last.twist.is_zero());
    assert_eq!(last.reason, Some(StopReason::NoProgress));
    let end = node.take_path_end().unwrap();
    assert_eq!(end.error_code, error_code::FAILED_TO_MAKE_PROGRESS);

    // No scan for 3 periods, then the failure tolerance (0.3 s): no valid control.
    let mut node = PolicyNode::new(Model::from_bytes(&bytes).unwrap(), node_settings(10.0));
    node.on_odometry(&odometry(0.0, 0.0, 0.0, 0.0), 0.0);
    node.on_path(&path(&[(0.0, 0.0), (2.0, 0.0)], "odom"), 0.0)
        .unwrap();
    node.on_scan(&scan(360, 2.0, 0.1), 0.1).unwrap();
    let ticks: Vec<_> = (1..=8)
        .map(|k| node.on_tick(0.1 + 0.2 * f64::from(k)))
        .collect();
    assert!(ticks.iter().flatten().all(|d| d.twist.is_zero()));
    let end = node.take_path_end().expect("ended by the stale scan");
    assert_eq!(end.error_code, error_code::NO_VALID_CONTROL);
    assert!(!node.following());

    // A goal on the goal topic replaces a path, which ends aborted (no code: a preemption).
    let mut node = PolicyNode::new(Model::from_bytes(&bytes).unwrap(), node_settings(10.0));
    node.on_odometry(&odometry(0.0, 0.0, 0.0, 0.0), 0.0);
    node.on_path(&path(&[(0.0, 0.0), (2.0, 0.0)], "odom"), 0.0)
        .unwrap();
    node.on_goal(&goal(1.0, 1.0, "odom"), 0.1).unwrap();
    let end = node.take_path_end().unwrap();
    assert_eq!((end.end, end.error_code), (End::Aborted, error_code::NONE));
    let d = node.on_scan(&scan(360, 2.0, 0.2), 0.2).unwrap();
    assert_eq!(d.status, "driving");
    assert!(
        (d.goal_distance.unwrap() - 2f32.sqrt()).abs() < 1e-5,
        "{d:?}"
    );
}

fn node_settings(patience: f64) -> NodeSettings {
    NodeSettings {
        follow: turtlenav_ros2::follow_path::FollowSettings {
            patience,
            ..Default::default()
        },
        ..NodeSettings::default()
    }
}
