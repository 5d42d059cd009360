#!/usr/bin/env bash
# Installs libtorch 2.15.0 (what tch 0.27 / torch-sys expect) for trainer-host, idempotently.
#
# libtorch comes from PyPI: the CPU+CUDA `torch==2.15.0` wheel plus the two small NVIDIA wheels its
# libraries link against (cudart, cupti), installed with `pip install --no-deps --target` so that
# `DIR/torch` and `DIR/nvidia` sit side by side and the libraries' own RPATH finds each other.
# (A plain `pip install torch` works too but pulls ~3.2 GB of CUDA wheels.)
#
# The install lives in a cache outside the repository, shared by every checkout on this machine
# (a CI clone included), and the repository links to it from `.deps/libtorch` (git-ignored).
# `.cargo/config.toml` points LIBTORCH at `.deps/libtorch/torch`, one fixed path, so torch-sys is
# built once and not again. The install goes to a temporary folder renamed into place at the end:
# a download killed half-way leaves no half cache behind.
#
# Environment: TURTLENAV_CACHE overrides the cache root
# (default ${XDG_CACHE_HOME:-$HOME/.cache}/turtlenav).
set -euo pipefail
# shellcheck source=lib.sh
. "$(dirname "${BASH_SOURCE[0]}")/lib.sh"
cd "$TURTLENAV_ROOT"

torch_version=2.15.0
cache_root=${TURTLENAV_CACHE:-${XDG_CACHE_HOME:-$HOME/.cache}/turtlenav}
cache="$cache_root/torch-$torch_version"
link=.deps/libtorch

if [[ ! -f "$cache/.complete" ]]; then
  mkdir -p "$cache_root"
  tmp=$(mktemp -d "$cache_root/.torch-$torch_version.XXXXXX")
  at_exit rm -rf "$tmp"
  log "downloading torch==$torch_version and its CUDA runtime wheels into $cache (about 550 MB)"
  python3 -m pip install --quiet --no-deps --no-compile --target "$tmp" \
    "torch==$torch_version" 'nvidia-cuda-runtime==13.2.86.*' 'nvidia-cuda-cupti==13.2.86.*'
  [[ -f "$tmp/torch/lib/libtorch_cpu.so" ]] || die "the torch wheel has no torch/lib/libtorch_cpu.so"
  touch "$tmp/.complete"
  rm -rf "$cache"
  mv "$tmp" "$cache" # the clean-up at exit then finds nothing to remove
  log "installed $cache"
fi

mkdir -p "$(dirname "$link")"
if [[ "$(readlink "$link" 2>/dev/null)" != "$cache" ]]; then
  rm -rf "$link"
  ln -s "$cache" "$link"
  log "linked $link -> $cache"
fi
