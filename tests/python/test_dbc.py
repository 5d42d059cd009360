"""The DBC and the Rust codec agree: the golden frames the Rust tests decode are what cantools
makes of the DBC today (the other direction, Rust-made frames decoded by cantools, is checked on
every frame the controller sends: conftest.Peer.recv)."""
import pathlib
import subprocess
import sys

import cantools

ROOT = pathlib.Path(__file__).resolve().parents[2]


def test_golden_frames_match_the_dbc():
    out = subprocess.run([sys.executable, str(ROOT / "tools/can/make-golden.py")], check=True,
                         capture_output=True, text=True).stdout
    assert out == (ROOT / "tools/can/golden-frames.txt").read_text()


def test_dbc_is_classic_can_11_bit_little_endian(dbc):
    assert {m.name for m in dbc.messages} == {
        "WheelCommand", "ControllerStatus", "ControllerFaults", "LidarSegment", "Odometry", "Goal"}
    for m in dbc.messages:
        assert not m.is_extended_frame and m.frame_id < 0x800 and m.length == 8
        assert not m.is_fd
        used = 0
        for s in m.signals:
            assert s.byte_order == "little_endian"
            bits = ((1 << s.length) - 1) << s.start
            assert used & bits == 0, f"{m.name}.{s.name} overlaps"
            used |= bits
        assert used == (1 << 64) - 1, f"{m.name} has unnamed bits"
    ranges = [s for s in dbc.get_message_by_name("LidarSegment").signals if s.name.startswith("Range")]
    assert all(s.unit == "m" and s.scale == 0.001 for s in ranges)
