"""`turtlenav.Policy`: the robot's integer runtime from Python, checked against trainer-host eval."""

from __future__ import annotations

import csv
import subprocess
from pathlib import Path

import numpy as np
import pytest

import turtlenav

EVAL_SEED = 0xE7A1  # sim-host's rollout::EVAL_SEED: eval episode k of seed s is episode k of s ^ it


def test_greedy_rollout_reproduces_trainer_host_eval(tmp_path: Path, trainer_host: Path, model: Path) -> None:
    episodes, seed = 3, 1
    trajectory = tmp_path / "eval.csv"
    subprocess.run(
        [trainer_host, "eval", "--model", model, "--scenario", "static", "--seed", str(seed),
         "--episodes", str(episodes), "--trajectory", trajectory],
        check=True, capture_output=True,
    )
    with trajectory.open() as f:
        rows = list(csv.DictReader(f))
    policy = turtlenav.Policy.load(model)
    env = turtlenav.make("static")
    ours = []
    obs, _ = env.reset(seed=seed ^ EVAL_SEED)
    for episode in range(episodes):
        if episode:
            obs, _ = env.reset()
        done = False
        while not done:
            action = int(policy.act(obs)[0])
            obs, reward, terminated, truncated, info = env.step(action)
            done = terminated or truncated
            ours.append((episode, info["step"], np.float32(info["x"]), np.float32(info["y"]), np.float32(reward)))
    step_rows = [r for r in rows if int(r["step"]) > 0]
    assert len(step_rows) == len(ours) > episodes
    for r, (episode, step, x, y, reward) in zip(step_rows, ours):
        assert (int(r["episode"]), int(r["step"])) == (episode, step)
        # The CSV holds f32 values printed to round-trip exactly.
        assert (np.float32(r["x"]), np.float32(r["y"]), np.float32(r["reward"])) == (x, y, reward)


def test_batch_actions_are_the_argmax_of_q(model: Path) -> None:
    policy = turtlenav.Policy.load(model)
    assert policy.head_kind == "dueling"
    assert policy.control_period == pytest.approx(0.2)
    envs = turtlenav.make_vec("static", num_envs=16)
    states, _ = envs.reset(seed=4)
    actions = policy.act(states)
    q = policy.q_values(states)
    assert actions.shape == (16,) and actions.dtype == np.int64
    assert q.shape == (16, 5)
    assert np.array_equal(actions, np.argmax(q, axis=1))
    assert np.array_equal(policy.act(states[3]), actions[3:4])


def test_bad_model_files_are_refused(tmp_path: Path, model: Path) -> None:
    good = model.read_bytes()
    flipped = bytearray(good)
    flipped[len(good) // 2] ^= 0x40
    bad = tmp_path / "flipped.postcard"
    bad.write_bytes(bytes(flipped))
    with pytest.raises(ValueError, match=r"flipped.postcard: not a usable model: .*checksum"):
        turtlenav.Policy.load(bad)
    with pytest.raises(ValueError, match="not a usable model"):
        turtlenav.Policy.from_bytes(good[:-3])
    with pytest.raises(ValueError, match="magic"):
        turtlenav.Policy.from_bytes(b"ELF\x7f" + good[4:])
    with pytest.raises(OSError, match="missing.postcard"):
        turtlenav.Policy.load(tmp_path / "missing.postcard")


def test_bad_states_are_refused(model: Path) -> None:
    policy = turtlenav.Policy.load(model)
    with pytest.raises(ValueError, match=r"shape \(n, 28\)"):
        policy.act(np.zeros((2, 27), dtype=np.float32))
    with pytest.raises(ValueError, match="float32"):
        policy.act(np.zeros((2, 28), dtype=np.float64))


def test_a_state_of_the_other_layout_is_refused(model: Path) -> None:
    """A model records the state it was trained on; the other layout's states are refused, named."""
    paper = turtlenav.Policy.load(model)
    assert paper.state_layout == "paper"
    history_model = Path(__file__).resolve().parents[2] / "models" / "per-d2mqn-dynamic-robotis-history.postcard"
    history = turtlenav.Policy.load(history_model)
    assert history.state_layout == "history"
    with pytest.raises(ValueError, match=r"takes the history \(36 values\) state: .*\(n, 36\)"):
        history.act(np.zeros((1, 28), dtype=np.float32))
    with pytest.raises(ValueError, match=r"takes the paper \(28 values\) state"):
        paper.act(np.zeros(36, dtype=np.float32))
    states = np.zeros((3, 36), dtype=np.float32)
    states[:, :24] = 3.5
    assert history.act(states).shape == (3,)
    assert history.q_values(states).shape == (3, 5)


def test_state_history_reproduces_trainer_host_eval_of_a_history_model(tmp_path: Path, trainer_host: Path) -> None:
    """`StateHistory` + `Policy` in Python drive the same episodes as `trainer-host eval` of a model on
    the state with motion (the history started over at every reset, as the trainer does)."""
    model = Path(__file__).resolve().parents[2] / "models" / "per-d2mqn-dynamic-robotis-history.postcard"
    episodes, seed = 2, 1
    trajectory = tmp_path / "eval.csv"
    subprocess.run(
        [trainer_host, "eval", "--model", model, "--scenario", "dynamic-robotis", "--seed", str(seed),
         "--episodes", str(episodes), "--max-steps", "150", "--trajectory", trajectory],
        check=True, capture_output=True,
    )
    with trajectory.open() as f:
        rows = [r for r in csv.DictReader(f) if int(r["step"]) > 0]
    policy = turtlenav.Policy.load(model)
    history = turtlenav.StateHistory()
    assert history.layout == policy.state_layout == "history"
    env = turtlenav.make("dynamic-robotis", max_steps=150)
    ours, moved = [], 0
    obs, info = env.reset(seed=seed ^ EVAL_SEED)
    for episode in range(episodes):
        if episode:
            obs, info = env.reset()
        history.reset()
        done = False
        while not done:
            state = history.push(obs, info["x"], info["y"], info["yaw"])
            moved += bool(np.any(state[28:] != 0))
            obs, reward, terminated, truncated, info = env.step(int(policy.act(state)[0]))
            done = terminated or truncated
            ours.append((episode, info["step"], np.float32(info["x"]), np.float32(info["y"])))
    assert moved > 0
    assert len(rows) == len(ours) > episodes
    for r, (episode, step, x, y) in zip(rows, ours):
        assert (int(r["episode"]), int(r["step"])) == (episode, step)
        assert (np.float32(r["x"]), np.float32(r["y"])) == (x, y)
    with pytest.raises(ValueError, match="unknown state layout"):
        turtlenav.StateHistory("scans")


@pytest.mark.parametrize("model_name,scan", [
    ("per-d2mqn-static.postcard", "lds01"),
    ("turtlenav-general.postcard", "lds02"),
    ("turtlenav-general.postcard", "paper"),
])
def test_act_scan_gives_the_simulators_state_and_action_on_a_raw_scan(model_name: str, scan: str) -> None:
    """A raw LaserScan (the simulator's beams: 360 of the LDS-01, 460 of the LDS-02 with its
    invalid returns as NaN, or the paper's 24 rays), the odometry pose and the goal, through
    `Policy.act_scan` (policy-core's pooling and state, as the ROS 2 node): the simulator's own
    observation bit for bit, and the action `act` takes on it."""
    model = Path(__file__).resolve().parents[2] / "models" / model_name
    policy = turtlenav.Policy.load(model)
    env = turtlenav.make("crowd", scan=scan, max_steps=120)
    layout = policy.state_layout
    ours = turtlenav.StateHistory(layout) if layout != "paper" else None
    theirs = turtlenav.StateHistory(layout) if layout != "paper" else None
    obs, info = env.reset(seed=3)
    beams = {"paper": 24, "lds01": 360, "lds02": 460}[scan]
    steps, no_return = 0, 0
    done = False
    while not done:
        s = env.unwrapped.scan()
        assert s["ranges"].shape == (beams,) and s["ranges"].dtype == np.float32
        no_return += int(np.sum(~np.isfinite(s["ranges"])))
        pose = (info["odom_x"], info["odom_y"], info["odom_yaw"])
        action, (v, w), state = policy.act_scan(s["ranges"], s["angle_min"], s["angle_increment"],
                                                pose, s["goal"], history=ours)
        expected = theirs.push(obs, *pose) if theirs else obs
        assert state.tobytes() == expected.tobytes(), f"step {steps}"
        assert action == int(policy.act(expected)[0])
        assert v == pytest.approx(0.15, abs=0.01) and abs(w) <= 1.5 + 1e-6
        obs, _, terminated, truncated, info = env.step(action)
        done = terminated or truncated
        steps += 1
    assert steps > 10
    if scan == "lds02":
        assert no_return > 0, "the LDS-02's invalid returns reached act_scan"


def test_act_scan_refuses_what_it_cannot_use() -> None:
    models = Path(__file__).resolve().parents[2] / "models"
    general = turtlenav.Policy.load(models / "turtlenav-general.postcard")
    ranges = np.full(360, 2.0, dtype=np.float32)
    step = float(2 * np.pi / 360)
    with pytest.raises(ValueError, match="takes the motion"):
        general.act_scan(ranges, 0.0, step, (0.0, 0.0, 0.0), (1.0, 0.0))
    with pytest.raises(ValueError, match="history builds the history"):
        general.act_scan(ranges, 0.0, step, (0.0, 0.0, 0.0), (1.0, 0.0),
                         history=turtlenav.StateHistory("history"))
    with pytest.raises(ValueError, match="cannot be pooled"):
        general.act_scan(ranges[:10], 0.0, step, (0.0, 0.0, 0.0), (1.0, 0.0),
                         history=turtlenav.StateHistory("motion"))


def test_the_env_gives_every_layouts_state_so_act_takes_every_model() -> None:
    """`make(..., state=policy.state_layout)`: the generalist (52 values) acts on the env's
    observations directly, the same states a StateHistory fed by hand builds, in the env's space."""
    from gymnasium.utils.env_checker import check_env

    models = Path(__file__).resolve().parents[2] / "models"
    policy = turtlenav.Policy.load(models / "turtlenav-general.postcard")
    env = turtlenav.make("crowd", state=policy.state_layout, max_steps=60)
    raw = turtlenav.make("crowd", max_steps=60)
    history = turtlenav.StateHistory(policy.state_layout)
    assert env.observation_space.shape == (52,)
    obs, _ = env.reset(seed=5)
    base, info = raw.reset(seed=5)
    done = False
    while not done:
        expected = history.push(base, info["odom_x"], info["odom_y"], info["odom_yaw"])
        assert obs.tobytes() == expected.tobytes()
        assert env.observation_space.contains(obs)
        action = int(policy.act(obs)[0])
        obs, _, terminated, truncated, _ = env.step(action)
        base, _, _, _, info = raw.step(action)
        done = terminated or truncated
    check_env(turtlenav.make("static", state="history"), skip_render_check=True)
    with pytest.raises(ValueError, match="state must be one of"):
        turtlenav.make("static", state="scans")
