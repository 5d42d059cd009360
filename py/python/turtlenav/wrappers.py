"""Wrappers that make a `TurtleNavEnv` look the way trainer-host's learners see it."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ._turtlenav import trainer_normalisation


class NormaliseState(gym.ObservationWrapper):
    """The state scaled as trainer-host scales it before its network (``x * scale + offset``:
    ranges / 3.5 m, goal distance / 7 m, bearing / pi, index / 23), so a Python learner sees
    what ours sees. An exported model normalises by itself: `Policy` takes raw states."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.scale, self.offset = trainer_normalisation()
        box = env.observation_space
        low = box.low * self.scale + self.offset
        high = box.high * self.scale + self.offset
        self.observation_space = spaces.Box(np.minimum(low, high), np.maximum(low, high), dtype=np.float32)

    def observation(self, observation: np.ndarray) -> np.ndarray:
        return (observation * self.scale + self.offset).astype(np.float32, copy=False)
