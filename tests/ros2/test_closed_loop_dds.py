"""turtlenav-ros2 driving `sim-host ros2-robot` over DDS, lock-step: the same episodes, figure for
figure, as `trainer-host eval` of the same model with the same sensor."""
import json
import os
import subprocess

import pytest

from conftest import MODEL, SIM_HOST, TRAINER, Node


# The last case gives the goal in `map`, `odom` sitting at (1.5, -2) in it turned 2 rad: the node
# carries it through /tf, and the episodes are still eval's, figure for figure.
@pytest.mark.parametrize("scan,episodes,map_offset",
                         [("lds01", 3, None), ("lds02", 2, None), ("paper", 2, None),
                          ("lds01", 2, "1.5,-2,2.0")])
def test_the_node_on_the_simulated_robot_is_trainer_host_eval(tmp_path, domain, scan, episodes,
                                                             map_offset):
    node = Node(domain, "--twist-stamped")
    report = tmp_path / "ros2.json"
    offset = ["--map-offset", map_offset] if map_offset else []
    try:
        robot = subprocess.run(
            [str(SIM_HOST), "ros2-robot", "--scenario", "static", "--episodes", str(episodes),
             "--seed", "1", "--scan", scan, "--clock", "lock-step", "--localhost-only",
             "--twist-stamped", "--domain-id", str(domain), "--report", str(report), *offset],
            capture_output=True, text=True, timeout=600)
    finally:
        rc, out = node.stop()
    assert robot.returncode == 0, robot.stdout + robot.stderr
    assert rc == 0, out
    assert "robot/ros2: episodes" in robot.stdout
    ros2 = json.loads(report.read_text())
    evaluation = subprocess.run(
        [str(TRAINER), "eval", "--model", str(MODEL), "--scenario", "static", "--episodes",
         str(episodes), "--seed", "1", "--scan", scan, "--json"],
        capture_output=True, text=True, timeout=600, check=True)
    ev = json.loads(evaluation.stdout)
    assert ros2["missed_commands"] == 0
    # Every name both reports have: the episode figures each flattens from one Rust struct
    # (`sim_host::rollout::Figures`), the scenario and the seed.
    shared = sorted(set(ros2) & set(ev))
    assert {"episodes", "success_rate", "goals_per_episode", "completion_rate"} <= set(shared)
    for key in shared:
        assert ros2[key] == ev[key], (key, ros2[key], ev[key])
    assert ros2["goals_per_episode"] > 0
