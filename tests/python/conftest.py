"""Fixtures of the bus tests: an independent peer of the controller that knows only the DBC.

The tests talk to `firmware-demo` over vcan0 with python-can (socketcan interface) and encode or
decode every frame with cantools from tools/can/turtlebot3.dbc. They run on a host with vcan, or in
the qemu guest of tools/vcan/guest.sh (tools/vcan/run-bus-tests.sh picks).
"""
import math
import os
import pathlib
import signal
import subprocess
import time

import can
import cantools
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
DBC_PATH = ROOT / "tools" / "can" / "turtlebot3.dbc"
IFACE = os.environ.get("TURTLENAV_CAN_IFACE", "vcan0")
TARGET = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
PROFILE = os.environ.get("TURTLENAV_PROFILE", "debug")
FIRMWARE = pathlib.Path(os.environ.get("TURTLENAV_FIRMWARE", TARGET / PROFILE / "firmware-demo"))
SIM_HOST = pathlib.Path(os.environ.get("TURTLENAV_SIM_HOST", TARGET / PROFILE / "sim-host"))

# docs/SPEC.md section 1 / policy-core RobotLimits::BURGER, written out independently of the Rust
# code.
WHEEL_RADIUS = 0.033
WHEEL_SEPARATION = 0.160
MAX_WHEEL = 337.0 * 0.229 * 2 * math.pi / 60.0
LINEAR = 0.15
ANGULAR = [-1.5, -0.75, 0.0, 0.75, 1.5]
PERIOD = 0.2  # control period of the models used here (s)
SEGMENTS = 8
CONTROLLER_IDS = (0x080, 0x081, 0x082)


def wheels_for(action):
    """Saturated (left, right) wheel speeds of an action: docs/SPEC.md section 1 formula."""
    w = ANGULAR[action]
    left = (LINEAR - w * WHEEL_SEPARATION / 2) / WHEEL_RADIUS
    right = (LINEAR + w * WHEEL_SEPARATION / 2) / WHEEL_RADIUS
    peak = max(abs(left), abs(right))
    scale = MAX_WHEEL / peak if peak > MAX_WHEEL else 1.0
    return left * scale, right * scale


@pytest.fixture(scope="session")
def dbc():
    return cantools.database.load_file(str(DBC_PATH))


class Peer:
    """The robot side of the bus: LIDAR, odometry and goal out; controller frames in."""

    def __init__(self, dbc):
        self.dbc = dbc
        self.bus = can.Bus(interface="socketcan", channel=IFACE,
                           can_filters=[{"can_id": i, "can_mask": 0x7FF, "extended": False}
                                        for i in CONTROLLER_IDS])
        self.seq = 0
        self.last_segment_sent = None

    def close(self):
        self.bus.shutdown()

    def send(self, name, signals):
        msg = self.dbc.get_message_by_name(name)
        self.bus.send(can.Message(arbitration_id=msg.frame_id, is_extended_id=False,
                                  data=msg.encode(signals, strict=True)))

    def send_raw(self, arbitration_id, data, extended=False, remote=False, dlc=None):
        self.bus.send(can.Message(arbitration_id=arbitration_id, is_extended_id=extended,
                                  is_remote_frame=remote, data=data,
                                  dlc=len(data) if dlc is None else dlc))

    def segment_signals(self, seq, index, ranges):
        r = [round(x, 3) for x in ranges[3 * index:3 * index + 3]]
        return {"ScanSeq": seq, "Segment": index, "SegmentCount": SEGMENTS,
                "Range0": r[0], "Range1": r[1], "Range2": r[2]}

    def send_period(self, seq=None, pose=(0.0, 0.0, 0.0), goal=(1.0, 0.0), ranges=None,
                    segments=None, segment_seq=None):
        """Goal, odometry, then the scan's segments (all 8 in order unless `segments` says which)."""
        if seq is None:
            seq = self.seq
            self.seq = (self.seq + 1) % 256
        ranges = ranges or [2.0] * 24
        self.send("Goal", {"X": goal[0], "Y": goal[1], "GoalId": 1, "Reserved": 0})
        self.send("Odometry", {"X": pose[0], "Y": pose[1], "Yaw": pose[2], "ScanSeq": seq})
        for index in (range(SEGMENTS) if segments is None else segments):
            s = seq if segment_seq is None else segment_seq(index)
            self.send("LidarSegment", self.segment_signals(s, index, ranges))
        self.last_segment_sent = time.monotonic()
        return seq

    def recv(self, timeout):
        """Next controller frame decoded strictly with the DBC, as (name, signals, time, raw)."""
        msg = self.bus.recv(timeout)
        if msg is None:
            return None
        assert not msg.is_extended_id and len(msg.data) == 8, msg
        m = self.dbc.get_message_by_frame_id(msg.arbitration_id)
        signals = m.decode(msg.data, decode_choices=False, scaling=True)
        check_in_range(m, signals)
        # Rust -> DBC agreement: cantools re-encodes what it decoded to the very same bytes.
        assert m.encode(signals, strict=True) == bytes(msg.data), (m.name, msg.data.hex())
        return m.name, signals, time.monotonic(), msg

    def replies(self, timeout):
        """All controller frames until `timeout` s pass without one."""
        out = []
        while (r := self.recv(timeout)) is not None:
            out.append(r)
        return out

    def command(self, timeout=2.0):
        """The next WheelCommand with the status and faults frames that follow it."""
        deadline = time.monotonic() + timeout
        got = {}
        while time.monotonic() < deadline:
            r = self.recv(max(0.0, deadline - time.monotonic()))
            if r is None:
                break
            name, signals, t, _ = r
            if name == "WheelCommand":
                got = {"WheelCommand": signals, "time": t}
            elif got:
                got[name] = signals
                if "ControllerStatus" in got and "ControllerFaults" in got:
                    return got
        return None

    def command_for(self, seq, timeout=2.0):
        """The command answering scan `seq` (safety stops before it are skipped)."""
        deadline = time.monotonic() + timeout
        while (left := deadline - time.monotonic()) > 0:
            got = self.command(left)
            if got is None:
                return None
            c = got["WheelCommand"]
            if c["ScanSeq"] == seq and not c["StatusTimeoutStop"]:
                return got
        return None

    def answers(self, window):
        """The non-safety-stop commands received within `window` seconds."""
        end = time.monotonic() + window
        out = []
        while (left := end - time.monotonic()) > 0:
            r = self.recv(left)
            if r is None:
                break
            if r[0] == "WheelCommand" and not r[1]["StatusTimeoutStop"]:
                out.append(r[1])
        return out

    def drain(self, quiet=0.05):
        return self.replies(quiet)


def check_in_range(message, signals):
    for sig in message.signals:
        v = signals[sig.name]
        lo, hi = sig.minimum, sig.maximum
        if lo is not None and hi is not None:
            assert lo - 1e-9 <= v <= hi + 1e-9, (message.name, sig.name, v)
    if message.name == "WheelCommand":
        assert abs(signals["LeftWheel"]) <= MAX_WHEEL and abs(signals["RightWheel"]) <= MAX_WHEEL


@pytest.fixture
def peer(dbc):
    p = Peer(dbc)
    yield p
    p.close()


@pytest.fixture(scope="session")
def demo_model(tmp_path_factory):
    path = tmp_path_factory.mktemp("model") / "demo.postcard"
    subprocess.run([str(FIRMWARE), "--write-demo-model", str(path)], check=True,
                   stderr=subprocess.DEVNULL)
    return path


class Firmware:
    def __init__(self, model, log_dir, extra=()):
        self.candump = log_dir / "bus.log"
        self.stderr_path = log_dir / "firmware.stderr"
        self.stderr = open(self.stderr_path, "w")
        self.proc = subprocess.Popen(
            [str(FIRMWARE), "--iface", IFACE, "--model", str(model), "--candump", str(self.candump),
             *extra], stderr=self.stderr)
        deadline = time.monotonic() + 30
        while "listening" not in self.stderr_path.read_text():
            assert self.proc.poll() is None, self.stderr_path.read_text()
            assert time.monotonic() < deadline, "firmware-demo did not start"
            time.sleep(0.02)

    def stop(self):
        """Ctrl-C; returns the exit status."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
        try:
            return self.proc.wait(timeout=10)
        finally:
            self.stderr.close()

    def log(self):
        return self.stderr_path.read_text()


@pytest.fixture
def firmware(demo_model, tmp_path, peer):
    fw = Firmware(demo_model, tmp_path)
    peer.drain()  # safety stops sent before the test began
    yield fw
    rc = fw.stop()
    assert rc == 0, fw.log()
