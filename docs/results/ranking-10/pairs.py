#!/usr/bin/env python3
"""Every pair of algorithms per scenario (not only the report's adjacent ranking steps): the
difference of the seed means of a runs.csv figure with its 95% interval (Welch's t, from
../cross_cpu.py). Standard library only.

    python3 pairs.py [DIR] [--column train/success_rate]
"""
import argparse
import csv
import sys
from collections import defaultdict
from itertools import combinations
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from cross_cpu import mean_sd, welch  # noqa: E402


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("dir", nargs="?", default=str(Path(__file__).parent))
    p.add_argument("--column", default="train/success_rate")
    args = p.parse_args()
    cells = defaultdict(list)
    for r in csv.DictReader(open(Path(args.dir) / "runs.csv")):
        if r["transfer_from"] == "":
            cells[(r["scenario"], r["algo"])].append(100.0 * float(r[args.column])
                                                     if "rate" in args.column else float(r[args.column]))
    for scenario in dict.fromkeys(s for s, _ in cells):
        algos = [a for s, a in cells if s == scenario]
        algos.sort(key=lambda a: -mean_sd(cells[(scenario, a)])[0])
        print(f"\n### {scenario}: {args.column}\n")
        print("| pair | seeds | difference | 95% interval | outside the spread |")
        print("|---|---|---|---|---|")
        for a, b in combinations(algos, 2):
            va, vb = cells[(scenario, a)], cells[(scenario, b)]
            d, lo, hi = welch(va, vb)
            print(f"| {a} - {b} | {len(va)} / {len(vb)} | {d:+.1f} | [{lo:+.1f}, {hi:+.1f}] | "
                  f"{'yes' if lo > 0 or hi < 0 else 'no'} |")


if __name__ == "__main__":
    main()
