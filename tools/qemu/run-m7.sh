#!/usr/bin/env bash
# The Cortex-M7 check (targets: docs/SPEC.md section 20): writes the model and test vectors on the
# host, builds the firmware (firmware-demo/m7) for thumbv7em-none-eabihf, runs it under
# `qemu-system-arm -machine mps2-an500` with semihosting, and fails unless every frame and action
# matches the host's. First proves the check can fail: firmwares given one wrong expected action
# and one wrong expected frame must exit 4 and 3. Also runs rustfmt, clippy and the generator's
# host tests (vector formats, in-memory bus) on the two crates, which the workspace's lints and
# tests do not see. Idempotent set-up; safe to run again.
#
#   tools/qemu/run-m7.sh [MODEL...]
#
# Models: the arguments, each replayed in turn (the lints, host tests and self-check run once,
# on the first); without any, $M7_MODEL if set (a model file, or `seeded`: policy-core's writer
# from fixed seeded weights), else the tools' default model (tools/lib.sh `default_model`:
# $TURTLENAV_MODEL, else runs/default/policy.postcard if a training run exported one, else the
# committed trained model models/per-d2mqn-static.postcard: runs/ is not committed). The vectors
# of the last model stay in firmware-demo/m7/vectors (tools/qemu/measure-m7.sh reads them).
set -euo pipefail
# shellcheck source=../lib.sh
. "$(dirname "${BASH_SOURCE[0]}")/../lib.sh"
cd "$TURTLENAV_ROOT"
lint_builds
m7=firmware-demo/m7
target=thumbv7em-none-eabihf
elf=$m7/target/$target/release/firmware-demo-m7

# Set-up: the rustup target and QEMU.
grep -qx "$target" <<<"$(rustup target list --installed)" || rustup target add "$target"
need_debian_packages qemu-system-arm

models=("$@")
((${#models[@]})) || models=("${M7_MODEL:-$(default_model)}")

# Writes $m7/vectors for the model $1 (a file, or `seeded`).
write_vectors() {
  local model_args=()
  if [[ "$1" == seeded ]]; then
    log "writing vectors (model: seeded weights)"
  else
    [[ -f "$1" ]] || die "no model file $1"
    model_args=(--model "$1")
    log "writing vectors (model: $1, $(describe_model "$1"))"
  fi
  cargo run --release --quiet --manifest-path "$m7/gen/Cargo.toml" --target-dir "$m7/target" -- \
    --out "$m7/vectors" "${model_args[@]}"
}
write_vectors "${models[0]}"

log "rustfmt (firmware and generator); clippy lints both in their builds (tools/lib.sh lint_builds)"
(cd "$m7" && cargo fmt --check && cd gen && cargo fmt --check)
log "host tests of the vector formats and the in-memory bus"
cargo test --release --quiet --manifest-path "$m7/gen/Cargo.toml" --target-dir "$m7/target"

# Boots the firmware built from the vectors in $1; prints its output; returns QEMU's exit status.
run_firmware() {
  (cd "$m7" && M7_VECTORS_DIR="$1" cargo build --release --quiet)
  timeout 120 qemu-system-arm -machine mps2-an500 -cpu cortex-m7 -nographic -monitor none \
    -serial none -semihosting-config enable=on,target=native -kernel "$elf"
}

# The check must be able to fail: one wrong expected action, then one wrong expected frame byte.
tampered=$(mktemp -d)
at_exit rm -rf "$tampered"
cp "$m7"/vectors/* "$tampered"/
python3 - "$tampered" <<'PY'
import sys, pathlib
d = pathlib.Path(sys.argv[1])
s = bytearray((d / "states.tb3s").read_bytes())
s[10 + 116] = (s[10 + 116] + 1) % 5          # first state record's action
(d / "states-bad.tb3s").write_bytes(s)
f = bytearray((d / "frames.tb3v").read_bytes())
n_rx = int.from_bytes(f[6:10], "little")
f[14 + 20 * n_rx + 9] ^= 0x01                  # first sent frame's first data byte
(d / "frames-bad.tb3v").write_bytes(f)
PY
expect_exit() {
  local want=$1 dir=$2 rc=0
  run_firmware "$dir" >"$tampered/out.txt" 2>&1 || rc=$?
  if [[ $rc -ne $want ]]; then
    cat "$tampered/out.txt" >&2
    log "FAIL: tampered vectors in $dir gave exit $rc, expected $want"
    exit 1
  fi
}
mkdir -p "$tampered/a" "$tampered/f"
cp "$tampered"/model.tb3q "$tampered"/frames.tb3v "$tampered/a"/
cp "$tampered"/states-bad.tb3s "$tampered/a/states.tb3s"
cp "$tampered"/model.tb3q "$tampered"/states.tb3s "$tampered/f"/
cp "$tampered"/frames-bad.tb3v "$tampered/f/frames.tb3v"
expect_exit 4 "$tampered/a"
expect_exit 3 "$tampered/f"
log "self-check: a wrong action exits 4, a wrong frame exits 3"

for i in "${!models[@]}"; do
  ((i == 0)) || write_vectors "${models[i]}"
  rc=0
  run_firmware "$PWD/$m7/vectors" || rc=$?
  if [[ $rc -ne 0 ]]; then
    log "FAIL: the Cortex-M7 firmware exited $rc on ${models[i]} (README: 3 frames differ, 4" \
      "actions differ)"
    exit 1
  fi
  log "ok: every frame and action on the Cortex-M7 matches the host (${models[i]})"
done
