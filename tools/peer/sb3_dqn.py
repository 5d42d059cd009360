#!/usr/bin/env python3
"""Stable-Baselines3's DQN as a peer learner of trainer-host's DQN on ``turtlenav/Static-v0``.

DQN: Mnih et al., "Human-level control through deep reinforcement learning", Nature 518 (2015),
as SB3 implements it (``stable_baselines3.DQN``), set up like our DQN (docs/SPEC.md section 6, the paper's
Table 2, ``docs/results/runs/static/dqn/seed-N/config.toml``) so that the comparison isolates the
learner's code:

- network 28-64-128-5, ReLU (``net_arch=[64, 128]``; SB3's ``nn.Linear`` default initialisation,
  the same distribution as trainer-host's ``QNet::new``); Adam, lr 2.5e-4, eps 1e-8;
  gamma 0.99; batch 64; buffer 1,000,000; one gradient step per environment step
  (``train_freq=1``, ``gradient_steps=1``) from ``learning_starts=64``; hard target copy
  (``tau=1``) every 2000 environment steps;
- loss: squared TD error by default (``--loss mse``, as ours: ``loss = "mse"``); SB3's own DQN
  uses Huber (``F.smooth_l1_loss``), available as ``--loss huber``. No gradient clipping
  (ours has none; SB3 clips the norm at 10 unless told otherwise: ``--max-grad-norm``);
- epsilon per episode, ``max(1.0 * 0.99^episode, 0.01)`` (trainer-host ``schedules::epsilon``),
  not SB3's linear-in-steps schedule: `EpisodeEpsilonDQN` sets ``exploration_rate`` from the
  number of finished episodes before every action;
- observations scaled as trainer-host scales them (``turtlenav.wrappers.NormaliseState``); a
  collision is terminal, the 500-step time limit is a truncation that bootstraps (SB3's replay
  reads ``TimeLimit.truncated``, as trainer-host stores ``discount = gamma``);
- the same environment steps as our 500-episode DQN run of the same seed (``train/total_steps``
  of its last row in ``docs/results/runs/static/dqn/seed-N/metrics.csv``), and the same training
  worlds: ``reset(seed=N)`` then ``reset()`` gives episode k of ``trainer-host train --seed N``.

Then a greedy evaluation of the final network over 100 episodes of the evaluation seeds of
``trainer-host eval --seed N`` (``reset(seed=N ^ 0xE7A1)``, then ``reset()``), with the figures of
sim-host's ``RolloutStats`` (docs/SPEC.md section 7). Writes, per seed, ``seed-N/metrics.csv`` (one row per
finished training episode), ``seed-N/config.json`` and ``seed-N/eval.json``, and a summary
``README.md`` beside our DQN and PER-D2MQN (``docs/results/runs.csv``).

    tools/peer/setup.sh                                   # the venv; prints its python
    nice -n 10 PYTHON tools/peer/sb3_dqn.py --seeds 1 2 3 --jobs 2
    PYTHON tools/peer/sb3_dqn.py --smoke                  # 300 steps, 2 eval episodes, tmp dir
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import math
import statistics
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any, Callable

import gymnasium
import numpy as np
import torch
import torch.nn.functional as F
from stable_baselines3 import DQN
from stable_baselines3.common.callbacks import BaseCallback

import turtlenav
from turtlenav.wrappers import NormaliseState

ROOT = Path(__file__).resolve().parents[2]
OUR_RUNS = ROOT / "docs/results/runs/static"
OUR_TABLE = ROOT / "docs/results/runs.csv"
ENV_ID = "turtlenav/Static-v0"
# sim-host rollout::EVAL_SEED: evaluation episode k of seed s is episode k of run seed s ^ 0xE7A1.
EVAL_SEED = 0xE7A1

METRICS_COLUMNS = [
    "episode",
    "train/steps",
    "train/total_steps",
    "train/reward",
    "train/goals",
    "train/collision",
    "train/truncated",
    "train/epsilon",
    "loss/mean",
    "loss/abs_td",
    "time/wall_s",
]


@dataclasses.dataclass
class PeerConfig:
    """One SB3 DQN run; written as ``config.json`` next to its results."""

    seed: int
    """Run seed: training worlds of ``trainer-host train --seed``, SB3's generators, eval seeds."""
    total_steps: int
    """Environment steps. Default: our 500-episode DQN run of the same seed (its metrics.csv)."""
    lr: float = 2.5e-4
    """Adam learning rate. Default 2.5e-4: paper Table 2 (docs/SPEC.md section 6)."""
    adam_eps: float = 1e-8
    """Adam epsilon. Default 1e-8: our config.toml (adam_eps), PyTorch's default."""
    gamma: float = 0.99
    """Discount. Default 0.99: paper Table 2."""
    batch_size: int = 64
    """Minibatch. Default 64: paper Table 2."""
    buffer_size: int = 1_000_000
    """Replay capacity. Default 1,000,000: paper Table 2."""
    learning_starts: int = 64
    """Steps before the first gradient step. Default 64: ours (once the buffer holds a batch)."""
    target_update: int = 2000
    """Hard target copy every this many environment steps. Default 2000: paper Table 2."""
    net_arch: tuple[int, ...] = (64, 128)
    """Hidden layers (ReLU). Default 64, 128: docs/SPEC.md section 6 (28-64-128-5)."""
    loss: str = "mse"
    """TD loss, "mse" (mean delta^2, ours) or "huber" (SB3's smooth L1, delta 1). Default mse."""
    max_grad_norm: float | None = None
    """Gradient norm clip. Default none: ours does not clip (SB3's default is 10)."""
    epsilon_start: float = 1.0
    """Epsilon of episode 0. Default 1.0: paper Table 2."""
    epsilon_decay: float = 0.99
    """Epsilon factor per finished episode. Default 0.99: paper Table 2 (ROBOTIS)."""
    epsilon_min: float = 0.01
    """Epsilon floor. Default 0.01: paper Table 2."""
    eval_episodes: int = 100
    """Greedy evaluation episodes. Default 100: trainer-host compare's default."""
    threads: int = 1
    """torch threads. Default 1: as our runs (config.toml threads = 1)."""


def episode_epsilon(config: PeerConfig, episode: int) -> float:
    """trainer-host ``schedules::epsilon``: ``max(start * decay^episode, floor)``."""
    return max(config.epsilon_start * config.epsilon_decay**episode, config.epsilon_min)


class EpisodeEpsilonDQN(DQN):
    """SB3's DQN with trainer-host's per-episode epsilon and a choice of TD loss (see the module
    docs). Everything else (replay, target copy, acting) is SB3's."""

    def __init__(self, *args: Any, peer: PeerConfig, **kwargs: Any) -> None:
        self.peer = peer
        # Sums over the current episode's gradient steps, read and cleared by EpisodeLog.
        self.loss_sum = 0.0
        self.abs_td_sum = 0.0
        self.n_losses = 0
        super().__init__(*args, **kwargs)

    def _sample_action(self, learning_starts: int, action_noise: Any = None, n_envs: int = 1):
        # _episode_num counts finished episodes, so this is the epsilon of the episode now running
        # (SB3's _on_step, which runs after the step, would set its linear schedule's value).
        self.exploration_rate = episode_epsilon(self.peer, self._episode_num)
        return super()._sample_action(learning_starts, action_noise, n_envs)

    def train(self, gradient_steps: int, batch_size: int = 100) -> None:
        """SB3's DQN update with the loss of ``peer.loss`` and an optional clip."""
        self.policy.set_training_mode(True)
        self._update_learning_rate(self.policy.optimizer)
        for _ in range(gradient_steps):
            data = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)
            discounts = data.discounts if data.discounts is not None else self.gamma
            with torch.no_grad():
                # y = r + gamma (1 - d) max_a' q'(s', a'), d = 1 only for a collision.
                next_q = self.q_net_target(data.next_observations).max(dim=1).values.reshape(-1, 1)
                y = data.rewards + (1 - data.dones) * discounts * next_q
            q = torch.gather(self.q_net(data.observations), dim=1, index=data.actions.long())
            if self.peer.loss == "mse":
                loss = F.mse_loss(q, y)
            else:
                loss = F.smooth_l1_loss(q, y)
            self.policy.optimizer.zero_grad()
            loss.backward()
            if self.peer.max_grad_norm is not None:
                torch.nn.utils.clip_grad_norm_(self.policy.parameters(), self.peer.max_grad_norm)
            self.policy.optimizer.step()
            self.loss_sum += loss.item()
            self.abs_td_sum += (q - y).abs().mean().item()
            self.n_losses += 1
        self._n_updates += gradient_steps


class EpisodeLog(BaseCallback):
    """Writes one ``metrics.csv`` row per finished training episode (our metrics' columns less
    PER's ``train/beta``)."""

    def __init__(self, path: Path) -> None:
        super().__init__()
        self.file = path.open("w", newline="")
        self.writer = csv.DictWriter(self.file, fieldnames=METRICS_COLUMNS)
        self.writer.writeheader()
        self.started = time.perf_counter()
        self.episode = 0
        self.steps = 0
        self.reward = 0.0
        self.episodes: list[dict[str, Any]] = []

    def _on_step(self) -> bool:
        model: EpisodeEpsilonDQN = self.model  # type: ignore[assignment]
        self.steps += 1
        self.reward += float(self.locals["rewards"][0])
        if self.locals["dones"][0]:
            info = self.locals["infos"][0]
            n = model.n_losses
            row = {
                "episode": self.episode,
                "train/steps": self.steps,
                "train/total_steps": self.num_timesteps,
                "train/reward": f"{self.reward:.4f}",
                "train/goals": int(info["goals"]),
                "train/collision": int(bool(info["collision"])),
                "train/truncated": int(bool(info.get("TimeLimit.truncated", False))),
                "train/epsilon": f"{model.exploration_rate:.6f}",
                "loss/mean": f"{model.loss_sum / n:.6f}" if n else "NaN",
                "loss/abs_td": f"{model.abs_td_sum / n:.6f}" if n else "NaN",
                "time/wall_s": f"{time.perf_counter() - self.started:.3f}",
            }
            self.writer.writerow(row)
            self.file.flush()  # a run can be watched (and a killed one read) as it goes
            self.episodes.append(row)
            model.loss_sum = model.abs_td_sum = 0.0
            model.n_losses = 0
            self.episode += 1
            self.steps = 0
            self.reward = 0.0
        return True

    def _on_training_end(self) -> None:
        self.file.close()


def make_env() -> gymnasium.Env:
    return NormaliseState(gymnasium.make(ENV_ID))


def evaluate(
    act: Callable[[np.ndarray], int], env: gymnasium.Env, seed: int, episodes: int
) -> dict[str, Any]:
    """Greedy episodes of ``trainer-host eval --seed seed`` (``act`` picks the action of an
    observation of ``env``) and sim-host ``RolloutStats``'s figures: success rate = share of
    episodes without a collision; goals per episode; steps per goal = steps since the start or
    the previous goal, over the goals reached; mean reward."""
    collisions = goals = goal_steps = 0
    reward = 0.0
    started = time.perf_counter()
    for k in range(episodes):
        obs, _ = env.reset(seed=seed ^ EVAL_SEED) if k == 0 else env.reset()
        since_goal = 0
        while True:
            obs, r, terminated, truncated, info = env.step(act(obs))
            reward += float(r)
            since_goal += 1
            if info["goal_reached"]:
                goals += 1
                goal_steps += since_goal
                since_goal = 0
            if terminated or truncated:
                collisions += int(bool(info["collision"]))
                break
    return {
        "episodes": episodes,
        "success_rate": (episodes - collisions) / episodes,
        "goals_per_episode": goals / episodes,
        "steps_per_goal": goal_steps / goals if goals else None,
        "mean_reward": reward / episodes,
        "eval_wall_s": round(time.perf_counter() - started, 3),
    }


def our_total_steps(seed: int, algo: str = "dqn") -> int | None:
    """``train/total_steps`` of the last episode of our 500-episode run of ``algo`` and ``seed``
    (``None`` where no such run is committed)."""
    path = OUR_RUNS / f"{algo}/seed-{seed}/metrics.csv"
    if not path.exists():
        return None
    with path.open() as f:
        return int(list(csv.DictReader(f))[-1]["train/total_steps"])


def run_seed(config: PeerConfig, out: Path) -> dict[str, Any]:
    """Trains and evaluates one seed into ``out/seed-N``; returns its eval.json."""
    torch.set_num_threads(config.threads)
    run_dir = out / f"seed-{config.seed}"
    run_dir.mkdir(parents=True, exist_ok=True)
    (run_dir / "config.json").write_text(json.dumps(dataclasses.asdict(config), indent=2) + "\n")
    env = make_env()
    model = EpisodeEpsilonDQN(
        "MlpPolicy",
        env,
        peer=config,
        learning_rate=config.lr,
        buffer_size=config.buffer_size,
        learning_starts=config.learning_starts,
        batch_size=config.batch_size,
        tau=1.0,
        gamma=config.gamma,
        train_freq=1,
        gradient_steps=1,
        target_update_interval=config.target_update,
        policy_kwargs=dict(
            net_arch=list(config.net_arch),
            activation_fn=torch.nn.ReLU,
            optimizer_kwargs=dict(eps=config.adam_eps),
        ),
        seed=config.seed,
        device="cpu",
        verbose=0,
    )
    log = EpisodeLog(run_dir / "metrics.csv")
    started = time.perf_counter()
    model.learn(total_timesteps=config.total_steps, callback=log)
    train_wall_s = time.perf_counter() - started

    def greedy(obs: np.ndarray) -> int:
        return int(model.predict(obs, deterministic=True)[0])

    result = {
        "seed": config.seed,
        "train_steps": int(model.num_timesteps),
        "train_episodes_finished": len(log.episodes),
        "train_wall_s": round(train_wall_s, 3),
        "train_steps_per_s": round(model.num_timesteps / train_wall_s, 1),
        "eval": evaluate(greedy, make_env(), config.seed, config.eval_episodes),
    }
    (run_dir / "eval.json").write_text(json.dumps(result, indent=2) + "\n")
    return result


def mean_sd(values: list[float]) -> str:
    """``mean ± sd (v1, v2, ...)`` (sample sd; values as given)."""
    m = statistics.fmean(values)
    sd = statistics.stdev(values) if len(values) > 1 else 0.0
    return f"{m:.2f} ± {sd:.2f}"


def ours(algo: str) -> list[dict[str, str]]:
    """Our committed static runs of ``algo`` (no transfer), from runs.csv."""
    with OUR_TABLE.open() as f:
        rows = [r for r in csv.DictReader(f) if r["scenario"] == "static" and r["algo"] == algo]
    rows = [r for r in rows if not r["transfer_from"]]
    # runs.csv repeats a row when a run was reported twice; one per seed.
    return list({r["seed"]: r for r in rows}.values())


def write_summary(
    out: Path, results: list[dict[str, Any]], config: PeerConfig, command: str, jobs: int
) -> None:
    """``out/README.md``: the table of SB3 DQN beside our DQN and PER-D2MQN on static."""
    seeds = [r["seed"] for r in results]
    lines = [
        "# Stable-Baselines3 DQN as a peer learner on `turtlenav/Static-v0`",
        "",
        "Made by `tools/peer/sb3_dqn.py` (setting out and reasons in its module docs):",
        "",
        "```",
        command,
        "```",
        "",
        f"SB3 2.9.2 `DQN`: {config.loss} loss, gradient clip "
        f"{config.max_grad_norm or 'none'}, target copy every {config.target_update} steps, "
        "per-episode epsilon as ours, seeds " + ", ".join(map(str, seeds)) + ". Training steps "
        "per seed: " + ", ".join(f"{r['train_steps']}" for r in results) + ".",
        "",
    ]
    ours_steps = {r["seed"]: our_total_steps(r["seed"]) for r in results}
    if all(r["train_steps"] == ours_steps[r["seed"]] for r in results):
        lines.append(
            "Each SB3 run took the same environment steps as our 500-episode DQN run of the same "
            "seed (`train/total_steps` of docs/results/runs/static/dqn/seed-N/metrics.csv)."
        )
    elif any((ours_steps[r["seed"]] or 0) > r["train_steps"] for r in results):
        lines.append(
            "**Shortened runs**: these SB3 runs took FEWER environment steps than our "
            "500-episode runs (see the steps above); they are not the full protocol."
        )
    else:
        lines.append(
            "Steps set with `--steps`; our committed runs of these seeds: "
            + ", ".join(f"seed {k}: {v or 'none'}" for k, v in ours_steps.items()) + "."
        )
    lines += [
        "",
        f"Greedy evaluation, {config.eval_episodes} episodes (ours: 100) of the evaluation "
        "seeds of `trainer-host eval --seed N`; "
        "mean ± sample sd over the seeds. Ours: `eval_f32` (float network, the same as SB3's) "
        "of docs/results/runs.csv, i.e. `trainer-host compare`'s evaluation of the committed runs; "
        "int8 in brackets. Train steps/s = environment steps / training wall time (1 torch "
        "thread each; ours from runs.csv `time/train_wall_s`, measured on another day and "
        f"machine load; SB3's under `nice -n 10`, at most {jobs} run(s) at a time on 2 cores "
        "shared with other work).",
        "",
        "| learner | seeds | success % | goals / episode | steps / goal | mean reward | "
        "train wall s | train env steps/s |",
        "|---|---|---|---|---|---|---|---|",
    ]
    ev = [r["eval"] for r in results]
    lines.append(
        f"| SB3 DQN | {len(results)} | {mean_sd([100 * e['success_rate'] for e in ev])} | "
        f"{mean_sd([e['goals_per_episode'] for e in ev])} | "
        f"{mean_sd([e['steps_per_goal'] or math.nan for e in ev])} | "
        f"{mean_sd([e['mean_reward'] for e in ev])} | "
        f"{mean_sd([r['train_wall_s'] for r in results])} | "
        f"{mean_sd([r['train_steps_per_s'] for r in results])} |"
    )
    for algo, name in (("dqn", "our DQN"), ("per-d2mqn", "our PER-D2MQN")):
        rows = [r for r in ours(algo) if int(r["seed"]) in seeds]
        if not rows:
            continue
        col = lambda k: [float(r[k]) for r in rows]  # noqa: E731
        steps = [our_total_steps(int(r["seed"]), algo) for r in rows]
        walls = col("time/train_wall_s")
        lines.append(
            f"| {name} | {len(rows)} | "
            f"{mean_sd([100 * v for v in col('eval_f32/success_rate')])} "
            f"({mean_sd([100 * v for v in col('eval_int8/success_rate')])}) | "
            f"{mean_sd(col('eval_f32/goals_per_episode'))} "
            f"({mean_sd(col('eval_int8/goals_per_episode'))}) | "
            f"{mean_sd(col('eval_f32/steps_per_goal'))} | "
            f"{mean_sd(col('eval_f32/mean_reward'))} "
            f"({mean_sd(col('eval_int8/mean_reward'))}) | "
            f"{mean_sd(walls)} | {mean_sd([s / w for s, w in zip(steps, walls)])} |"
        )
    lines += ["", "Per seed (SB3 DQN):", ""]
    lines += ["| seed | train steps | episodes finished | success % | goals / episode | "
              "mean reward | train wall s | env steps/s |", "|---|---|---|---|---|---|---|---|"]
    for r in results:
        e = r["eval"]
        lines.append(
            f"| {r['seed']} | {r['train_steps']} | {r['train_episodes_finished']} | "
            f"{100 * e['success_rate']:.0f} | {e['goals_per_episode']:.2f} | "
            f"{e['mean_reward']:.1f} | {r['train_wall_s']:.0f} | {r['train_steps_per_s']:.0f} |"
        )
    lines += ["", "Files: `seed-N/metrics.csv` (training episodes), `seed-N/eval.json`, "
              "`seed-N/config.json`. What differs and why: docs/results/peer/FINDINGS.md.", ""]
    (out / "README.md").write_text("\n".join(lines))


def training_command(configs: list[PeerConfig], jobs: int, out: Path) -> str:
    """The command line(s) that train ``configs`` into ``out`` (for the README): one for all
    seeds, or one per seed where their ``--steps`` differ (the CLI takes one value)."""
    c = configs[0]
    default = PeerConfig(seed=c.seed, total_steps=c.total_steps)
    head = ["nice -n 10", '"$(tools/peer/setup.sh)"', "tools/peer/sb3_dqn.py", "--seeds"]
    tail = []
    for flag, field in (("--loss", "loss"), ("--max-grad-norm", "max_grad_norm"),
                        ("--target-update", "target_update"), ("--eval-episodes", "eval_episodes")):
        if getattr(c, field) != getattr(default, field):
            tail += [flag, str(getattr(c, field))]
    rel = out.resolve()
    tail += ["--out", str(rel.relative_to(ROOT) if rel.is_relative_to(ROOT) else rel)]
    if all(x.total_steps == our_total_steps(x.seed) for x in configs):
        groups = [(configs, [])]
    elif len({x.total_steps for x in configs}) == 1:
        groups = [(configs, ["--steps", str(c.total_steps)])]
    else:
        groups = [([x], ["--steps", str(x.total_steps)]) for x in configs]
    lines = []
    for group, steps in groups:
        seeds = [str(x.seed) for x in group]
        jobs_words = ["--jobs", str(min(jobs, len(group)))] if len(group) > 1 else []
        lines.append(" ".join(head + seeds + jobs_words + steps + tail))
    return "\n".join(lines)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    p.add_argument("--jobs", type=int, default=1, help="seeds trained at once (processes)")
    p.add_argument("--steps", type=int, help="environment steps per seed (default: ours)")
    p.add_argument("--loss", choices=["mse", "huber"], default="mse")
    p.add_argument("--max-grad-norm", type=float, default=None)
    p.add_argument("--target-update", type=int, default=2000)
    p.add_argument("--eval-episodes", type=int, default=100)
    p.add_argument("--out", type=Path, default=ROOT / "docs/results/peer")
    p.add_argument("--smoke", action="store_true",
                   help="300 steps of seed 1, 2 eval episodes, into a temporary folder")
    p.add_argument("--summarise", action="store_true",
                   help="only rewrite OUT/README.md from the seeds' config.json and eval.json")
    args = p.parse_args()
    if args.smoke:
        args.seeds, args.steps, args.eval_episodes = [1], 300, 2
        args.out = Path(tempfile.mkdtemp(prefix="sb3-dqn-smoke-"))
    started = time.perf_counter()
    if args.summarise:
        configs, results = [], []
        for s in args.seeds:
            run_dir = args.out / f"seed-{s}"
            fields = json.loads((run_dir / "config.json").read_text())
            fields["net_arch"] = tuple(fields["net_arch"])
            configs.append(PeerConfig(**fields))
            results.append(json.loads((run_dir / "eval.json").read_text()))
    else:
        configs = [
            PeerConfig(
                seed=s,
                total_steps=args.steps or our_total_steps(s) or p.error(f"no committed run of "
                                                                    f"seed {s}: give --steps"),
                loss=args.loss,
                max_grad_norm=args.max_grad_norm,
                target_update=args.target_update,
                eval_episodes=args.eval_episodes,
            )
            for s in args.seeds
        ]
        if args.jobs > 1:
            with ProcessPoolExecutor(max_workers=args.jobs) as pool:
                results = list(pool.map(run_seed, configs, [args.out] * len(configs)))
        else:
            results = [run_seed(c, args.out) for c in configs]
    command = training_command(configs, args.jobs, args.out)
    write_summary(args.out, results, configs[0], command, args.jobs)
    for r in results:
        print(json.dumps(r))
    if args.smoke:
        rows = (args.out / "seed-1/metrics.csv").read_text().splitlines()
        ev = json.loads((args.out / "seed-1/eval.json").read_text())
        if ev["train_steps"] != 300 or ev["eval"]["episodes"] != 2 or len(rows) < 2:
            print(f"smoke: unexpected output in {args.out}", file=sys.stderr)
            return 1
        print(f"smoke: ok in {time.perf_counter() - started:.1f} s, output in {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
