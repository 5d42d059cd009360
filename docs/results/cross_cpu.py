#!/usr/bin/env python3
"""How far the seed means move between two machines: the same matrix cells (scenario x algorithm)
from two `compare` outputs (their runs.csv), e.g. the committed 3-seed report made on an AMD EPYC
against a 10-seed report made on an Intel Xeon. Standard library only.

    python3 cross_cpu.py DIR_A DIR_B [--label-a A] [--label-b B]

For each cell and figure: A's mean +- sd, B's on the seeds both have, B's on all its seeds, the
per-seed differences on the shared seeds, and the 95% interval (Welch's t) of mean(A) - mean(B,
all seeds). A difference whose interval excludes 0 is a shift beyond the seed spread.
"""
import argparse
import csv
import math
from collections import defaultdict
from pathlib import Path

FIGURES = [
    ("train/success_rate", "training success %", 100.0),
    ("eval_int8/success_rate", "greedy int8 success %", 100.0),
    ("eval_int8/goals_per_episode", "greedy int8 goals/episode", 1.0),
]


def t_cdf(x, df):
    """Student's t CDF by Simpson's rule on its density (x >= 0)."""
    c = math.exp(math.lgamma((df + 1) / 2) - math.lgamma(df / 2)) / math.sqrt(df * math.pi)
    f = lambda t: c * (1 + t * t / df) ** (-(df + 1) / 2)
    n = 2000
    h = x / n
    s = f(0) + f(x) + sum((4 if i % 2 else 2) * f(i * h) for i in range(1, n))
    return 0.5 + s * h / 3


def t_critical_95(df):
    """The two-sided 95% critical value, by bisection on the CDF."""
    lo, hi = 0.0, 20.0
    for _ in range(60):
        mid = (lo + hi) / 2
        if t_cdf(mid, df) < 0.975:
            lo = mid
        else:
            hi = mid
    return (lo + hi) / 2


def mean_sd(v):
    m = sum(v) / len(v)
    sd = math.sqrt(sum((x - m) ** 2 for x in v) / (len(v) - 1)) if len(v) > 1 else float("nan")
    return m, sd


def welch(a, b):
    (ma, sa), (mb, sb) = mean_sd(a), mean_sd(b)
    va, vb = sa * sa / len(a), sb * sb / len(b)
    se2 = va + vb
    if se2 == 0:
        return ma - mb, ma - mb, ma - mb
    df = se2 * se2 / (va * va / (len(a) - 1) + vb * vb / (len(b) - 1))
    half = t_critical_95(df) * math.sqrt(se2)
    return ma - mb, ma - mb - half, ma - mb + half


def load(d):
    cells = defaultdict(dict)
    for r in csv.DictReader(open(Path(d) / "runs.csv")):
        if r["transfer_from"] == "":
            cells[(r["scenario"], r["algo"])][int(r["seed"])] = r
    return cells


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("a")
    p.add_argument("b")
    p.add_argument("--label-a", default="A")
    p.add_argument("--label-b", default="B")
    args = p.parse_args()
    a, b = load(args.a), load(args.b)
    la, lb = args.label_a, args.label_b
    shifts = total = 0
    for column, name, scale in FIGURES:
        print(f"\n### {name}\n")
        print(f"| cell | {la} | {lb}, same seeds | {lb} - {la} per shared seed | {lb}, all seeds "
              f"| {la} - {lb} (all), 95% interval | beyond the spread |")
        print("|---|---|---|---|---|---|---|")
        for cell in sorted(set(a) & set(b)):
            ra, rb = a[cell], b[cell]
            shared = sorted(set(ra) & set(rb))
            va = [scale * float(ra[s][column]) for s in sorted(ra)]
            vs = [scale * float(rb[s][column]) for s in shared]
            vb = [scale * float(rb[s][column]) for s in sorted(rb)]
            per_seed = ", ".join(f"{scale * (float(rb[s][column]) - float(ra[s][column])):+.1f}"
                                 for s in shared)
            d, lo, hi = welch(va, vb)
            beyond = lo > 0 or hi < 0
            shifts += beyond
            total += 1
            fmt = lambda v: "{:.2f} +- {:.2f}".format(*mean_sd(v)) if v else "-"
            print(f"| {cell[0]} / {cell[1]} | {fmt(va)} ({len(va)}) | {fmt(vs)} ({len(vs)}) | "
                  f"{per_seed} | {fmt(vb)} ({len(vb)}) | {d:+.2f} [{lo:+.2f}, {hi:+.2f}] | "
                  f"{'yes' if beyond else 'no'} |")
    print(f"\n{shifts} of {total} cell figures shifted beyond the seed spread (95% intervals: "
          f"about {0.05 * total:.1f} expected by chance alone).")


if __name__ == "__main__":
    main()
