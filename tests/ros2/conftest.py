"""Fixtures of the ROS 2 tests: CycloneDDS (the DDS of rmw_cyclonedds) as an independent peer of
`turtlenav-ros2`, speaking ROS 2's own type and topic names (ros2_types.py).

Run by tools/ros2/run-tests.sh, which builds the binaries, sets CYCLONEDDS_URI to loopback
(tools/ros2/cyclone-localhost.xml) and, where it can, runs everything in a network namespace of
its own. Each test takes its own ROS domain id, so tests never hear each other.
"""
import itertools
import json
import math
import os
import pathlib
import signal
import subprocess
import time

import pytest
from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

import ros2_types as m

ROOT = pathlib.Path(__file__).resolve().parents[2]
TARGET = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
PROFILE = os.environ.get("TURTLENAV_PROFILE", "debug")
# TURTLENAV_NODE / TURTLENAV_NODE_RUNNER: another build of the node and how to run it (the aarch64
# build under qemu-aarch64, tools/aarch64/test.sh).
NODE = pathlib.Path(os.environ.get("TURTLENAV_NODE", TARGET / PROFILE / "turtlenav-ros2"))
NODE_RUNNER = os.environ.get("TURTLENAV_NODE_RUNNER", "").split()
SIM_HOST = TARGET / PROFILE / "sim-host"
TRAINER = TARGET / PROFILE / "trainer-host"
MODEL = ROOT / "models" / "per-d2mqn-static.postcard"

# docs/SPEC.md section 1 / paper Table 1, written out independently of the Rust code.
WHEEL_RADIUS = 0.033
WHEEL_SEPARATION = 0.160
MAX_WHEEL = 337.0 * 0.229 * 2 * math.pi / 60.0
LINEAR = 0.15
ANGULAR = [-1.5, -0.75, 0.0, 0.75, 1.5]
PERIOD = 0.2

_domains = itertools.count(10 + (os.getpid() % 20) * 8)


def action_twist(action):
    """(v, omega) of an action after the wheels' saturation (docs/SPEC.md section 1)."""
    w = ANGULAR[action]
    left = (LINEAR - w * WHEEL_SEPARATION / 2) / WHEEL_RADIUS
    right = (LINEAR + w * WHEEL_SEPARATION / 2) / WHEEL_RADIUS
    peak = max(abs(left), abs(right))
    s = MAX_WHEEL / peak if peak > MAX_WHEEL else 1.0
    left, right = left * s, right * s
    return (left + right) * WHEEL_RADIUS / 2, (right - left) * WHEEL_RADIUS / WHEEL_SEPARATION


def stamp(seconds):
    ns = round(seconds * 1e9)
    return m.Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def scan(ranges, t, angle_min=0.0, increment=None):
    n = len(ranges)
    inc = 2 * math.pi / max(n, 1) if increment is None else increment
    return m.LaserScan(
        header=m.Header(stamp=stamp(t), frame_id="base_scan"),
        angle_min=angle_min, angle_max=angle_min + inc * (n - 1), angle_increment=inc,
        time_increment=PERIOD / max(n, 1), scan_time=PERIOD, range_min=0.12, range_max=3.5,
        ranges=list(ranges), intensities=[])


def odometry(x, y, yaw, t):
    pose = m.Pose(position=m.Point(x=x, y=y),
                  orientation=m.Quaternion(z=math.sin(yaw / 2), w=math.cos(yaw / 2)))
    return m.Odometry(
        header=m.Header(stamp=stamp(t), frame_id="odom"), child_frame_id="base_footprint",
        pose=m.PoseWithCovariance(pose=pose, covariance=[0.0] * 36),
        twist=m.TwistWithCovariance(twist=m.Twist(linear=m.Vector3(), angular=m.Vector3()),
                                    covariance=[0.0] * 36))


def goal(x, y, frame="odom"):
    return m.PoseStamped(header=m.Header(stamp=stamp(0.0), frame_id=frame),
                         pose=m.Pose(position=m.Point(x=x, y=y), orientation=m.Quaternion()))


RELIABLE = Qos(Policy.Reliability.Reliable(duration(milliseconds=100)),
               Policy.Durability.Volatile, Policy.History.KeepLast(10))
BEST_EFFORT = Qos(Policy.Reliability.BestEffort, Policy.Durability.Volatile,
                  Policy.History.KeepLast(5))


class Peer:
    """The robot's side of ROS 2, on one domain: /scan, /odom, /goal_pose out; /cmd_vel and the
    node's status in."""

    def __init__(self, domain, stamped=False, scan_qos=BEST_EFFORT):
        self.dp = DomainParticipant(domain)
        self.stamped = stamped
        self.scans = DataWriter(self.dp, Topic(self.dp, "rt/scan", m.LaserScan), qos=scan_qos)
        self.odom = DataWriter(self.dp, Topic(self.dp, "rt/odom", m.Odometry), qos=RELIABLE)
        self.goals = DataWriter(self.dp, Topic(self.dp, "rt/goal_pose", m.PoseStamped),
                                qos=RELIABLE)
        cmd_type = m.TwistStamped if stamped else m.Twist
        self.commands = DataReader(self.dp, Topic(self.dp, "rt/cmd_vel", cmd_type), qos=RELIABLE)
        self.status = DataReader(self.dp, Topic(self.dp, "rt/turtlenav/status", m.String),
                                 qos=RELIABLE)

    def wait_for_node(self, timeout=20.0):
        """Until the node reads our three topics and writes its two."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if (self.scans.get_matched_subscriptions() and self.odom.get_matched_subscriptions()
                    and self.goals.get_matched_subscriptions()
                    and self.commands.get_matched_publications()
                    and self.status.get_matched_publications()):
                time.sleep(0.3)  # the node's side of the match settles too
                return
            time.sleep(0.02)
        raise AssertionError("the node did not match the peer's topics")

    def twists(self):
        """Commands received so far: (v, omega, stamp or None)."""
        out = []
        for s in self.commands.take(N=1000):
            t = s.twist if self.stamped else s
            out.append((t.linear.x, t.angular.z,
                        (s.header.stamp.sec, s.header.stamp.nanosec) if self.stamped else None))
        return out

    def statuses(self):
        return [json.loads(s.data) for s in self.status.take(N=1000)]

    def drain(self):
        self.twists()
        self.statuses()

    def answer(self, sample, timeout=1.0, accept=lambda got: True):
        """Writes a scan and returns the command answering it and the time it took (s): with
        TwistStamped the one stamped with the scan's stamp (the node's own timer stops are
        stamped otherwise), with Twist the first after it that `accept` takes. A plain Twist
        carries no stamp, so a node that has seen no scan yet may publish its timer's stop
        between the write and the answer: a test that waits for a drive says so in `accept`."""
        self.drain()
        want = (sample.header.stamp.sec, sample.header.stamp.nanosec)
        sent = time.monotonic()
        self.scans.write(sample)
        while time.monotonic() - sent < timeout:
            for got in self.twists():
                answers = got[2] == want if self.stamped else accept(got)
                if answers:
                    return got, time.monotonic() - sent
            time.sleep(0.002)
        return None, timeout

    def decision(self, timeout=1.0):
        """The node's latest status decision within `timeout`."""
        end = time.monotonic() + timeout
        seen = []
        while time.monotonic() < end:
            seen += self.statuses()
            if seen:
                time.sleep(0.02)
                seen += self.statuses()
                return seen[-1]
            time.sleep(0.005)
        return None


class Node:
    """A `turtlenav-ros2` process."""

    def __init__(self, domain, *args, model=MODEL):
        self.domain = domain
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
        self.proc = subprocess.Popen(
            [*NODE_RUNNER, str(NODE), "--model", str(model), "--localhost-only", *args],
            env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)

    def alive(self):
        return self.proc.poll() is None

    def wait(self, timeout=10):
        """Its exit code and everything it printed, once it ends by itself."""
        out, _ = self.proc.communicate(timeout=timeout)
        return self.proc.returncode, out

    def stop(self):
        """Ctrl-C; the exit code and everything it printed."""
        if self.alive():
            self.proc.send_signal(signal.SIGINT)
        try:
            out, _ = self.proc.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            out, _ = self.proc.communicate()
        return self.proc.returncode, out


@pytest.fixture
def domain():
    return next(_domains)


@pytest.fixture
def node(domain):
    n = Node(domain, "--twist-stamped")
    yield n
    n.stop()


@pytest.fixture
def peer(domain, node):
    p = Peer(domain, stamped=True)
    p.wait_for_node()
    return p
