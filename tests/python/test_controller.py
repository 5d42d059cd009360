"""firmware-demo on vcan0 against an independent peer: commands, fault injection, limits.

The controller runs the demo model (`firmware-demo --write-demo-model`: steer to the goal, turn
away from close rays ahead), so a goal straight ahead must give action 2 and a goal on the left
action 4, with the wheel speeds of docs/SPEC.md section 1.
"""
import random
import time

import can
import pytest

from conftest import MAX_WHEEL, PERIOD, wheels_for


def assert_command(got, seq, action):
    c = got["WheelCommand"]
    assert c["ScanSeq"] == seq
    assert c["Action"] == action
    left, right = wheels_for(action)
    # Rounded toward zero to 0.25 mrad/s.
    assert 0 <= abs(left) - abs(c["LeftWheel"]) <= 0.00025 + 1e-9, (left, c)
    assert 0 <= abs(right) - abs(c["RightWheel"]) <= 0.00025 + 1e-9, (right, c)
    assert c["StatusSaturated"] == (action in (0, 4))
    assert c["StatusTimeoutStop"] == 0
    assert got["ControllerStatus"]["Mode"] == 1


def test_each_complete_scan_gets_the_policy_command(firmware, peer):
    used0 = None
    for k, (goal, action) in enumerate([((1.0, 0.0), 2), ((0.0, 1.0), 4), ((0.0, -1.0), 0)] * 3):
        seq = peer.send_period(goal=goal)
        got = peer.command_for(seq)
        assert got is not None, f"no command for scan {seq}"
        assert_command(got, seq, action)
        used = got["ControllerStatus"]["ScansUsed"]
        used0 = used if used0 is None else used0
        assert used == used0 + k
    faults = got["ControllerFaults"]
    assert (faults["ScansMixed"], faults["ScansIncomplete"], faults["SegmentsOutOfOrder"]) == (0, 0, 0)


def test_obstacle_ahead_turns_away(firmware, peer):
    ranges = [2.0] * 24
    ranges[0] = 0.3
    seq = peer.send_period(goal=(1.0, 0.0), ranges=ranges)
    assert_command(peer.command_for(seq), seq, 0)


def test_pose_of_another_scan_gives_a_stop(firmware, peer):
    peer.send("Goal", {"X": 1.0, "Y": 0.0, "GoalId": 1, "Reserved": 0})
    peer.send("Odometry", {"X": 0.0, "Y": 0.0, "Yaw": 0.0, "ScanSeq": 99})
    for i in range(8):
        peer.send("LidarSegment", peer.segment_signals(100, i, [2.0] * 24))
    got = peer.command_for(100)
    c = got["WheelCommand"]
    assert (c["Action"], c["LeftWheel"], c["RightWheel"]) == (255, 0, 0)
    assert got["ControllerStatus"]["Mode"] == 0


def faults_after_good_scan(peer):
    seq = peer.send_period()
    got = peer.command_for(seq)
    assert got is not None, "controller did not recover"
    assert_command(got, seq, 2)
    return got["ControllerFaults"], got["ControllerStatus"]


def test_dropped_segment_scan_is_never_used(firmware, peer):
    before, _ = faults_after_good_scan(peer)
    for missing in (0, 3, 7):
        seq = peer.send_period(segments=[i for i in range(8) if i != missing])
        assert [c for c in peer.answers(0.3) if c["ScanSeq"] == seq] == []
    after, status = faults_after_good_scan(peer)
    assert after["ScansIncomplete"] - before["ScansIncomplete"] == 3
    assert status["ScansDropped"] >= 3


def test_mixed_sequence_scan_is_never_used(firmware, peer):
    before, _ = faults_after_good_scan(peer)
    a = peer.send_period(segments=range(4))
    b = (a + 1) % 256
    peer.send_period(seq=b, segments=range(4, 8))
    peer.seq = (b + 1) % 256
    assert [c for c in peer.answers(0.3) if c["ScanSeq"] in (a, b)] == []
    # One foreign segment in an otherwise good scan.
    c_seq = peer.send_period(segment_seq=lambda i, s=peer.seq: s if i != 5 else (s + 7) % 256)
    assert [c for c in peer.answers(0.3) if c["ScanSeq"] == c_seq] == []
    after, _ = faults_after_good_scan(peer)
    assert after["ScansMixed"] - before["ScansMixed"] == 2


def test_out_of_order_scan_is_never_used(firmware, peer):
    before, _ = faults_after_good_scan(peer)
    seq = peer.send_period(segments=[0, 1, 2, 4, 3, 5, 6, 7])
    dup = peer.send_period(segments=[0, 1, 2, 2, 3, 4, 5, 6, 7])
    assert [c for c in peer.answers(0.3) if c["ScanSeq"] in (seq, dup)] == []
    after, _ = faults_after_good_scan(peer)
    assert after["SegmentsOutOfOrder"] - before["SegmentsOutOfOrder"] == 2


def test_silent_lidar_stops_within_three_periods(firmware, peer):
    """The controller must stop the robot 3 control periods after the last complete scan. The
    bound allows one extra period for scheduling under software emulation (qemu TCG)."""
    before, _ = faults_after_good_scan(peer)
    last = peer.last_segment_sent
    deadline = last + 5 * PERIOD
    stop = None
    while time.monotonic() < deadline:
        r = peer.recv(deadline - time.monotonic())
        if r and r[0] == "WheelCommand":
            assert r[1]["StatusTimeoutStop"] == 1, "a command without a scan"
            stop = r
            break
    assert stop is not None, "no safety stop"
    name, c, t, _ = stop
    assert (c["LeftWheel"], c["RightWheel"], c["Action"]) == (0, 0, 255)
    waited = t - last
    assert 3 * PERIOD - 0.05 <= waited <= 4 * PERIOD, waited
    got = peer.command(1.0)
    assert got["ControllerStatus"]["Mode"] == 2
    # Repeated every period while the LIDAR stays silent, one timeout counted.
    again = peer.command(2 * PERIOD)
    assert again["WheelCommand"]["StatusTimeoutStop"] == 1
    assert again["ControllerFaults"]["TimeoutStops"] == before["TimeoutStops"] + 1
    after, status = faults_after_good_scan(peer)
    assert status["Mode"] == 1


def test_garbage_frames_are_dropped_and_counted(firmware, dbc, peer):
    _, before = faults_after_good_scan(peer)
    seg = dbc.get_message_by_name("LidarSegment")
    odo = dbc.get_message_by_name("Odometry")
    good_seg = bytearray(seg.encode(peer.segment_signals(1, 0, [1.0] * 24)))
    malformed = []
    malformed.append((0x200, bytes(good_seg[:7]), False, False))  # too short
    malformed.append((0x210, b"", False, False))  # empty
    malformed.append((0x7FF, bytes(8), False, False))  # unknown id
    malformed.append((0x123, bytes(range(8)), False, False))  # unknown id
    malformed.append((0x200, bytes(good_seg), True, False))  # extended id
    malformed.append((0x200, b"", False, True))  # remote frame
    bad = bytearray(good_seg)
    bad[1] = 0x89  # segment 9
    malformed.append((0x200, bytes(bad), False, False))
    bad[1] = 0x40  # segment count 4
    malformed.append((0x200, bytes(bad), False, False))
    odo_bytes = bytearray(odo.encode({"X": 0, "Y": 0, "Yaw": 0, "ScanSeq": 0}))
    odo_bytes[5:7] = (32000).to_bytes(2, "little")  # yaw 3.2 rad > pi
    malformed.append((0x210, bytes(odo_bytes), False, False))
    malformed.append((0x220, bytes([0, 0, 0, 0, 0, 0, 1, 0]), False, False))  # reserved bits
    for arbitration_id, data, extended, remote in malformed:
        peer.send_raw(arbitration_id, data, extended=extended, remote=remote)
    assert peer.answers(0.2) == []
    _, after = faults_after_good_scan(peer)
    assert after["FramesMalformed"] - before["FramesMalformed"] == len(malformed)
    assert firmware.proc.poll() is None


def test_flood_never_crashes_nor_commands_out_of_limits(firmware, dbc, peer):
    """Thousands of frames back to back: random garbage, random valid segments, good periods.
    Every command the controller sends meanwhile must decode and be within limits (checked in
    Peer.recv); it must still answer a good scan afterwards."""
    rng = random.Random(5)
    sent = 0
    good, answered = set(), []
    t0 = time.monotonic()
    for burst in range(20):
        for _ in range(200):
            kind = rng.random()
            if kind < 0.4:
                peer.send_raw(rng.choice([0x200, 0x210, 0x220, rng.randrange(0x800)]),
                              bytes(rng.randrange(256) for _ in range(rng.randrange(9))))
            else:
                seq, i = rng.randrange(256), rng.randrange(8)
                peer.send("LidarSegment", peer.segment_signals(
                    seq, i, [rng.uniform(0, 65) for _ in range(24)]))
            sent += 1
        good.add(peer.send_period(goal=(rng.uniform(-2, 2), rng.uniform(-2, 2)),
                                  pose=(0.0, 0.0, rng.uniform(-3.14, 3.14))))
        answered.extend(r[1] for r in peer.replies(0.002) if r[0] == "WheelCommand")
    elapsed = time.monotonic() - t0
    answered.extend(r[1] for r in peer.replies(0.3) if r[0] == "WheelCommand")
    commands = len(answered)
    # Random segments never make a scan: every command that is not a stop answers a good period.
    assert {c["ScanSeq"] for c in answered if c["Action"] != 255} <= good
    print(f"flood: {sent} frames + 20 periods in {elapsed:.2f} s, {commands} commands back")
    assert firmware.proc.poll() is None
    assert commands > 0
    faults_after_good_scan(peer)


def test_ctrl_c_sends_a_last_stop_and_writes_the_candump_log(demo_model, tmp_path, peer):
    from conftest import Firmware
    fw = Firmware(demo_model, tmp_path)
    peer.drain()
    seq = peer.send_period()
    assert peer.command_for(seq) is not None
    assert fw.stop() == 0, fw.log()
    last = peer.replies(0.3)
    commands = [r[1] for r in last if r[0] == "WheelCommand"]
    assert commands, "no last stop"
    assert (commands[-1]["LeftWheel"], commands[-1]["RightWheel"], commands[-1]["Action"]) == (0, 0, 255)
    assert "stopped:" in fw.log()
    # The log reads with python-can's candump (can-utils) log reader, both directions in it.
    frames = list(can.CanutilsLogReader(str(fw.candump)))
    ids = {m.arbitration_id for m in frames}
    assert {0x080, 0x081, 0x082, 0x200, 0x210, 0x220} <= ids, ids
    seg = [m for m in frames if m.arbitration_id == 0x200]
    assert len(seg) >= 8 and all(len(m.data) == 8 for m in seg)
