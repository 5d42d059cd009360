"""`trainer-host train` writes TensorBoard event files beside metrics.csv that TensorBoard's own
reader reads back as metrics.csv's columns, for a plain run and for a run killed and resumed.

The binary is `$TURTLENAV_TRAINER_HOST`, default `target/debug/trainer-host` in the repository
(`cargo build -p trainer-host`). The mapping of tags to columns is the one documented in
`trainer-host/src/tensorboard.rs`, written out again here from metrics.csv alone.
"""

import csv
import math
import os
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
from tensorboard.backend.event_processing import event_accumulator

REPO = Path(__file__).resolve().parents[2]
TRAINER_HOST = Path(
    os.environ.get("TURTLENAV_TRAINER_HOST", REPO / "target" / "debug" / "trainer-host")
)

TAGS = [
    "charts/episodic_return",
    "charts/episodic_length",
    "charts/goals",
    "charts/success",
    "charts/epsilon",
    "charts/beta",
    "losses/td_loss",
    "losses/abs_td",
    "charts/SPS",
]

# A few short PER-D2MQN episodes: the first ones run before the buffer holds a batch (NaN
# losses), later ones learn.
TINY = [
    "--scenario", "static", "--algo", "per-d2mqn", "--seed", "2",
    "--buffer-size", "20000", "--max-steps", "60", "-q",
]  # fmt: skip


def binary() -> str:
    if not TRAINER_HOST.is_file():
        pytest.fail(f"no trainer-host at {TRAINER_HOST}: cargo build -p trainer-host")
    return str(TRAINER_HOST)


def trainer_host(*args):
    return subprocess.run([binary(), *args], check=True, capture_output=True, text=True)


def metrics_rows(run: Path):
    with open(run / "metrics.csv", newline="") as f:
        return list(csv.DictReader(f))


def expected_series(rows):
    """Each tag's (step, value) points from metrics.csv's rows, as float32."""
    series = {tag: [] for tag in TAGS}
    previous_wall = 0.0
    for row in rows:
        step = int(row["train/total_steps"])
        steps = int(row["train/steps"])
        wall = float(row["time/wall_s"])
        values = {
            "charts/episodic_return": float(row["train/reward"]),
            "charts/episodic_length": steps,
            "charts/goals": int(row["train/goals"]),
            "charts/success": 0.0 if int(row["train/collision"]) else 1.0,
            "charts/epsilon": float(row["train/epsilon"]),
            "charts/beta": float(row["train/beta"]),
            "losses/td_loss": float(row["loss/mean"]),
            "losses/abs_td": float(row["loss/abs_td"]),
            # Steps per second over the episode; none where the CSV's millisecond wall times
            # do not move.
            "charts/SPS": steps / (wall - previous_wall) if wall > previous_wall else math.nan,
        }
        previous_wall = wall
        for tag, value in values.items():
            # NaN losses (no update in the episode) and an unmeasurable SPS have no point.
            if not math.isnan(value):
                series[tag].append((step, float(np.float32(value))))
    return series


def tensorboard_series(run: Path):
    accumulator = event_accumulator.EventAccumulator(
        str(run), size_guidance={event_accumulator.SCALARS: 0}
    )
    accumulator.Reload()
    assert accumulator.file_version == 2.0  # "brain.Event:2"
    return {
        tag: [(e.step, e.value) for e in accumulator.Scalars(tag)]
        for tag in accumulator.Tags()["scalars"]
    }


def event_files(run: Path):
    return sorted(p.name for p in run.iterdir() if "tfevents" in p.name)


def assert_events_equal_metrics(run: Path, episodes: int):
    rows = metrics_rows(run)
    assert [int(r["episode"]) for r in rows] == list(range(episodes))
    want = expected_series(rows)
    got = tensorboard_series(run)
    assert sorted(got) == sorted(TAGS)
    for tag in TAGS:
        assert got[tag] == want[tag], tag
    # Some episodes before learning starts, some after: both loss cases are exercised.
    assert 0 < len(got["losses/td_loss"]) < episodes
    assert len(got["charts/episodic_return"]) == episodes


def test_event_files_read_back_as_metrics_csv(tmp_path):
    run = tmp_path / "run"
    trainer_host("train", "--episodes", "8", "--out", str(run), *TINY)
    assert len(event_files(run)) == 1
    assert_events_equal_metrics(run, 8)


def test_a_killed_and_resumed_run_reads_back_as_its_metrics_csv(tmp_path):
    run = tmp_path / "killed"
    args = ["train", "--episodes", "24", "--checkpoint-every", "3", "--out", str(run), *TINY]
    child = subprocess.Popen([binary(), *args])
    deadline = time.monotonic() + 120
    # Kill after a checkpoint (every 3 episodes) with rows after it, which the resume drops.
    while time.monotonic() < deadline and child.poll() is None:
        if (run / "metrics.csv").exists() and len(metrics_rows(run)) >= 10:
            break
        time.sleep(0.002)
    child.send_signal(signal.SIGKILL)
    assert child.wait() != 0, "the run finished before it was killed"
    assert (run / "checkpoint.safetensors").exists()

    trainer_host("train", "--out", str(run), "--resume", "-q")
    assert len(event_files(run)) == 1
    assert_events_equal_metrics(run, 24)

    # Extending the finished run appends to the same series.
    trainer_host("train", "--out", str(run), "--resume", "--episodes", "27", "-q")
    assert len(event_files(run)) == 1
    assert_events_equal_metrics(run, 27)
