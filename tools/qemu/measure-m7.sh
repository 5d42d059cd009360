#!/usr/bin/env bash
# Cortex-M7 figures for docs/PERFORMANCE.md (targets: docs/SPEC.md section 20): exact instructions
# per full inference (state assembly + network + argmax: `firmware_demo_m7::full_inference`, callees
# included) with the SMLAD and the portable int8 kernel, counted by a QEMU TCG plugin
# (insn-count.c); section sizes of the firmware ELF; stack high-water marks (painted stack, reported
# by the firmware). Runs tools/qemu/run-m7.sh first (vectors, checks). Prints Markdown tables
# (tools/qemu/figures.py, from the JSON the plugin and the firmware print), and checks the figures
# against the model's layout's budget (policy_core::model::M7Budget, docs/SPEC.md
# section 20): exits 1 when the SMLAD build's worst inference is over it (the firmware itself exits
# 7 on flash or RAM).
#   tools/qemu/measure-m7.sh [MODEL] [--json FILE]
# MODEL: as run-m7.sh's first (default: $M7_MODEL, else the tools' default model). --json FILE: the
# figures as JSON (model, layout, instructions min/mean/max per kernel, flash, RAM, budget, verdict).
set -euo pipefail
# shellcheck source=../lib.sh
. "$(dirname "${BASH_SOURCE[0]}")/../lib.sh"
cd "$TURTLENAV_ROOT"
m7=firmware-demo/m7
elf=$m7/target/thumbv7em-none-eabihf/release/firmware-demo-m7
work=$m7/target/measure
mkdir -p "$work"
model_arg=() json_arg=()
while (($#)); do
  case $1 in
  --json)
    json_arg=(--json "${2:?--json needs a file}")
    shift 2
    ;;
  *)
    model_arg=("$1")
    shift
    ;;
  esac
done

need_debian_packages gcc # for the plugin
gcc -O2 -Wall -Wextra -Werror -shared -fPIC -fvisibility=hidden \
  -o "$work/insn-count.so" tools/qemu/insn-count.c

tools/qemu/run-m7.sh "${model_arg[@]}"

# Builds with cargo flags "$2..", runs under the plugin; output in $work/$1.txt (the plugin's
# `insn-count: {...}` line and the firmware's `m7: figures: {...}`), ELF in $work/$1.elf.
measure() {
  local name=$1
  shift
  (cd "$m7" && cargo build --release --quiet "$@")
  cp "$elf" "$work/$name.elf"
  local fn caller
  fn=$(range_of "$work/$name.elf" firmware_demo_m7::full_inference)
  caller=$(range_of "$work/$name.elf" firmware_demo_m7::check_states)
  timeout 120 qemu-system-arm -machine mps2-an500 -cpu cortex-m7 -nographic -monitor none \
    -serial none -semihosting-config enable=on,target=native \
    -plugin "$work/insn-count.so,fn=$fn,caller=$caller" -d plugin \
    -kernel "$work/$name.elf" >"$work/$name.txt" 2>&1 || {
    cat "$work/$name.txt" >&2
    die "the $name firmware failed under the plugin"
  }
}
measure portable --features portable-kernel
measure smlad # last, so the ELF left in target/ is the default build

# The tables, the stack figures and the verdict, from the JSON lines of the plugin and the firmware.
python3 tools/qemu/figures.py m7 "$work" "${json_arg[@]}"
