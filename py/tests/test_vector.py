"""The vector env against Gymnasium's own SyncVectorEnv of single envs: same seeds, same results."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv

import turtlenav


def run(envs: gymnasium.vector.VectorEnv, seed: int, actions: np.ndarray) -> list:
    out = [envs.reset(seed=seed)]
    out.extend(envs.step(a) for a in actions)
    return out


def assert_same(ours: list, theirs: list) -> None:
    for k, (a, b) in enumerate(zip(ours, theirs)):
        for x, y in zip(a[:-1], b[:-1]):
            assert np.array_equal(x, y), f"call {k}"
        info_a, info_b = a[-1], b[-1]
        assert info_a.keys() == info_b.keys(), f"call {k}"
        for key in info_a:
            assert np.array_equal(info_a[key], info_b[key]), f"call {k}, info {key}"
            assert info_a[key].dtype == info_b[key].dtype, f"call {k}, info {key}"


@pytest.mark.parametrize("scenario", ["static", "complex"])
def test_matches_sync_vector_env_through_autoresets(scenario: str) -> None:
    n = 4
    actions = np.random.default_rng(2).integers(0, 5, (700, n))
    ours = turtlenav.make_vec(scenario, num_envs=n, threads=2)
    theirs = SyncVectorEnv([lambda: turtlenav.make(scenario) for _ in range(n)])
    assert ours.metadata["autoreset_mode"] == theirs.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    a, b = run(ours, 7, actions), run(theirs, 7, actions)
    ended = sum(int(np.sum(t | u)) for _, _, t, u, _ in a[1:])
    assert ended >= 2 * n, "the random policy should end several episodes (autoresets covered)"
    assert_same(a, b)
    # A second seedless reset goes on to the next episodes in both.
    assert_same([ours.reset()], [theirs.reset()])


def test_thread_count_does_not_change_results() -> None:
    actions = np.random.default_rng(3).integers(0, 5, (300, 5))
    one = run(turtlenav.make_vec("dynamic", num_envs=5, threads=1), 1, actions)
    three = run(turtlenav.make_vec("dynamic", num_envs=5, threads=3), 1, actions)
    assert_same(one, three)


def test_spaces_and_registration() -> None:
    envs = gymnasium.make_vec("turtlenav/Static-v0", num_envs=3, vectorization_mode="vector_entry_point")
    assert isinstance(envs.unwrapped, turtlenav.TurtleNavVectorEnv)
    assert envs.single_observation_space == turtlenav.make("static").observation_space
    assert envs.action_space.shape == (3,)
    obs, _ = envs.reset(seed=0)
    assert obs.shape == (3, 28) and obs.dtype == np.float32
    assert envs.observation_space.contains(obs)
    obs, rewards, terminated, truncated, info = envs.step(envs.action_space.sample())
    assert rewards.dtype == np.float64 and terminated.dtype == np.bool_


def test_bad_actions_are_refused() -> None:
    envs = turtlenav.make_vec("static", num_envs=2)
    envs.reset(seed=0)
    with pytest.raises(ValueError, match="1 actions for 2 environments"):
        envs._sim.step(np.array([1], dtype=np.int64))
    with pytest.raises(ValueError, match="action 9"):
        envs.step([0, 9])
    with pytest.raises(ValueError, match="at least 1"):
        turtlenav.make_vec("static", num_envs=0)
