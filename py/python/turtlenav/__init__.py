"""turtlenav: a fast, deterministic TurtleBot3 navigation world and the robot's policy runtime.

>>> import gymnasium, turtlenav
>>> env = gymnasium.make("turtlenav/Static-v0")      # or turtlenav.make("static", max_steps=300)
>>> obs, info = env.reset(seed=1)
>>> obs, reward, terminated, truncated, info = env.step(2)
>>> policy = turtlenav.Policy.load("models/per-d2mqn-static.postcard")  # doctest: +SKIP
>>> policy.act(obs[None])                                               # doctest: +SKIP

A model trained with ``--state history`` (``policy.state_layout == "history"``) takes 36 values,
one with ``--state motion`` 52, one with ``--state motion-commands`` 56 (after each action,
``history.record_command(action)``: ``Policy.act_scan`` and ``make(..., state=...)`` do it):
``turtlenav.StateHistory(policy.state_layout)`` builds them from
each observation and the pose the robot senses in ``info``
(``history.push(obs, info["odom_x"], info["odom_y"], info["odom_yaw"])``, ``history.reset()`` at
each reset; ``info["x"]``, ``["y"]``, ``["yaw"]`` are the true pose, the same unless the
``drive`` option makes odometry drift).

Registered ids: ``turtlenav/Static-v0``, ``Dynamic-v0``, ``Complex-v0``, ``DynamicRobotis-v0``,
``Crowd-v0`` (the paper's scenarios (a), (b), (c), and the two moving-obstacle worlds of
docs/SPEC.md section 11), ``Drawn-v0`` (a new room each episode), ``People-v0`` and
``PeopleInvisible-v0`` (pedestrians who see the robot, or not; docs/SPEC.md section 23),
``General-v0`` (drawn rooms with all of these: the generalist's training ground);
``gymnasium.make_vec(id, num_envs=8,
vectorization_mode="vector_entry_point")`` gives the threaded `TurtleNavVectorEnv`.
"""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version
from typing import Any

import gymnasium

from ._turtlenav import N_ACTIONS, STATE_LEN, Policy, StateHistory, builtin_scenarios
from .env import TurtleNavEnv
from .vector import TurtleNavVectorEnv

try:
    __version__ = version("turtlenav")
except PackageNotFoundError:  # imported from a source tree
    __version__ = "0+unknown"

__all__ = [
    "N_ACTIONS",
    "STATE_LEN",
    "Policy",
    "StateHistory",
    "TurtleNavEnv",
    "TurtleNavVectorEnv",
    "builtin_scenarios",
    "env_id",
    "make",
    "make_vec",
]


def make(scenario: str = "static", **kwargs: Any) -> TurtleNavEnv:
    """A `TurtleNavEnv` (unwrapped: no Gymnasium checker or order wrappers in the loop)."""
    return TurtleNavEnv(scenario, **kwargs)


def make_vec(scenario: str = "static", num_envs: int = 8, **kwargs: Any) -> TurtleNavVectorEnv:
    """A `TurtleNavVectorEnv` of ``num_envs`` environments stepped on Rust threads."""
    return TurtleNavVectorEnv(scenario, num_envs, **kwargs)


def env_id(scenario: str) -> str:
    """The registered Gymnasium id of a built-in scenario: ``dynamic-robotis`` ->
    ``turtlenav/DynamicRobotis-v0``."""
    camel = "".join(part.capitalize() for part in scenario.split("-"))
    return f"turtlenav/{camel}-v0"


for _name in builtin_scenarios():
    _id = env_id(_name)
    if _id not in gymnasium.registry:
        gymnasium.register(
            id=_id,
            entry_point="turtlenav.env:TurtleNavEnv",
            vector_entry_point="turtlenav.vector:TurtleNavVectorEnv",
            kwargs={"scenario": _name},
        )
