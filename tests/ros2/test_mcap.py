"""`trainer-host eval --mcap`: the run recorded as MCAP with ROS 2's message encoding, read back by
an independent reader and decoder (the `mcap` and `mcap-ros2-support` packages, what Foxglove's
Python tools use) and checked against the run's trajectory CSV.

A period is an observation the policy acts on: every CSV row but each episode's last (the
observation after the final step, which no controller acts on and the simulated robot does not
publish). With `--drive none` the odometry is the true pose the CSV holds.
"""
import csv
import math
import struct
import subprocess

import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from conftest import MODEL, PERIOD, TRAINER, action_twist

TOPICS = {
    "/tf": "tf2_msgs/msg/TFMessage",
    "/goal_pose": "geometry_msgs/msg/PoseStamped",
    "/odom": "nav_msgs/msg/Odometry",
    "/scan": "sensor_msgs/msg/LaserScan",
    "/obstacles": "visualization_msgs/msg/MarkerArray",
    "/cmd_vel": "geometry_msgs/msg/Twist",
}
COLLISION_DISTANCE = 0.15  # docs/SPEC.md section 3
CUBE, CYLINDER, ADD, DELETEALL = 1, 3, 0, 3  # visualization_msgs/msg/Marker's constants


def f32(x):
    """x rounded to the nearest float32, as a Python float."""
    return struct.unpack("f", struct.pack("f", x))[0]


def ns(stamp):
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def yaw_of(q):
    return math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))


def angle_gap(a, b):
    return abs(math.remainder(a - b, 2 * math.pi))


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """The recording of 2 episodes of the committed model with the LDS-01, and the CSV's
    rows: (messages by topic, channels by topic, rows by episode)."""
    folder = tmp_path_factory.mktemp("mcap")
    trajectory, recording = folder / "T.csv", folder / "F.mcap"
    subprocess.run(
        [TRAINER, "eval", "--model", MODEL, "--scenario", "static", "--episodes", "2",
         "--seed", "1", "--scan", "lds01", "--trajectory", trajectory, "--mcap", recording],
        check=True, capture_output=True, timeout=120)
    episodes = {}
    with open(trajectory, newline="") as f:
        for row in csv.DictReader(f):
            episodes.setdefault(int(row["episode"]), []).append(row)
    messages = {topic: [] for topic in TOPICS}
    with open(recording, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        channels = {c.topic: c for c in reader.get_summary().channels.values()}
        schemas = reader.get_summary().schemas
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            messages[channel.topic].append((message, decoded))
    return messages, channels, schemas, [episodes[e] for e in sorted(episodes)]


def periods_of(episodes):
    """The rows whose observation a period is, and whether that period's step collided."""
    for rows in episodes:
        collided = rows[-1]["terminated"] == "1"
        for k, row in enumerate(rows[:-1]):
            yield row, collided and k == len(rows) - 2


def test_every_topic_has_its_ros2msg_schema_and_cdr(run):
    messages, channels, schemas, _ = run
    assert set(channels) == set(TOPICS)
    for topic, name in TOPICS.items():
        channel = channels[topic]
        schema = schemas[channel.schema_id]
        assert (channel.message_encoding, schema.encoding, schema.name) == ("cdr", "ros2msg", name)
        assert messages[topic], topic
        for message, _ in messages[topic]:
            assert message.data[:4] == b"\x00\x01\x00\x00", topic


def test_one_of_each_per_period_and_a_command_per_step(run):
    messages, _, _, episodes = run
    periods = sum(len(rows) - 1 for rows in episodes)
    steps = sum(int(rows[-1]["step"]) for rows in episodes)
    assert len(episodes) == 2 and periods == steps
    for rows in episodes:
        assert rows[-1]["terminated"] == "1" or rows[-1]["truncated"] == "1"
    for topic in ("/tf", "/goal_pose", "/odom", "/scan", "/obstacles"):
        assert len(messages[topic]) == periods, topic
    assert len(messages["/cmd_vel"]) == steps


def test_stamps_grow_by_the_control_period_over_the_whole_run(run):
    messages, _, _, _ = run
    stamps = [ns(m.header.stamp) for _, m in messages["/odom"]]
    assert abs(stamps[0] - PERIOD * 1e9) < 1e3
    gaps = [b - a for a, b in zip(stamps, stamps[1:])]
    assert all(abs(g - PERIOD * 1e9) < 1e3 for g in gaps), sorted(set(gaps))
    for topic in TOPICS:
        times = [(r.log_time, r.publish_time) for r, _ in messages[topic]]
        assert times == [(s, s) for s in stamps], topic
    for topic in ("/tf", "/goal_pose", "/scan"):
        header_stamps = [ns((m.transforms[0] if topic == "/tf" else m).header.stamp)
                         for _, m in messages[topic]]
        assert header_stamps == stamps, topic


def test_odometry_tf_and_goal_are_the_trajectorys_poses(run):
    messages, _, _, episodes = run
    odom, tf, goals = (messages[t] for t in ("/odom", "/tf", "/goal_pose"))
    for k, (row, _) in enumerate(periods_of(episodes)):
        x, y, yaw = (float(row[c]) for c in ("x", "y", "yaw"))
        o = odom[k][1]
        assert (o.header.frame_id, o.child_frame_id) == ("odom", "base_footprint")
        p = o.pose.pose
        assert (f32(p.position.x), f32(p.position.y)) == (f32(x), f32(y)), k
        assert angle_gap(yaw_of(p.orientation), yaw) < 1e-6, k
        (t,) = tf[k][1].transforms
        assert (t.header.frame_id, t.child_frame_id) == ("odom", "base_footprint")
        tr = t.transform.translation
        assert (f32(tr.x), f32(tr.y)) == (f32(x), f32(y)), k
        assert angle_gap(yaw_of(t.transform.rotation), yaw) < 1e-6, k
        g = goals[k][1]
        assert g.header.frame_id == "odom"
        goal = (f32(float(row["goal_x"])), f32(float(row["goal_y"])))
        assert (f32(g.pose.position.x), f32(g.pose.position.y)) == goal, k


def test_scans_are_lds01_scans_that_see_no_collision_before_it_happens(run):
    messages, _, _, episodes = run
    for (row, collides), (_, s) in zip(periods_of(episodes), messages["/scan"]):
        assert s.header.frame_id == "base_scan"
        assert len(s.ranges) == 360 and s.range_max == 3.5 and abs(s.range_min - 0.12) < 1e-6
        assert abs(s.angle_increment - 2 * math.pi / 360) < 1e-6
        beams = round((s.angle_max - s.angle_min) / s.angle_increment) + 1
        assert beams == len(s.ranges)
        valid = [r for r in s.ranges if s.range_min <= r <= s.range_max]
        assert valid
        if not collides:
            assert min(valid) >= COLLISION_DISTANCE, (row["episode"], row["step"], min(valid))


def test_commands_are_saturated_action_twists(run):
    messages, _, _, _ = run
    twists = [action_twist(a) for a in range(5)]
    for _, t in messages["/cmd_vel"]:
        assert (t.linear.y, t.linear.z, t.angular.x, t.angular.y) == (0, 0, 0, 0)
        assert any(abs(t.linear.x - v) < 1e-6 and abs(t.angular.z - w) < 1e-6
                   for v, w in twists), (t.linear.x, t.angular.z)


def test_obstacles_are_markers_in_odom(run):
    messages, _, _, _ = run
    first = None
    for _, array in messages["/obstacles"]:
        clear, *markers = array.markers
        assert clear.action == DELETEALL
        assert markers and all(m.action == ADD for m in markers)
        assert all(m.header.frame_id == "odom" for m in [clear, *markers])
        cylinders = [m for m in markers if m.type == CYLINDER]
        assert cylinders and all(m.type in (CUBE, CYLINDER) for m in markers)
        assert all(m.scale.x == m.scale.y > 0 for m in cylinders)
        shapes = [(m.ns, m.id, m.type, m.pose.position.x, m.pose.position.y, m.scale.x)
                  for m in markers]
        # The static scenario's world does not move.
        first = first or shapes
        assert shapes == first


def test_the_robot_over_dds_records_what_eval_records(tmp_path, domain, run):
    """`sim-host ros2-robot --mcap` with the node driving it, lock-step, on eval's episodes: the
    same messages, byte for byte, on the same topics and stamps, as eval's recording."""
    from conftest import SIM_HOST, Node
    recording = tmp_path / "robot.mcap"
    node = Node(domain)
    try:
        robot = subprocess.run(
            [SIM_HOST, "ros2-robot", "--scenario", "static", "--episodes", "2", "--seed", "1",
             "--scan", "lds01", "--clock", "lock-step", "--localhost-only", "--domain-id",
             str(domain), "--mcap", recording],
            capture_output=True, text=True, timeout=600)
    finally:
        node.stop()
    assert robot.returncode == 0, robot.stdout + robot.stderr
    recorded = {topic: [] for topic in TOPICS}
    with open(recording, "rb") as f:
        for _, channel, message in make_reader(f).iter_messages():
            recorded[channel.topic].append(message)
    messages = run[0]
    for topic in TOPICS:
        assert len(recorded[topic]) == len(messages[topic]), topic
        for mine, theirs in zip(recorded[topic], (m for m, _ in messages[topic])):
            assert (mine.log_time, mine.data) == (theirs.log_time, theirs.data), topic


def test_the_behaviour_trees_paths_are_recorded_on_plan(tmp_path, domain):
    """`sim-host ros2-robot --follow-path --mcap`: every path sent to the node's FollowPath action
    is on `/plan` (nav_msgs/Path), stamped with its period, from the robot's odometry at that
    period to that period's goal, poses at most 0.1 m apart."""
    from conftest import SIM_HOST, Node
    recording = tmp_path / "plan.mcap"
    node = Node(domain, "--nav2-distro", "jazzy", "--goal-tolerance", "0.15")
    try:
        robot = subprocess.run(
            [SIM_HOST, "ros2-robot", "--scenario", "rooms", "--episodes", "1", "--seed", "1",
             "--max-steps", "120", "--clock", "lock-step", "--localhost-only", "--domain-id",
             str(domain), "--follow-path", "--nav2-distro", "jazzy", "--mcap", recording],
            capture_output=True, text=True, timeout=600)
    finally:
        node.stop()
    assert robot.returncode == 0, robot.stdout + robot.stderr
    by_topic = {}
    with open(recording, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        names = {c.topic: reader.get_summary().schemas[c.schema_id].name
                 for c in reader.get_summary().channels.values()}
        for _, channel, message, decoded in reader.iter_decoded_messages():
            by_topic.setdefault(channel.topic, {})[message.log_time] = decoded
    assert names["/plan"] == "nav_msgs/msg/Path"
    plans, odom, goals = by_topic["/plan"], by_topic["/odom"], by_topic["/goal_pose"]
    # Re-planned every second: 5 periods (plus one per goal reached).
    assert len(plans) >= 120 // 5, len(plans)
    for stamp, plan in plans.items():
        assert plan.header.frame_id == "odom" and ns(plan.header.stamp) == stamp
        first, last = plan.poses[0].pose.position, plan.poses[-1].pose.position
        at = odom[stamp].pose.pose.position
        goal = goals[stamp].pose.position
        assert math.hypot(first.x - at.x, first.y - at.y) < 1e-3, stamp
        assert math.hypot(last.x - goal.x, last.y - goal.y) < 1e-3, stamp
        for a, b in zip(plan.poses, plan.poses[1:]):
            step = math.hypot(b.pose.position.x - a.pose.position.x,
                              b.pose.position.y - a.pose.position.y)
            assert step <= 0.1 + 1e-3, (stamp, step)
