"""Closed loop over vcan0: `sim-host robot` (the TurtleBot3 in scenario (a)) and `firmware-demo`
(the policy), compared with the non-bus evaluation of the same model, seed and episodes quantised
exactly as the bus quantises: `trainer-host eval --bus-codec` runs firmware-demo's controller
in-process on the frames `sim-host robot` sends (ranges in whole mm, odometry and goal in their
bus units) and drives the world with its wheel command in 0.25 mrad/s. The bus itself then adds
nothing: every episode reaches the same goals in the same steps, and the two trajectory files are
identical byte for byte. The model is $TURTLENAV_MODEL, else runs/default/policy.postcard when
trained, else the committed trained model models/per-d2mqn-static.postcard. A second closed loop
runs the committed model on the state with motion (`--state history`: firmware-demo builds the 8
range changes from the scans it receives, no frame changes) in its own world, dynamic-robotis,
and a third the generalist (`--state motion`: firmware-demo carries the scan of 4 periods ago into
the present frame by the odometry it receives) among crowd's walkers, sensed by the LDS-02 the
generalist was trained with (`--scan lds02` on both sides: the robot pools its 460 noisy beams,
with their invalid returns, into the 24 ranges the bus carries).
"""
import collections
import csv
import io
import json
import os
import pathlib
import re
import subprocess
import time

import pytest

from conftest import IFACE, PROFILE, ROOT, SIM_HOST, TARGET, Firmware

EPISODES = int(os.environ.get("TURTLENAV_BUS_EPISODES", "10"))
SEED = 1
HISTORY_MODEL = ROOT / "models" / "per-d2mqn-dynamic-robotis-history.postcard"
HISTORY_SCENARIO = "dynamic-robotis"
HISTORY_EPISODES = int(os.environ.get("TURTLENAV_BUS_HISTORY_EPISODES", "4"))
GENERAL_MODEL = ROOT / "models" / "turtlenav-general.postcard"
TRAINER = pathlib.Path(os.environ.get("TURTLENAV_TRAINER_HOST", TARGET / PROFILE / "trainer-host"))
# The figures both reports have, by the same names (trainer_host::eval::EvalReport and
# sim_host::robot::BusFigures).
def shared_figures(bus, non_bus):
    """The names both reports have: the episode figures each flattens from one Rust struct
    (`sim_host::rollout::Figures`), and the scenario and seed; read from the reports, not listed."""
    shared = sorted(set(bus) & set(non_bus))
    assert {"episodes", "success_rate", "goals_per_episode", "completion_rate"} <= set(shared), shared
    return shared


@pytest.fixture(scope="module")
def model():
    if os.environ.get("TURTLENAV_MODEL"):
        return (pathlib.Path(os.environ["TURTLENAV_MODEL"]),
                os.environ.get("TURTLENAV_MODEL_KIND", "given"))
    trained = ROOT / "runs" / "default" / "policy.postcard"
    if trained.exists():
        return trained, "trained (runs/default)"
    return ROOT / "models" / "per-d2mqn-static.postcard", "trained (committed, models/README.md)"


def goals_per_episode(trajectory_csv):
    """Goals reached in each episode of a trajectory CSV (header names the columns): the
    `goal_reached` column where there is one, else the goal changes (a new goal follows each)."""
    goals, last = {}, {}
    for row in csv.DictReader(io.StringIO(trajectory_csv)):
        episode = int(row["episode"])
        goals.setdefault(episode, 0)
        if "goal_reached" in row:
            goals[episode] += int(row["goal_reached"])
        else:
            goal = (row["goal_x"], row["goal_y"])
            goals[episode] += episode in last and last[episode] != goal
            last[episode] = goal
    return [goals[e] for e in sorted(goals)]


def non_bus_eval(model_path, tmp_path, scenario, episodes, env_prefix, scan="paper"):
    """`trainer-host eval --bus-codec --json` report (a dict) and trajectory CSV: from the files
    run-bus-tests.sh wrote on the host ($<env_prefix>_REPORT and _TRAJECTORY: libtorch is slow to
    load in the emulated guest), else by running it here."""
    report = os.environ.get(f"{env_prefix}_REPORT")
    trajectory = os.environ.get(f"{env_prefix}_TRAJECTORY")
    if not (report and trajectory and pathlib.Path(report).exists()):
        if not TRAINER.exists():
            pytest.fail(f"{TRAINER} not built and no {env_prefix}_REPORT")
        report, trajectory = tmp_path / "eval.json", tmp_path / "eval.csv"
        with open(report, "w") as out:
            subprocess.run(
                [str(TRAINER), "eval", "--model", str(model_path), "--scenario", scenario,
                 "--seed", str(SEED), "--episodes", str(episodes), "--bus-codec", "--json",
                 "--scan", scan, "--trajectory", str(trajectory)],
                check=True, stdout=out)
    figures = json.loads(pathlib.Path(report).read_text())
    assert figures["path"] == "int8-bus-codec", figures
    assert (figures["episodes"], figures["scenario"]) == (episodes, scenario), figures
    assert figures["scan"]["beams"] == {"paper": 0, "lds02": 460}[scan], figures
    return figures, pathlib.Path(trajectory).read_text()


def test_closed_loop_matches_non_bus_eval(model, tmp_path):
    model_path, kind = model
    closed_loop(model_path, kind, tmp_path, "static", EPISODES, "TURTLENAV_EVAL")


def test_closed_loop_on_the_state_with_motion(tmp_path):
    """The same identity for a model on the 36-value state with motion, in a world that moves."""
    closed_loop(HISTORY_MODEL, "trained (committed, --state history)", tmp_path,
                HISTORY_SCENARIO, HISTORY_EPISODES, "TURTLENAV_HISTORY_EVAL")


def test_closed_loop_of_the_generalist(tmp_path):
    """The same identity for the generalist, on the 52-value state with others' motion, with the
    LDS-02's beams pooled on the robot's side."""
    closed_loop(GENERAL_MODEL, "trained (committed, the generalist, --state motion)", tmp_path,
                "crowd", HISTORY_EPISODES, "TURTLENAV_GENERAL_EVAL", scan="lds02")


def closed_loop(model_path, kind, tmp_path, scenario, episodes, env_prefix, scan="paper"):
    """`sim-host robot` against firmware-demo over vcan0 equals `trainer-host eval --bus-codec`:
    figures, goals of every episode, and the trajectory file byte for byte."""
    expected, eval_trajectory = non_bus_eval(model_path, tmp_path, scenario, episodes, env_prefix,
                                             scan)
    eval_goals = goals_per_episode(eval_trajectory)
    fw = Firmware(model_path, tmp_path)
    trajectory, report = tmp_path / "bus-trajectory.csv", tmp_path / "bus.json"
    try:
        robot = subprocess.run(
            [str(SIM_HOST), "robot", "--iface", IFACE, "--scenario", scenario, "--seed", str(SEED),
             "--episodes", str(episodes), "--clock", "lock-step", "--trajectory", str(trajectory),
             "--report", str(report), "--scan", scan],
            capture_output=True, text=True, timeout=600)
    finally:
        rc = fw.stop()
    assert robot.returncode == 0, robot.stderr
    assert rc == 0, fw.log()
    got = json.loads(report.read_text())
    shared = shared_figures(got, expected)
    print(f"model: {model_path} ({kind})")
    print(f"non-bus: {json.dumps({k: expected[k] for k in shared})}")
    print(f"bus:     {json.dumps({k: got[k] for k in shared})}")
    print(f"latency: {got['latency_us']}")
    assert got["missed_commands"] == 0, got
    assert got["success_rate"] == expected["success_rate"], "the bus changed the success rate"
    bus_goals = [e["goals"] for e in got["per_episode"]]
    assert len(bus_goals) == len(eval_goals) == episodes
    assert sum(bus_goals) / episodes == pytest.approx(got["goals_per_episode"])
    assert sum(eval_goals) / episodes == pytest.approx(expected["goals_per_episode"])
    print(f"goals per episode, non-bus {eval_goals}, bus {bus_goals}")
    assert sum(bus_goals) > 0, "no goal reached"
    assert bus_goals == eval_goals, "the bus changed an episode"
    assert {k: got[k] for k in shared} == {k: expected[k] for k in shared}, \
        "the bus changed the figures"
    assert goals_per_episode(trajectory.read_text()) == bus_goals
    assert trajectory.read_text() == eval_trajectory, "the bus changed a path"
    # The firmware used every scan: no fault on a clean bus.
    log = fw.log()
    assert "dropped 0 " in log and "malformed frames 0" in log, log
    assert len(trajectory.read_text().splitlines()) > episodes


def run_robot(tmp_path, model_path, *args, timeout=120):
    """`sim-host robot` against firmware-demo; its JSON report (sim_host::robot::BusFigures)."""
    fw = Firmware(model_path, tmp_path)
    report = tmp_path / "robot.json"
    try:
        robot = subprocess.run([str(SIM_HOST), "robot", "--iface", IFACE, "--report", str(report),
                                *args], capture_output=True, text=True, timeout=timeout)
    finally:
        rc = fw.stop()
    assert rc == 0, fw.log()
    assert robot.returncode == 0, robot.stderr
    return json.loads(report.read_text())


def test_real_time_clock_paces_at_the_control_period(model, tmp_path):
    model_path, _ = model
    t0 = time.monotonic()
    figures = run_robot(tmp_path, model_path, "--scenario", "static", "--max-steps", "10",
                        "--clock", "real-time")
    elapsed = time.monotonic() - t0
    assert [e["steps"] for e in figures["per_episode"]] == [10], figures
    assert figures["missed_commands"] == 0, figures
    # 10 periods of 0.2 s of wall time at least (the robot waits out every period).
    assert elapsed >= 10 * 0.2, elapsed


def test_readme_demo_runs(model, tmp_path, dbc):
    """The README's `tools/vcan/demo.sh`, its bus part (the host part builds and renders); its
    candump log is frames of the DBC, each line decoding, both sides' messages in it."""
    model_path, _ = model
    out = ROOT / "target" / "vcan-demo"
    out.mkdir(parents=True, exist_ok=True)
    done = subprocess.run([str(ROOT / "tools/vcan/demo.sh"), "--inside", "--model", str(model_path),
                           "--clock", "lock-step", "--episodes", "1"],
                          capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    assert "robot/bus: episodes 1" in done.stdout
    assert len((out / "trajectory.csv").read_text().splitlines()) > 2
    lines = (out / "bus.log").read_text().splitlines()
    seen = collections.Counter()
    for line in lines:
        # `candump -L`: (seconds.micros) iface ID#DATA, the id 3 hex digits, the data 0-8 bytes.
        m = re.fullmatch(r"\((\d+\.\d{6})\) (\w+) ([0-9A-F]{3})#((?:[0-9A-F]{2}){0,8})", line)
        assert m, f"not a candump -L line: {line!r}"
        assert m.group(2) == IFACE
        message = dbc.get_message_by_frame_id(int(m.group(3), 16))
        message.decode(bytes.fromhex(m.group(4)))  # raises on a frame the DBC does not describe
        seen[message.name] += 1
    # The robot's side (scan, odometry, goal) and the controller's answers, every period.
    for name in ("LidarSegment", "Odometry", "Goal", "WheelCommand", "ControllerStatus"):
        assert seen[name] > 0, f"no {name} in bus.log: {dict(seen)}"
    assert seen["LidarSegment"] >= seen["WheelCommand"], dict(seen)
