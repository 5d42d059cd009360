"""`TurtleNavEnv`: one simulated TurtleBot3 (sim-host) as a Gymnasium environment.

Observation: the paper's 28-value state (Eq. 10), raw and unnormalised, as the robot's
policy-core builds it: 24 cleaned LIDAR ranges (m, ray 0 straight ahead, counter-clockwise every
15 degrees), the goal's distance (m) and bearing (rad), the smallest range (m) and its ray index.
Actions: the 5 actions of the paper's Table 1 (0.15 m/s forward; turning -1.5, -0.75, 0, 0.75,
1.5 rad/s). Reward: paper Eq. 15 (goal +500, collision -1000, else the shaped terms). An episode
terminates on a collision, is truncated after ``max_steps`` steps (500), and goes on after a goal
(a new goal appears; the observation already shows it).

Seeds: ``reset(seed=s)`` starts episode 0 of run seed ``s``, and each ``reset()`` after it the
next episode: episode ``k`` is the same world as episode ``k`` of ``trainer-host train --seed s``.
"""

from __future__ import annotations

import json
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from . import _turtlenav

N_RAYS = _turtlenav.STATE_LEN - 4


def state_space(sim: Any) -> spaces.Box:
    """The Box of the 28-value state for a simulator's scenario and LIDAR limits."""
    params = json.loads(sim.params_json)
    lidar = params["lidar"]
    low = np.full(_turtlenav.STATE_LEN, lidar["range_min"], dtype=np.float32)
    high = np.full(_turtlenav.STATE_LEN, lidar["range_max"], dtype=np.float32)
    low[N_RAYS : N_RAYS + 2] = (0.0, -np.pi)
    high[N_RAYS : N_RAYS + 2] = (sim.goal_distance_bound, np.pi)
    low[N_RAYS + 3], high[N_RAYS + 3] = 0.0, N_RAYS - 1
    return spaces.Box(low=low, high=high, dtype=np.float32)


# Values each state layout adds after the 28, all clamped to +-0.5 m (policy-core's
# `StateHistory`: docs/SPEC.md sections 10 and 24), and the last commands it holds after them,
# each in [-1, 1] (section 24).
MOTION_VALUES = {"paper": 0, "history": 8, "motion": 24, "motion-commands": 24}
COMMAND_VALUES = {"motion-commands": 4}


def layout_space(base: spaces.Box, layout: str) -> spaces.Box:
    """The Box of a state layout: the 28-value Box, then the layout's motion values and
    commands."""
    extra, commands = MOTION_VALUES[layout], COMMAND_VALUES.get(layout, 0)
    low = np.concatenate([base.low, np.full(extra, -0.5, dtype=np.float32),
                          np.full(commands, -1.0, dtype=np.float32)])
    high = np.concatenate([base.high, np.full(extra, 0.5, dtype=np.float32),
                           np.full(commands, 1.0, dtype=np.float32)])
    return spaces.Box(low=low, high=high, dtype=np.float32)


def params_json(env_params: dict[str, Any]) -> str | None:
    """sim-host's `EnvParams` fields as JSON (unknown names are refused by the simulator)."""
    return json.dumps(env_params) if env_params else None


class TurtleNavEnv(gym.Env):
    """One TurtleBot3 Burger in one scenario of sim-host (see the module docs).

    Args:
        scenario: ``"static"``, ``"dynamic"``, ``"complex"`` or the path of a scenario TOML file.
        render_mode: ``None`` or ``"rgb_array"`` (``render()`` returns an ``(H, W, 3)`` uint8 array).
        render_size: side of the rendered picture in pixels (400).
        state: the observation's layout, as a model takes it (``Policy.state_layout``):
            ``"paper"`` (the 28 values, default), ``"history"`` (36: with the scan's motion),
            ``"motion"`` (52: with others' motion) or ``"motion-commands"`` (56: with others'
            motion and the last 4 actions), built by policy-core's ``StateHistory`` from
            the 28 values and the odometry pose, started over at every reset as the trainer does.
        **env_params: sim-host ``EnvParams`` fields, e.g. ``max_steps=300``,
            ``scan={"noise_sd": 0.0}``, ``goal_reward=1.0`` (defaults: docs/SPEC.md sections 1, 3, 4).

    ``info`` (reset and step): ``goal_reached``, ``collision``, ``goal_distance`` (m, to the goal
    the reward was computed for), pose ``x``, ``y``, ``yaw``, the reward's terms ``reward_yaw``,
    ``reward_distance``, ``reward_obstacle``, ``reward_terminal``, ``step`` and ``goals`` (goals
    reached so far this episode).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 5}

    def __init__(
        self,
        scenario: str = "static",
        render_mode: str | None = None,
        render_size: int = 400,
        state: str = "paper",
        **env_params: Any,
    ) -> None:
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        if state not in MOTION_VALUES:
            raise ValueError(f"state must be one of {sorted(MOTION_VALUES)}, got {state!r}")
        self.state_layout = state
        self._history = _turtlenav.StateHistory(state) if state != "paper" else None
        self._sim = _turtlenav.Simulator(str(scenario), params_json(env_params))
        self.render_mode = render_mode
        self.render_size = int(render_size)
        self.params = json.loads(self._sim.params_json)
        self.metadata = {**self.metadata, "render_fps": 1.0 / self.params["control_period"]}
        self.observation_space = layout_space(state_space(self._sim), state)
        self.action_space = spaces.Discrete(_turtlenav.N_ACTIONS)
        self.scenario = self._sim.scenario_name

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        obs, info = self._sim.reset(seed)
        if self._history is not None:
            self._history.reset()
        return self._observe(obs, info), info

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self._sim.step(action)
        if self._history is not None:
            self._history.record_command(int(action))
        return self._observe(obs, info), reward, terminated, truncated, info

    def _observe(self, obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        """The observation in the env's layout: the 28 values, or the history's state for them
        at the pose the robot senses (as the trainer's `NetInput`)."""
        if self._history is None:
            return obs
        return self._history.push(obs, info["odom_x"], info["odom_y"], info["odom_yaw"])

    def scan(self) -> dict[str, Any]:
        """The last scan as a LaserScan gives it (``ranges``, ``angle_min``, ``angle_increment``)
        and the ``goal`` (x, y, odometry frame): with ``info``'s ``odom_x``, ``odom_y``,
        ``odom_yaw``, what ``Policy.act_scan`` takes."""
        return self._sim.scan()

    def render(self, mode: str | None = None) -> np.ndarray | None:
        """The world now; ``mode`` overrides ``render_mode`` for one call (the old Gym API)."""
        if (mode or self.render_mode) != "rgb_array":
            gym.logger.warn("render() needs render_mode='rgb_array' (the only mode)")
            return None
        return self._sim.render(self.render_size)

    @property
    def run_seed(self) -> int:
        """The run seed whose episodes ``reset()`` steps through."""
        return self._sim.run_seed
