"""The recipe's seeds as Markdown: a row per world, a column per seed, and the mean +- sd, per
sensor, from tools/py/seed-choice.py's `seeds.csv` and `spread.csv` (copied here by
`tools/train-taught.sh`'s caller); and the selection scores from `selection.csv`.

    python3 docs/results/taught/tables.py docs/results/taught
"""

import csv
import sys
from collections import defaultdict
from pathlib import Path

SENSORS = {"0": "paper sensor", "460": "LDS-02 preset"}


def rows(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def cell(success: float, goals: float, stall: float) -> str:
    text = f"{100 * success:.0f} / {goals:.2f}"
    return text + (f" ({100 * stall:.0f}% stalled)" if stall > 0.05 else "")


def main(folder: Path) -> int:
    seeds = rows(folder / "seeds.csv")
    spread = {(r["scenario"], r["scan"]): r for r in rows(folder / "spread.csv")}
    score: dict[str, float] = defaultdict(float)
    for r in rows(folder / "selection.csv"):
        score[r["seed"]] += float(r["success_rate"]) * float(r["goals_per_episode"])
    ids = sorted({r["seed"] for r in seeds}, key=int)
    print("Selection scores (sum over the worlds of collision-free share x goals, eval seed 2000, "
          "LDS-02): " + ", ".join(f"seed {s} {score[s]:.2f}" for s in ids) + ".")
    for scan, name in SENSORS.items():
        by = {(r["scenario"], r["seed"]): r for r in seeds if r["scan"] == scan}
        worlds = list(dict.fromkeys(r["scenario"] for r in seeds if r["scan"] == scan))
        print(f"\n{name} (eval seed 1000, 100 episodes a world):\n")
        print("| world | " + " | ".join(f"seed {s}" for s in ids) + " | mean +- sd |")
        print("|---|" + "---|" * (len(ids) + 1))
        for w in worlds:
            cells = [cell(float(by[w, s]["success_rate"]), float(by[w, s]["goals_per_episode"]),
                          float(by[w, s]["stall_rate"])) for s in ids]
            m = spread[w, scan]
            summary = (f"{100 * float(m['success_mean']):.1f} +- {100 * float(m['success_sd']):.1f}"
                       f" / {float(m['goals_mean']):.2f} +- {float(m['goals_sd']):.2f}")
            print(f"| {w} | " + " | ".join(cells) + f" | {summary} |")
    return 0


if __name__ == "__main__":
    sys.exit(main(Path(sys.argv[1])))
