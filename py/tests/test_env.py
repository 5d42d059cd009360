"""The single environment: Gymnasium's checker, seeding, info, errors, pictures."""

from __future__ import annotations

import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import turtlenav

SCENARIOS = turtlenav.builtin_scenarios()


def test_every_builtin_scenario_has_a_camel_case_id() -> None:
    assert SCENARIOS == ["static", "dynamic", "complex", "dynamic-robotis", "crowd", "drawn",
                         "people", "people-invisible", "general", "rooms", "open"]
    assert turtlenav.env_id("dynamic-robotis") == "turtlenav/DynamicRobotis-v0"
    assert turtlenav.env_id("general") == "turtlenav/General-v0"
    assert turtlenav.env_id("people-invisible") == "turtlenav/PeopleInvisible-v0"
    assert {turtlenav.env_id(s) for s in SCENARIOS} <= set(gymnasium.registry)


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_check_env_passes_without_a_warning(scenario: str) -> None:
    env = gymnasium.make(turtlenav.env_id(scenario), render_mode="rgb_array")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # any checker warning fails the test
        check_env(env.unwrapped)


def rollout(env: gymnasium.Env, seed: int, actions: np.ndarray) -> list:
    """Observations and rewards of `actions`, resetting (without a seed) when an episode ends."""
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for a in actions:
        obs, reward, terminated, truncated, _ = env.step(int(a))
        out.append((obs, reward, terminated, truncated))
        if terminated or truncated:
            out.append(env.reset()[0])
    return out


def same(a: list, b: list) -> bool:
    return len(a) == len(b) and all(
        np.array_equal(x, y) if isinstance(x, np.ndarray) else
        np.array_equal(x[0], y[0]) and x[1:] == y[1:]
        for x, y in zip(a, b)
    )


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_same_seed_same_episodes_across_resets(scenario: str) -> None:
    actions = np.random.default_rng(0).integers(0, 5, 1200)
    first = rollout(turtlenav.make(scenario), 11, actions)
    again = rollout(turtlenav.make(scenario), 11, actions)
    other = rollout(turtlenav.make(scenario), 12, actions)
    assert sum(1 for x in first if isinstance(x, np.ndarray)) >= 3, "want several episodes"
    assert same(first, again)
    assert not same(first, other)


def test_reset_without_seed_goes_on_to_the_next_episode() -> None:
    env = turtlenav.make("static")
    first, _ = env.reset(seed=5)
    second, _ = env.reset()
    assert env.run_seed == 5
    # Noise differs between episodes, so the first scans differ.
    assert not np.array_equal(first, second)
    again, _ = env.reset(seed=5)
    assert np.array_equal(first, again)
    # Never seeded: each environment draws its own run seed from the OS.
    assert turtlenav.make("static").run_seed != turtlenav.make("static").run_seed


def test_info_holds_the_reward_terms_and_pose() -> None:
    env = turtlenav.make("dynamic")
    yaw_scale = env.params["yaw_scale"]
    obs, info = env.reset(seed=3)
    assert info["step"] == 0 and info["goals"] == 0
    assert info["goal_distance"] == pytest.approx(float(obs[24]))
    rng = np.random.default_rng(1)
    seen_terminal = False
    for _ in range(3000):
        obs, reward, terminated, truncated, info = env.step(int(rng.integers(0, 5)))
        shaped = yaw_scale * info["reward_yaw"] * info["reward_distance"]
        total = shaped + info["reward_obstacle"] + info["reward_terminal"]
        assert reward == pytest.approx(total, rel=1e-5, abs=1e-4)
        assert info["collision"] == terminated
        if info["collision"] or info["goal_reached"]:
            seen_terminal = True
            assert info["reward_terminal"] in (env.params["goal_reward"], env.params["collision_reward"])
        assert env.observation_space.contains(obs)
        if terminated or truncated:
            obs, info = env.reset()
    assert seen_terminal


def test_bad_input_gets_a_clear_error() -> None:
    env = turtlenav.make("static")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action 5 is not one of 0..5"):
        env.step(5)
    with pytest.raises(ValueError, match="action -1"):
        env.step(-1)
    env.step(np.int64(2))  # NumPy integers are actions too
    with pytest.raises(ValueError, match="nowhere"):
        turtlenav.make("nowhere")
    with pytest.raises(ValueError, match="unknown field `max_step`"):
        turtlenav.make("static", max_step=10)
    with pytest.raises(ValueError, match="max_steps must be > 0"):
        turtlenav.make("static", max_steps=0)
    with pytest.raises(ValueError, match="render_mode"):
        turtlenav.make("static", render_mode="human")


def test_env_params_reach_the_simulator() -> None:
    env = turtlenav.make("static", max_steps=7, scan={"noise_sd": 0.0}, goal_reward=1.0)
    assert env.params["goal_reward"] == 1.0
    env.reset(seed=0)
    truncated = False
    for step in range(7):
        _, _, terminated, truncated, info = env.step(4)  # circling in place never collides
        assert not terminated and info["step"] == step + 1
    assert truncated
    # Noise off: the same pose reads the same ranges in every episode.
    a, _ = env.reset(seed=1)
    b, _ = env.reset(seed=2)
    assert np.array_equal(a[:24], b[:24])


def test_sensor_presets_and_drive_options_are_accepted() -> None:
    # docs/SPEC.md section 22: a preset by name, or a table of ScanModel / DriveModel fields.
    for preset, beams in [("paper", 0), ("lds01", 360), ("lds02", 460)]:
        env = turtlenav.make("static", scan=preset, drive={"command_latency": 1})
        assert env.params["scan"]["beams"] == beams
        assert env.params["drive"]["command_latency"] == 1
        obs, start = env.reset(seed=0)
        assert obs.shape == (28,) and np.all(np.isfinite(obs))
        # The first period holds the episode's initial stop; the second drives.
        _, _, _, _, first = env.step(2)
        assert (first["x"], first["y"]) == (start["x"], start["y"])
        _, _, _, _, second = env.step(2)
        assert second["x"] > first["x"]
    env = turtlenav.make("static", scan={"beams": 360, "invalid_rate": 0.5, "invalid_value": "nan"})
    for _ in range(20):
        obs, *_ = env.step(4)
        assert np.all(np.isfinite(obs[:24])) and np.all(obs[:24] <= 3.5)
    with pytest.raises(ValueError, match="unknown scan preset"):
        turtlenav.make("static", scan="lds03")
    with pytest.raises(ValueError, match="scan.beams"):
        turtlenav.make("static", scan={"beams": 10})
    with pytest.raises(ValueError, match="command_latency"):
        turtlenav.make("static", drive={"command_latency": 99})


def test_info_reports_the_sensed_pose_for_the_state_with_motion() -> None:
    # Without drift the sensed pose is the true one; with it they part, and the state with
    # others' motion (52 values) is built from the sensed one, as on a robot.
    env = turtlenav.make("crowd")
    _, info = env.reset(seed=3)
    assert (info["odom_x"], info["odom_y"], info["odom_yaw"]) == (info["x"], info["y"], info["yaw"])
    env = turtlenav.make("crowd", drive={"odom_noise_trans": 0.05, "odom_noise_rot": 0.05})
    obs, info = env.reset(seed=3)
    history = turtlenav.StateHistory("motion")
    assert history.layout == "motion"
    state = history.push(obs, info["odom_x"], info["odom_y"], info["odom_yaw"])
    assert state.shape == (52,) and np.all(state[28:] == 0.0)
    parted = False
    for _ in range(30):
        obs, _, terminated, truncated, info = env.step(2)
        state = history.push(obs, info["odom_x"], info["odom_y"], info["odom_yaw"])
        assert state.shape == (52,) and np.all(np.abs(state[28:]) <= 0.5)
        parted |= (info["odom_x"], info["odom_y"]) != (info["x"], info["y"])
        if terminated or truncated:
            break
    assert parted, "odometry with drift never left the true pose"
    with pytest.raises(ValueError, match="motion"):
        turtlenav.StateHistory("motions")


def test_the_state_with_the_last_commands_holds_the_actions_stepped() -> None:
    env = turtlenav.make("crowd", state="motion-commands")
    obs, _ = env.reset(seed=3)
    assert obs.shape == (56,) and env.observation_space.contains(obs)
    assert np.all(obs[52:] == 0.0)
    for action in [0, 4, 3]:
        obs, *_ = env.step(action)
    assert obs[52:].tolist() == [0.5, 1.0, -1.0, 0.0]  # newest first
    assert env.observation_space.contains(obs)
    obs, _ = env.reset(seed=4)
    assert np.all(obs[52:] == 0.0)


def test_render_shows_the_world() -> None:
    env = turtlenav.make("complex", render_mode="rgb_array", render_size=200)
    env.reset(seed=0)
    picture = env.render()
    assert picture.shape == (200, 200, 3) and picture.dtype == np.uint8
    assert len(np.unique(picture.reshape(-1, 3), axis=0)) > 5  # walls, cylinders, robot, rays
    for _ in range(20):
        env.step(0)
    assert not np.array_equal(picture, env.render())  # the robot and the walkers moved
    with pytest.warns(UserWarning, match="render_mode"):
        assert turtlenav.make("static").render() is None
    assert turtlenav.make("static").render(mode="rgb_array").shape == (400, 400, 3)
