#!/usr/bin/env python3
"""Writes tools/can/golden-frames.txt: sample frames encoded by cantools from turtlebot3.dbc.

The Rust codec's tests (policy-core/src/can.rs) check that it encodes the same physical values to
exactly these bytes and decodes these bytes back; tests/python/test_dbc.py checks that this file
still matches the DBC. Run it again only when the DBC changes on purpose:

    python3 tools/can/make-golden.py > tools/can/golden-frames.txt
"""
import pathlib
import sys

import cantools

DBC = pathlib.Path(__file__).with_name("turtlebot3.dbc")

# name -> (message, physical signal values). Wheel speeds are given as raw multiples of the
# scale, as the Rust codec quantises them toward zero (cantools rounds to nearest).
SAMPLES = {
    "wheel_straight": ("WheelCommand", {"LeftWheel": 18181 * 0.00025, "RightWheel": 18181 * 0.00025,
                                        "Action": 2, "ScanSeq": 17, "StatusTimeoutStop": 0,
                                        "StatusSaturated": 0, "Reserved": 0, "Counter": 200}),
    "wheel_stop": ("WheelCommand", {"LeftWheel": 0, "RightWheel": 0, "Action": 255, "ScanSeq": 255,
                                    "StatusTimeoutStop": 1, "StatusSaturated": 0, "Reserved": 0,
                                    "Counter": 3}),
    "wheel_turn_saturated": ("WheelCommand", {"LeftWheel": -8.0815, "RightWheel": 1.0, "Action": 0,
                                              "ScanSeq": 9, "StatusTimeoutStop": 0,
                                              "StatusSaturated": 1, "Reserved": 0, "Counter": 0}),
    "status": ("ControllerStatus", {"Counter": 42, "Mode": 1, "Reserved": 0, "ScansUsed": 1234,
                                    "ScansDropped": 7, "FramesMalformed": 65535}),
    "faults": ("ControllerFaults", {"ScansMixed": 1, "ScansIncomplete": 2, "SegmentsOutOfOrder": 3,
                                    "TimeoutStops": 40000}),
    "lidar_seg0": ("LidarSegment", {"ScanSeq": 5, "Segment": 0, "SegmentCount": 8, "Range0": 0.12,
                                    "Range1": 3.5, "Range2": 0}),
    "lidar_seg7": ("LidarSegment", {"ScanSeq": 255, "Segment": 7, "SegmentCount": 8,
                                    "Range0": 65.535, "Range1": 0.001, "Range2": 1.999}),
    "odometry": ("Odometry", {"X": -1.2345, "Y": 0.6, "Yaw": -2.9876, "ScanSeq": 7}),
    "odometry_extremes": ("Odometry", {"X": 52.4287, "Y": -52.4288, "Yaw": 3.1416, "ScanSeq": 0}),
    "goal": ("Goal", {"X": 0.6, "Y": -1.1, "GoalId": 3, "Reserved": 0}),
}


def golden_lines(db):
    for name, (message, signals) in SAMPLES.items():
        msg = db.get_message_by_name(message)
        data = msg.encode(signals, strict=True)
        yield f"{name} {msg.frame_id:#05x} {data.hex()}"


def main():
    db = cantools.database.load_file(str(DBC))
    sys.stdout.write("# name id payload (cantools from turtlebot3.dbc; see make-golden.py)\n")
    for line in golden_lines(db):
        sys.stdout.write(line + "\n")


if __name__ == "__main__":
    main()
