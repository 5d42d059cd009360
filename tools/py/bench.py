"""Python-side speed of turtlenav (docs/PERFORMANCE.md): env steps per second of a Python loop over
the unwrapped env, the `gymnasium.make` env, and the vector env of 8 on 1 and 2 threads.

Usage: python tools/py/bench.py [--steps N] [--repeats R] [--scenario S]   (tools/py/bench.sh)
Runs go round-robin over the loops (R rounds of N steps each), so a slow spell of a shared machine
hits every loop alike; each figure is the median and the best of its R runs, and the vector env's
speed-up is the median of the per-round ratios. Random actions are drawn beforehand (the loop
measures the env, not NumPy's generator; the `sample()` row shows what drawing costs).
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time

import gymnasium
import numpy as np

import turtlenav


def single(env, actions: list[int]) -> float:
    env.reset(seed=0)
    step, reset = env.step, env.reset
    start = time.perf_counter()
    for a in actions:
        _, _, terminated, truncated, _ = step(a)
        if terminated or truncated:
            reset()
    return len(actions) / (time.perf_counter() - start)


def sampled(env, n: int) -> float:
    env.reset(seed=0)
    env.action_space.seed(0)
    start = time.perf_counter()
    for _ in range(n):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        if terminated or truncated:
            env.reset()
    return n / (time.perf_counter() - start)


def vector(envs, actions: np.ndarray) -> float:
    envs.reset(seed=0)
    start = time.perf_counter()
    for a in actions:
        envs.step(a)  # next-step autoreset: no reset calls in the loop
    return actions.size / (time.perf_counter() - start)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=300_000, help="env steps per run (300000)")
    p.add_argument("--repeats", type=int, default=7, help="rounds over all loops (7)")
    p.add_argument("--scenario", default="static", help="static, dynamic, complex (static)")
    a = p.parse_args()
    rng = np.random.default_rng(0)
    actions = rng.integers(0, 5, a.steps).tolist()
    n_vec = 8
    vec_actions = rng.integers(0, 5, (a.steps // n_vec, n_vec))
    env_id = f"turtlenav/{a.scenario.capitalize()}-v0"
    rows = [
        ("unwrapped env, Python loop", lambda: single(turtlenav.make(a.scenario), actions)),
        ("gymnasium.make env (checker + order wrappers)", lambda: single(gymnasium.make(env_id), actions)),
        ("unwrapped env, action_space.sample() per step", lambda: sampled(turtlenav.make(a.scenario), a.steps)),
        ("vector env, 8 envs, 1 thread", lambda: vector(turtlenav.make_vec(a.scenario, n_vec, threads=1), vec_actions)),
        ("vector env, 8 envs, 2 threads", lambda: vector(turtlenav.make_vec(a.scenario, n_vec, threads=2), vec_actions)),
    ]
    cpu = next((l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name")), platform.processor())
    print(f"scenario {a.scenario}, {a.steps} steps x {a.repeats}, Python {platform.python_version()}, "
          f"{os.cpu_count()} CPUs ({cpu}), turtlenav {turtlenav.__version__}")
    print(f"| {'loop':<48} | steps/s, median | best |")
    print(f"|{'-' * 50}|-----------------|------|")
    runs = {name: [] for name, _ in rows}
    for _ in range(a.repeats):
        for name, run in rows:
            runs[name].append(run())
    for name, _ in rows:
        print(f"| {name:<48} | {statistics.median(runs[name]):>15,.0f} | {max(runs[name]):,.0f} |")
    ratios = [v / s for v, s in zip(runs["vector env, 8 envs, 2 threads"], runs["unwrapped env, Python loop"])]
    print(f"vector env (8, 2 threads) / unwrapped single env, per round: median {statistics.median(ratios):.2f}x "
          f"(rounds: {', '.join(f'{r:.2f}' for r in ratios)})")


if __name__ == "__main__":
    main()
