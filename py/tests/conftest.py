"""Shared fixtures of the `turtlenav` Python tests (run by tools/py/test.sh)."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def repo() -> Path:
    return REPO


@pytest.fixture(scope="session")
def trainer_host() -> Path:
    """The trainer-host binary (TURTLENAV_TRAINER_HOST, else the workspace's debug build)."""
    path = Path(os.environ.get("TURTLENAV_TRAINER_HOST", REPO / "target/debug/trainer-host"))
    if not path.is_file():
        subprocess.run(["cargo", "build", "-q", "-p", "trainer-host"], cwd=REPO, check=True)
    assert path.is_file(), f"no trainer-host binary at {path}"
    return path


@pytest.fixture(scope="session")
def model(repo: Path) -> Path:
    """The committed trained model (PER-D2MQN, scenario (a))."""
    return repo / "models/per-d2mqn-static.postcard"
