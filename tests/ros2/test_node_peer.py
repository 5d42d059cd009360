"""turtlenav-ros2 against CycloneDDS: answers, pooling, safety stops, bad input, domains."""
import math
import os
import subprocess
import time

import pytest
from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.topic import Topic

import ros2_types as m
from cyclonedds.util import duration

from conftest import (MODEL, NODE, NODE_RUNNER, PERIOD, RELIABLE, Node, Peer, action_twist, goal,
                      odometry, scan, stamp)


def free(n=360, r=2.0):
    return [r] * n


def drive_ready(peer, t=0.0, x=0.0, y=0.0, yaw=0.0, to=(1.0, 0.5)):
    """A goal and a fresh odometry sample."""
    peer.goals.write(goal(*to))
    peer.odom.write(odometry(x, y, yaw, t))
    time.sleep(0.05)


def assert_stop(answer):
    assert answer is not None, "no command came back"
    v, w, _ = answer
    assert (v, w) == (0.0, 0.0), f"the robot was told to move: {answer}"


def assert_drives(answer):
    assert answer is not None, "no command came back"
    v, w, _ = answer
    twists = [action_twist(a) for a in range(5)]
    assert any(abs(v - tv) < 1e-6 and abs(w - tw) < 1e-6 for tv, tw in twists), answer


def test_a_scan_is_answered_with_a_command_within_one_period(peer):
    drive_ready(peer)
    latencies = []
    for k in range(10):
        peer.odom.write(odometry(0.0, 0.0, 0.0, 0.1 * k))
        answer, took = peer.answer(scan(free(), 0.1 * k + 0.05))
        assert_drives(answer)
        # TwistStamped answers carry the stamp of the scan they answer.
        assert answer[2] == (0, round((0.1 * k + 0.05) * 1e9))
        latencies.append(took)
    assert max(latencies) < PERIOD, latencies
    status = peer.decision()
    assert status["decision"]["status"] == "driving"
    assert abs(status["decision"]["goal_distance"] - math.hypot(1.0, 0.5)) < 1e-5
    assert abs(status["decision"]["goal_bearing"] - math.atan2(0.5, 1.0)) < 1e-5


def test_nan_and_zero_beams_are_no_return_as_on_the_robot(peer):
    drive_ready(peer, to=(0.5, -1.0))
    # An LDS-02-like scan: 455 beams, NaN bins and 0.0 invalid returns, an obstacle ahead-left.
    faulty = [float("nan") if k % 7 == 0 else 0.0 if k % 11 == 0 else
              0.45 if 5 <= k <= 30 else 2.5 for k in range(455)]
    valid = [3.5 if not (r > 0.0) else r for r in faulty]
    answers = []
    for k, ranges in enumerate([faulty, valid, faulty]):
        peer.odom.write(odometry(0.0, 0.0, 0.0, 1.0 + k))
        answer, _ = peer.answer(scan(ranges, 1.0 + k + 0.5))
        assert_drives(answer)
        answers.append(answer[:2])
    assert answers[0] == answers[1] == answers[2]
    # A beam of 0.0 is never "touching": all-invalid beams still drive (nothing seen).
    peer.odom.write(odometry(0.0, 0.0, 0.0, 5.0))
    answer, _ = peer.answer(scan([0.0] * 360, 5.5))
    assert_drives(answer)


def test_stale_scans_and_odometry_stop_the_robot(peer):
    drive_ready(peer, t=0.0)
    answer, _ = peer.answer(scan(free(), 0.1))
    assert_drives(answer)
    # No scan for more than 3 periods: the node's own timer sends a stop.
    peer.drain()
    time.sleep(5 * PERIOD)
    got = peer.twists()
    assert got and all((v, w) == (0.0, 0.0) for v, w, _ in got), got
    assert any(s["decision"]["reason"] == "stale-scan" for s in peer.statuses())
    # Scans again, but the odometry is now older than 3 periods: stop.
    answer, _ = peer.answer(scan(free(), 2.0))
    assert_stop(answer)
    assert peer.decision()["decision"]["reason"] == "stale-odometry"
    # Fresh odometry: driving again.
    peer.odom.write(odometry(0.0, 0.0, 0.0, 2.1))
    time.sleep(0.05)
    answer, _ = peer.answer(scan(free(), 2.2))
    assert_drives(answer)


def test_garbage_wrong_length_and_out_of_order_samples_never_move_the_robot(domain, node, peer):
    drive_ready(peer, t=10.0)
    answer, _ = peer.answer(scan(free(), 10.1))
    assert_drives(answer)
    # Garbage under LaserScan's type name, from another participant (one participant cannot
    # hold two types on a topic).
    dp = DomainParticipant(domain)
    junk = DataWriter(dp, Topic(dp, "rt/scan", m.NotAScan))
    time.sleep(0.5)
    peer.drain()
    for k in range(5):
        junk.write(m.NotAScan(junk=k))
    time.sleep(0.3)
    assert all((v, w) == (0.0, 0.0) for v, w, _ in peer.twists()), "garbage moved the robot"
    # Scans the node cannot pool: too few beams for the turn, no increment, NaN angle.
    peer.odom.write(odometry(0.0, 0.0, 0.0, 10.2))
    for bad in [scan([1.0] * 10, 10.3, increment=math.radians(1.0)),
                scan(free(), 10.4, increment=0.0),
                scan(free(), 10.5, angle_min=float("nan")),
                scan([], 10.6)]:
        answer, _ = peer.answer(bad)
        assert_stop(answer)
        assert peer.decision()["decision"]["reason"] == "bad-scan"
    # Out of order: a scan stamped before the last one gets no command at all.
    answer, _ = peer.answer(scan(free(), 5.0), timeout=0.5)
    assert answer is None, f"an out-of-order scan was answered: {answer}"
    # Out-of-order odometry (older stamp, another pose) is not taken either.
    peer.odom.write(odometry(9.0, 9.0, 0.0, 1.0))
    peer.odom.write(odometry(0.0, 0.0, 0.0, 10.7))
    time.sleep(0.05)
    answer, _ = peer.answer(scan(free(), 10.8))
    assert_drives(answer)
    status = peer.decision()
    assert abs(status["decision"]["goal_distance"] - math.hypot(1.0, 0.5)) < 1e-5
    assert status["counters"]["bad_scans"] == 4
    # The five garbage samples reached the node and were dropped as undecodable.
    assert status["counters"]["undecodable"] == 5
    assert status["counters"]["out_of_order"] >= 2
    assert node.alive()
    rc, out = node.stop()
    assert rc == 0, out


def test_a_goal_that_arrives_late_starts_the_robot_and_a_reached_one_stops_it(peer):
    peer.odom.write(odometry(0.0, 0.0, 0.0, 0.0))
    time.sleep(0.05)
    answer, _ = peer.answer(scan(free(), 0.1))
    assert_stop(answer)
    assert peer.decision()["decision"]["reason"] == "no-goal"
    # A goal in another frame is refused: still stopped.
    peer.goals.write(goal(1.0, 0.0, frame="map"))
    time.sleep(0.1)
    answer, _ = peer.answer(scan(free(), 0.2))
    assert_stop(answer)
    peer.goals.write(goal(1.0, 0.0))
    time.sleep(0.1)
    answer, _ = peer.answer(scan(free(), 0.3))
    assert_drives(answer)
    # At the goal (within 0.2 m): stop, and say so.
    peer.odom.write(odometry(0.9, 0.05, 0.0, 0.4))
    time.sleep(0.05)
    answer, _ = peer.answer(scan(free(), 0.5))
    assert_stop(answer)
    assert peer.decision()["decision"]["reason"] == "goal-reached"


def transform(parent, child, x, y, yaw, t):
    """One transform as a TFMessage: `child`'s pose (x, y, yaw) in `parent`."""
    return m.TFMessage(transforms=[m.TransformStamped(
        header=m.Header(stamp=stamp(t), frame_id=parent), child_frame_id=child,
        transform=m.Transform(translation=m.Vector3(x=x, y=y),
                              rotation=m.Quaternion(z=math.sin(yaw / 2), w=math.cos(yaw / 2))))])


def test_a_goal_in_map_is_carried_through_tf(domain, peer):
    """RViz's goal in `map`, AMCL's `map` -> `odom` on /tf: refused until the transform is there,
    followed while it is fresh, a stop when it goes stale, and /tf_static never goes stale."""
    tf = DataWriter(peer.dp, Topic(peer.dp, "rt/tf", m.TFMessage), qos=RELIABLE)
    static = DataWriter(peer.dp, Topic(peer.dp, "rt/tf_static", m.TFMessage), qos=Qos(
        Policy.Reliability.Reliable(duration(milliseconds=100)),
        Policy.Durability.TransientLocal, Policy.History.KeepLast(1)))
    time.sleep(0.5)
    peer.odom.write(odometry(0.0, 0.0, 0.0, 0.0))
    peer.goals.write(goal(2.0, 2.0, frame="map"))
    time.sleep(0.1)
    answer, _ = peer.answer(scan(free(), 0.1))
    assert_stop(answer)
    status = peer.decision()["decision"]
    assert status["reason"] == "no-goal" and "`map`" in status["detail"], status
    # odom at (2, 1) in map, turned a quarter left: map's (2, 2) is 1 m straight ahead.
    tf.write(transform("map", "odom", 2.0, 1.0, math.pi / 2, 0.2))
    time.sleep(0.05)
    peer.goals.write(goal(2.0, 2.0, frame="map"))
    time.sleep(0.1)
    answer, _ = peer.answer(scan(free(), 0.3))
    assert_drives(answer)
    status = peer.decision()["decision"]
    assert abs(status["goal_distance"] - 1.0) < 1e-5 and abs(status["goal_bearing"]) < 1e-5, status
    # No /tf for longer than the node's 1 s: a stop that names the transform.
    time.sleep(1.2)
    peer.odom.write(odometry(0.0, 0.0, 0.0, 1.5))
    time.sleep(0.05)
    answer, _ = peer.answer(scan(free(), 1.6))
    assert_stop(answer)
    status = peer.decision()["decision"]
    assert status["reason"] == "tf-error" and "map -> odom" in status["detail"], status
    # The same transform as static: followed again, and still after the timeout.
    static.write(transform("map", "odom", 2.0, 1.0, math.pi / 2, 1.7))
    for t in (1.8, 3.2):
        time.sleep(0.05 if t < 2 else 1.3)
        peer.odom.write(odometry(0.0, 0.0, 0.0, t))
        time.sleep(0.05)
        answer, _ = peer.answer(scan(free(), t + 0.05))
        assert_drives(answer)


def test_a_node_on_another_domain_hears_nothing(domain, node, peer):
    other = Peer(domain + 1, stamped=True)
    time.sleep(1.0)
    assert not other.scans.get_matched_subscriptions()
    drive_ready(other)
    answer, _ = other.answer(scan(free(), 0.1), timeout=1.0)
    assert answer is None, "a node on another domain answered"
    # The node's own domain is answered.
    drive_ready(peer)
    answer, _ = peer.answer(scan(free(), 0.1))
    assert_drives(answer)


def test_plain_twists_by_default_and_ctrl_c_stops(domain):
    node = Node(domain)
    try:
        peer = Peer(domain)
        peer.wait_for_node()
        drive_ready(peer, t=3.0)
        # A fresh node stops on its timer until the first scan: wait for the drive itself.
        answer, _ = peer.answer(scan(free(), 3.25), accept=lambda got: got[:2] != (0.0, 0.0))
        assert_drives(answer)
        peer.drain()
    finally:
        rc, out = node.stop()
    assert rc == 0, out
    # The last command of a stopping node is a stop.
    time.sleep(0.2)
    got = peer.twists()
    assert got and got[-1][:2] == (0.0, 0.0), got
    assert "stopped (robot told to stop)" in out


def test_a_bad_model_or_domain_id_is_a_clear_error(tmp_path, domain):
    bad = tmp_path / "bad.postcard"
    bad.write_bytes(b"not a model")
    rc, out = Node(domain, model=bad).wait()
    assert rc != 0 and "model" in out and str(bad) in out, out
    env = dict(os.environ, ROS_DOMAIN_ID="999")
    done = subprocess.run([*NODE_RUNNER, str(NODE), "--model", str(MODEL), "--localhost-only"],
                          env=env,
                          capture_output=True, text=True, timeout=10)
    assert done.returncode != 0 and "ROS_DOMAIN_ID" in done.stderr, done.stderr
