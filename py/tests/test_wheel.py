"""The built wheel installs into a fresh venv with pip and works there (README's example)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLE = """
import gymnasium, turtlenav
env = gymnasium.make("turtlenav/Static-v0")
obs, info = env.reset(seed=1)
total = 0.0
for _ in range(100):
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    total += reward
    if terminated or truncated:
        obs, info = env.reset()
print(obs.shape, obs.dtype, type(env.unwrapped).__name__)
"""


def test_pip_install_into_a_fresh_venv(tmp_path: Path) -> None:
    wheel = os.environ.get("TURTLENAV_WHEEL")
    if not wheel:
        pytest.fail("TURTLENAV_WHEEL is not set: run tools/py/test.sh, which builds the wheel")
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", venv], check=True)
    python = venv / "bin/python"
    # Its dependencies (gymnasium, numpy) come from the index, as for a user.
    subprocess.run(
        [python, "-m", "pip", "install", "-q", "--disable-pip-version-check", wheel, "numpy==2.4.6"],
        check=True,
    )
    out = subprocess.run([python, "-c", EXAMPLE], check=True, capture_output=True, text=True, cwd=tmp_path)
    assert out.stdout.strip() == "(28,) float32 TurtleNavEnv"
