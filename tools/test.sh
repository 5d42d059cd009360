#!/usr/bin/env bash
# The whole test suite, as CI runs it (.ci/run calls this). Installs what it needs first.
set -euo pipefail
cd "$(dirname "$0")/.."

step() { printf '\n==> %s\n' "$*" >&2; }

step "set-up"
tools/setup.sh

step "cargo fmt --check"
cargo fmt --all --check

step "cargo clippy"
cargo clippy --workspace --all-targets -- -D warnings

step "no_std checks"
tools/check-nostd.sh

step "cargo test"
cargo test --workspace

step "Cortex-M7 firmware under QEMU"
tools/qemu/run-m7.sh

step "CAN bus tests (vcan0, in a qemu guest where the kernel has no SocketCAN)"
tools/vcan/run-bus-tests.sh

printf '\nall checks passed\n' >&2
