"""A recipe's seeds: their figures as CSV and the committed seed's choice.

    python3 tools/py/seed-choice.py OUT

reads OUT/selection.jsonl and OUT/table.jsonl (`trainer-host eval --json` lines, each model at
OUT/seed-N/policy.postcard) and writes
  - OUT/selection.csv and OUT/seeds.csv: one row per report, columns
    seed,scenario,scan,episodes,success_rate,goals_per_episode,stall_rate (rates as fractions;
    scan: the sensor's beam count, 0 for the paper's 24 exact rays);
  - OUT/spread.csv: per scenario and scan of the table's reports, over the seeds,
    scenario,scan,seeds,success_mean,success_sd,goals_mean,goals_sd,stall_mean
    (sd: the sample standard deviation; 0 for one seed).
Prints the chosen seed on stdout: the largest sum over the selection's reports of collision-free
share x goals per episode (used by tools/train-general.sh and tools/train-taught.sh); the
per-seed scores and the spread on stderr.
"""

import csv
import json
import statistics
import sys
from collections import defaultdict
from pathlib import Path

COLUMNS = ["seed", "scenario", "scan", "episodes", "success_rate", "goals_per_episode",
           "stall_rate"]


def reports(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def seed_of(report: dict) -> int:
    return int(Path(report["model"]).parent.name.removeprefix("seed-"))


def row(report: dict) -> list:
    return [seed_of(report), report["scenario"], report["scan"]["beams"], report["episodes"],
            report["success_rate"], report["goals_per_episode"], report["stall_rate"]]


def write(path: Path, header: list[str], rows: list[list]) -> None:
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        w.writerows(rows)


def main(out: Path) -> int:
    selection, table = reports(out / "selection.jsonl"), reports(out / "table.jsonl")
    write(out / "selection.csv", COLUMNS, [row(r) for r in selection])
    write(out / "seeds.csv", COLUMNS, [row(r) for r in table])
    score: dict[int, float] = defaultdict(float)
    for r in selection:
        score[seed_of(r)] += r["success_rate"] * r["goals_per_episode"]
    cells: dict[tuple, list[dict]] = defaultdict(list)
    for r in table:
        cells[(r["scenario"], r["scan"]["beams"])].append(r)
    spread = []
    for (scenario, beams), rs in cells.items():
        def mean_sd(key: str) -> tuple[float, float]:
            v = [r[key] for r in rs]
            return statistics.mean(v), statistics.stdev(v) if len(v) > 1 else 0.0
        (s, sd), (g, gd) = mean_sd("success_rate"), mean_sd("goals_per_episode")
        stall = statistics.mean(r["stall_rate"] for r in rs)
        spread.append([scenario, beams, len(rs), s, sd, g, gd, stall])
        print(f"{scenario} ({beams} beams): {len(rs)} seeds, collision-free {100 * s:.1f} +- "
              f"{100 * sd:.1f} %, goals {g:.2f} +- {gd:.2f}", file=sys.stderr)
    write(out / "spread.csv", ["scenario", "scan", "seeds", "success_mean", "success_sd",
                               "goals_mean", "goals_sd", "stall_mean"], spread)
    for seed, s in sorted(score.items()):
        print(f"seed {seed}: selection score {s:.3f}", file=sys.stderr)
    print(max(score, key=score.get))
    return 0


if __name__ == "__main__":
    sys.exit(main(Path(sys.argv[1])))
