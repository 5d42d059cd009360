#!/usr/bin/env bash
# Instructions per int8 inference on aarch64 (the TurtleBot3's Raspberry Pi 4), NEON kernel and
# portable kernel, for docs/PERFORMANCE.md: policy-core's examples/inference_loop.rs (100 fixed
# states through Model::infer), built static and non-PIE so that nm's addresses are the run's,
# counted under qemu-aarch64 by the TCG plugin of the Cortex-M7 figures (tools/qemu/insn-count.c:
# every instruction from entering `infer_once` to returning into `infer_all`, callees included).
# Usage: tools/aarch64/measure-neon.sh [MODEL]. Prints a Markdown table (tools/qemu/figures.py, from
# the JSON lines of the plugin, `insn-count: {...}`, and of the runner: kernel and checksum).
set -euo pipefail
# shellcheck source=../lib.sh
. "$(dirname "${BASH_SOURCE[0]}")/../lib.sh"
cd "$TURTLENAV_ROOT"
model=$(realpath "${1:-$(default_model)}")
work=target/aarch64-measure
mkdir -p "$work"
gcc -O2 -Wall -Wextra -Werror -shared -fPIC -fvisibility=hidden \
  -o "$work/insn-count.so" tools/qemu/insn-count.c

measure() {
  local name=$1
  shift
  CARGO_TARGET_DIR=$work/target RUSTFLAGS="-C target-feature=+crt-static -C relocation-model=static" \
    cargo build --quiet --release -p policy-core --example inference_loop \
    --target aarch64-unknown-linux-gnu "$@"
  local elf=$work/target/aarch64-unknown-linux-gnu/release/examples/inference_loop
  cp "$elf" "$work/$name.elf"
  local fn caller
  fn=$(range_of "$work/$name.elf" inference_loop::infer_once)
  caller=$(range_of "$work/$name.elf" inference_loop::infer_all)
  qemu-aarch64 -plugin "$work/insn-count.so,fn=$fn,caller=$caller" -d plugin \
    "$work/$name.elf" "$model" >"$work/$name.txt" 2>&1 || {
    cat "$work/$name.txt" >&2
    die "the $name build failed under the plugin"
  }
}
measure portable --features portable-kernel
measure neon

# The table and each build's checksum, from the JSON lines of the plugin and the runner.
python3 tools/qemu/figures.py neon "$work" "$model"
