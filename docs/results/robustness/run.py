#!/usr/bin/env python3
"""Robustness of the generalist and the static specialist to the real LIDAR's faults and to
command latency: greedy int8 `trainer-host eval --json`, 50 episodes of eval
seed 3000 (episodes no model was chosen on) per point, in `static` (both models' home ground)
and `crowd` (moving walkers). One knob moves at a time from the LDS-02 preset (docs/SPEC.md
section 22): the range noise's relative sd `noise_rel` (the preset: 0.03), the share of invalid
returns `invalid_rate` (0.02; reported as NaN), and the command latency in control periods
(`--drive`, 0).

    python3 docs/results/robustness/run.py [--trainer target/release/trainer-host] [--episodes 50]

Writes, beside this file: `robustness.csv` (one row per model, world, knob and value:
`model,scenario,knob,value,episodes,success_rate,goals_per_episode,stall_rate`) and
`robustness.svg` (collision-free % and goals per episode against each knob).
"""

import argparse
import csv
import json
import subprocess
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[2]
MODELS = {
    "turtlenav-general": ROOT / "models/turtlenav-general.postcard",
    "turtlenav-taught": ROOT / "models/turtlenav-taught.postcard",
    "turtlenav-taught-oracle": ROOT / "models/turtlenav-taught-oracle.postcard",
    "per-d2mqn-static": ROOT / "models/per-d2mqn-static.postcard",
}
WORLDS = ["static", "crowd"]
LDS02 = dict(beams=460, angle_offset=0.0, range_min=0.16, range_max=8.0, noise_sd=0.01,
             noise_rel=0.03, invalid_rate=0.02, invalid_value="nan")
KNOBS = {
    "noise_rel": [0.0, 0.03, 0.06, 0.1, 0.15],
    "invalid_rate": [0.0, 0.02, 0.1, 0.2, 0.4],
    "command_latency": [0, 1, 2, 3, 4],
}


def scan_arg(**changes):
    fields = dict(LDS02, **changes)
    body = ", ".join(f'{k} = "{v}"' if isinstance(v, str) else f"{k} = {v}"
                     for k, v in fields.items())
    return "{ " + body + " }"


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--trainer", default=str(ROOT / "target/release/trainer-host"))
    parser.add_argument("--episodes", type=int, default=50)
    args = parser.parse_args()
    rows = []
    for model, path in MODELS.items():
        for world in WORLDS:
            for knob, values in KNOBS.items():
                for value in values:
                    scan, drive = scan_arg(), "none"
                    if knob == "command_latency":
                        drive = f"{{ command_latency = {value} }}"
                    else:
                        scan = scan_arg(**{knob: value})
                    out = subprocess.run(
                        [args.trainer, "eval", "--model", str(path), "--scenario", world,
                         "--episodes", str(args.episodes), "--seed", "3000", "--scan", scan,
                         "--drive", drive, "--json"],
                        check=True, capture_output=True, text=True).stdout
                    r = json.loads(out)
                    rows.append(dict(model=model, scenario=world, knob=knob, value=value,
                                     episodes=r["episodes"], success_rate=r["success_rate"],
                                     goals_per_episode=r["goals_per_episode"],
                                     stall_rate=r["stall_rate"]))
                    print(f"{model} {world} {knob}={value}: {100 * r['success_rate']:.0f}% "
                          f"{r['goals_per_episode']:.2f} goals")
    with open(HERE / "robustness.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    (HERE / "robustness.svg").write_text(svg(rows))


def svg(rows):
    """Six panels (rows: collision-free %, goals per episode; columns: the knobs), one line per
    model and world. Plain SVG: no plotting package needed."""
    pw, ph, left, top = 300, 200, 60, 40
    colours = {("turtlenav-general", "static"): "#1f77b4", ("turtlenav-general", "crowd"): "#6baed6",
               ("per-d2mqn-static", "static"): "#d62728", ("per-d2mqn-static", "crowd"): "#ff9896"}
    parts = []
    width, height = left + 3 * (pw + 40), top + 2 * (ph + 60) + 60
    for col, (knob, values) in enumerate(KNOBS.items()):
        for row, (key, top_value, label) in enumerate(
                [("success_rate", 1.0, "collision-free %"), ("goals_per_episode", 8.0, "goals/episode")]):
            x0, y0 = left + col * (pw + 40), top + row * (ph + 60)
            parts.append(f'<rect x="{x0}" y="{y0}" width="{pw}" height="{ph}" fill="none" stroke="#999"/>')
            parts.append(f'<text x="{x0 + pw / 2}" y="{y0 + ph + 30}" text-anchor="middle" font-size="12">{knob}</text>')
            parts.append(f'<text x="{x0 - 40}" y="{y0 + ph / 2}" font-size="11" transform="rotate(-90 {x0 - 40} {y0 + ph / 2})" text-anchor="middle">{label}</text>')
            vmax = max(values)
            for k, v in enumerate(values):
                x = x0 + pw * v / vmax
                parts.append(f'<text x="{x}" y="{y0 + ph + 14}" text-anchor="middle" font-size="10">{v}</text>')
            for frac in (0, 0.5, 1):
                y = y0 + ph * (1 - frac)
                shown = f"{100 * frac * top_value:.0f}" if key == "success_rate" else f"{frac * top_value:.0f}"
                parts.append(f'<text x="{x0 - 4}" y="{y + 4}" text-anchor="end" font-size="10">{shown}</text>')
            for (model, world), colour in colours.items():
                pts = [(r["value"], r[key]) for r in rows
                       if r["model"] == model and r["scenario"] == world and r["knob"] == knob]
                path = " ".join(f"{x0 + pw * v / vmax:.1f},{y0 + ph * (1 - min(y, top_value) / top_value):.1f}"
                                for v, y in pts)
                parts.append(f'<polyline points="{path}" fill="none" stroke="{colour}" stroke-width="2"/>')
    for k, ((model, world), colour) in enumerate(colours.items()):
        y = height - 40 + 14 * (k // 2)
        x = left + 320 * (k % 2)
        parts.append(f'<line x1="{x}" y1="{y}" x2="{x + 20}" y2="{y}" stroke="{colour}" stroke-width="2"/>')
        parts.append(f'<text x="{x + 26}" y="{y + 4}" font-size="11">{model} in {world}</text>')
    title = "Greedy int8, 50 episodes of eval seed 3000 a point; one knob at a time from the LDS-02 preset"
    return (f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" font-family="sans-serif">'
            f'<rect width="100%" height="100%" fill="white"/><text x="{left}" y="20" font-size="13">{title}</text>'
            + "".join(parts) + "</svg>\n")


if __name__ == "__main__":
    main()
