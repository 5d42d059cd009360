"""`TurtleNavVectorEnv`: N TurtleBot3 worlds stepped together by Rust threads, GIL released.

It follows Gymnasium's vector API with next-step autoreset (``AutoresetMode.NEXT_STEP``, the
default of ``SyncVectorEnv``): after an episode ends, the next ``step`` resets that environment,
ignores its action and reports reward 0 with both flags false. ``reset(seed=s)`` seeds
environment i with ``s + i``, as ``SyncVectorEnv`` does, so the two give the same observations.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from . import _turtlenav
from .env import params_json, state_space


class TurtleNavVectorEnv(VectorEnv):
    """``num_envs`` environments of one scenario (arguments as `TurtleNavEnv`'s).

    Args:
        threads: threads that step (0: one per core, at most ``num_envs``).
    """

    metadata = {
        "autoreset_mode": AutoresetMode.NEXT_STEP,
        "render_modes": ["rgb_array"],
        "render_fps": 5,
    }

    def __init__(
        self,
        scenario: str = "static",
        num_envs: int = 8,
        threads: int = 0,
        render_mode: str | None = None,
        render_size: int = 400,
        **env_params: Any,
    ) -> None:
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self._sim = _turtlenav.VectorSimulator(
            str(scenario), int(num_envs), params_json(env_params), int(threads)
        )
        self.num_envs = self._sim.num_envs
        self.render_mode = render_mode
        self.render_size = int(render_size)
        self.single_observation_space = state_space(self._sim)
        self.single_action_space = spaces.Discrete(_turtlenav.N_ACTIONS)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)

    def reset(
        self,
        *,
        seed: int | list[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[np.ndarray, dict[str, Any]]:
        if options and "reset_mask" in options:
            raise ValueError("TurtleNavVectorEnv resets all environments; reset_mask is not supported")
        if isinstance(seed, (int, np.integer)):
            super().reset(seed=int(seed))
            seeds = [int(seed) + i for i in range(self.num_envs)]
        elif seed is None:
            seeds = None
        else:
            seeds = [None if s is None else int(s) for s in seed]
        return self._sim.reset(seeds)

    def step(
        self, actions: Any
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        return self._sim.step(actions)  # an int64 array or a sequence of ints, checked in Rust

    def render(self) -> tuple[np.ndarray, ...] | None:
        """One picture per environment (as ``SyncVectorEnv.render``)."""
        if self.render_mode != "rgb_array":
            return None
        return tuple(self._sim.render(i, self.render_size) for i in range(self.num_envs))

    @property
    def threads(self) -> int:
        """Threads that step (the caller's included)."""
        return self._sim.threads
