#!/usr/bin/env bash
# The trainer-host update (PER-D2MQN, batch 64, one thread) against the same update in PyTorch
# eager, side by side on this machine; prints both and the ratio.
#
# Python's `import torch` loads libtorch_cuda and so needs the CUDA wheels that the libtorch set-up
# leaves out (cuDNN, cuBLAS, NCCL, ...): the first run installs the complete torch 2.15.0 (about
# 3.2 GB, all from PyPI) into ${TURTLENAV_CACHE:-~/.cache/turtlenav}/torch-2.15.0-python, into a
# temporary folder renamed into place, and later runs reuse it.
# Usage: tools/bench/update_bench.sh [UPDATES [REPEATS]]
set -euo pipefail
# shellcheck source=../lib.sh
. "$(dirname "${BASH_SOURCE[0]}")/../lib.sh"
cd "$TURTLENAV_ROOT"
log_tag=bench

updates=${1:-2000}
repeats=${2:-5}
cache_root=${TURTLENAV_CACHE:-${XDG_CACHE_HOME:-$HOME/.cache}/turtlenav}
pydir="$cache_root/torch-2.15.0-python"
if [[ ! -f "$pydir/.complete" ]]; then
  mkdir -p "$cache_root"
  tmp=$(mktemp -d "$cache_root/.torch-python.XXXXXX")
  at_exit rm -rf "$tmp"
  log "installing torch==2.15.0 with its dependencies into $pydir"
  python3 -m pip install --quiet --no-compile --target "$tmp" torch==2.15.0
  touch "$tmp/.complete"
  rm -rf "$pydir"
  mv "$tmp" "$pydir" # the clean-up at exit then finds nothing to remove
fi

cargo build --release -p trainer-host
bin=target/release/trainer-host
tch_line=$("$bin" bench --updates "$updates" --repeats "$repeats" --threads 1)
py_line=$(OMP_NUM_THREADS=1 PYTHONPATH="$pydir" python3 -W ignore tools/bench/update_bench.py \
  --updates "$updates" --repeats "$repeats" --threads 1)
py_tensor_line=$(OMP_NUM_THREADS=1 PYTHONPATH="$pydir" python3 -W ignore \
  tools/bench/update_bench.py --updates "$updates" --repeats "$repeats" --threads 1 --tensor-only)
echo "tch:     $tch_line"
echo "pytorch: $py_line"
echo "pytorch: $py_tensor_line"
median() { sed -E 's/.*: ([0-9.]+) us\/update \(median\).*/\1/' <<<"$1"; }
python3 - "$(median "$tch_line")" "$(median "$py_line")" "$(median "$py_tensor_line")" <<'PY'
import sys
tch, py, py_tensor = map(float, sys.argv[1:])
print(f"ratio: PyTorch eager / tch = {py / tch:.2f}x (same update, sum tree in Python)")
print(f"ratio: PyTorch eager tensor work alone / tch full update = {py_tensor / tch:.2f}x")
PY
