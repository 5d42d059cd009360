"""The reports of the instruction-count scripts, written from the JSON their runs print.

    python3 tools/qemu/figures.py m7 WORK [--json FILE]     (tools/qemu/measure-m7.sh)
    python3 tools/qemu/figures.py neon WORK MODEL           (tools/aarch64/measure-neon.sh)

WORK is the script's folder: per kernel NAME, NAME.txt (everything the run printed) and NAME.elf.
Each run prints its figures as one JSON object on a line of its own, after a prefix:
- `insn-count: {...}`: the TCG plugin tools/qemu/insn-count.c (calls, min, mean, max, ...);
- `m7: figures: {...}`: the Cortex-M7 firmware (firmware-demo/m7/src/main.rs `Figures`);
- `{...}` alone: the NEON runner (policy-core examples/inference_loop.rs: kernel, checksum).
The names are taken from the JSON. `m7` prints the Markdown tables, the stack figures and the
verdict against the model's budget (exit 1 when the SMLAD build's worst inference is over it),
and with --json writes the report; `neon` prints its table and each build's checksum.
"""

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent.parent
# Multiply-adds of the paper's network (28 -> 64 -> 128 -> 6): the per-multiply-add column's divisor.
MACS = 10752


def json_line(path, prefix):
    """The JSON object on the first line of PATH that is PREFIX followed by `{`."""
    for line in Path(path).read_text(errors="replace").splitlines():
        if line.startswith(prefix + "{"):
            return json.loads(line[len(prefix):])
    sys.exit(f"figures.py: no line '{prefix}{{...}}' in {path}")


def counts(work, name):
    """The plugin's counts of run NAME."""
    return json_line(work / f"{name}.txt", "insn-count: ")


def kernel_table(what, runs):
    """Markdown: one row per (name, counts) in RUNS; the header's state count from the first."""
    calls = runs[0][1]["calls"]
    lines = [
        f"| kernel | instructions per {what} (min / mean / max over {calls} states) "
        f"| per multiply-add (mean / {MACS}) |",
        "|---|---|---|",
    ]
    for name, c in runs:
        lines.append(f"| {name} | {c['min']} / {c['mean']:.1f} / {c['max']} "
                     f"| {c['mean'] / MACS:.2f} |")
    return lines


def symbol_size(elf, name):
    """Bytes of the symbol NAME in ELF (nm -S -C)."""
    for line in subprocess.run(["nm", "-S", "-C", elf], capture_output=True, text=True,
                               check=True).stdout.splitlines():
        parts = line.split(maxsplit=3)
        if len(parts) == 4 and parts[3] == name:
            return int(parts[1], 16)
    sys.exit(f"figures.py: no symbol {name} in {elf}")


def section_sizes(elf):
    """Bytes of each section of ELF (size -A)."""
    out = subprocess.run(["size", "-A", elf], capture_output=True, text=True, check=True).stdout
    rows = (line.split() for line in out.splitlines())
    return {r[0]: int(r[1]) for r in rows if len(r) >= 2 and r[1].isdigit()}


def m7(args):
    work = Path(args.work)
    smlad, portable = counts(work, "smlad"), counts(work, "portable")
    fig = {k: json_line(work / f"{k}.txt", "m7: figures: ") for k in ("smlad", "portable")}
    elf = work / "smlad.elf"
    lines = ["", *kernel_table("full inference", [("smlad", smlad), ("portable", portable)]), ""]
    lines += ["| section (SMLAD build) | bytes |", "|---|---|"]
    sizes = section_sizes(elf)
    lines += [f"| `{s}` | {sizes[s]} |" for s in (".vector_table", ".text", ".rodata", ".data",
                                                   ".bss")]
    lines.append(f"| model file (in `.rodata`) | {fig['smlad']['model_bytes']} |")
    for f in ("policy_core::model::Model::infer", "policy_core::state::assemble_state"):
        lines.append(f"| `{f}` code | {symbol_size(elf, f)} |")
    lines.append("")
    s = fig["smlad"]
    lines.append(f"    smlad:    model {s['model_bytes']} bytes, {s['layout']} state; Model struct "
                 f"{s['model_struct_bytes']} bytes; network on the {s['network_kernel']} kernel")
    for k in ("smlad", "portable"):
        f = fig[k]
        lines.append(f"    {k + ':':<9} stack: peak {f['stack_peak']} bytes over the whole run "
                     f"({f['stack_peak_replay']} up to the end of the replay), "
                     f"{f['stack_inference']} bytes below main for check_states + full_inference "
                     f"(region {f['stack_region']} bytes)")
    lines.append(f"    smlad:    kernel: SMLAD vs portable on {s['kernel_cases']} cases, "
                 f"{s['kernel_failures']} differ")
    print("\n".join(lines))

    report = {
        "layout": s["layout"],
        "model_bytes": s["model_bytes"],
        "inference_ram_bytes": s["inference_ram"],
        "instructions": {
            k: {m: float(c[m]) for m in ("min", "mean", "max")}
            for k, c in (("smlad", smlad), ("portable", portable))
        },
        "budget": {k: s["budget_" + k] for k in ("flash", "ram", "instructions")},
    }
    report["within_budget"] = (
        s["within_flash_and_ram"]
        and report["instructions"]["smlad"]["max"] <= report["budget"]["instructions"]
    )
    if args.json:
        with open(args.json, "w") as f:
            json.dump(report, f, indent=2)
            f.write("\n")
    b = report["budget"]
    print(f"\nbudget ({report['layout']} state): flash {report['model_bytes']} of {b['flash']} "
          f"bytes, RAM {report['inference_ram_bytes']} of {b['ram']}, instructions (SMLAD, worst) "
          f"{report['instructions']['smlad']['max']:.0f} of {b['instructions']}: "
          + ("within" if report["within_budget"] else "OVER"))
    return 0 if report["within_budget"] else 1


def neon(args):
    work = Path(args.work)
    model = os.path.abspath(args.model)
    shown = os.path.relpath(model, ROOT) if model.startswith(f"{ROOT}/") else model
    runs = [(k, counts(work, k)) for k in ("neon", "portable")]
    lines = [f"model: {shown}", "", *kernel_table("inference", runs)]
    for k, _ in runs:
        out = json_line(work / f"{k}.txt", "")
        lines.append(f"kernel {out['kernel']} checksum {out['checksum']}")
    print("\n".join(lines))
    return 0


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="report", required=True)
    a = sub.add_parser("m7", help="the Cortex-M7 figures (tools/qemu/measure-m7.sh)")
    a.add_argument("work")
    a.add_argument("--json", help="write the report (budget verdict) as JSON to this file")
    a.set_defaults(run=m7)
    a = sub.add_parser("neon", help="the aarch64 figures (tools/aarch64/measure-neon.sh)")
    a.add_argument("work")
    a.add_argument("model")
    a.set_defaults(run=neon)
    args = p.parse_args()
    return args.run(args)


if __name__ == "__main__":
    sys.exit(main())
