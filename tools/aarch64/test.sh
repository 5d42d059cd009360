#!/usr/bin/env bash
# The robot's computer (Raspberry Pi 4, aarch64): policy-core (its NEON kernel linted in its build and checked
# bit for bit against the portable one) and turtlenav-ros2 built with Debian's cross gcc,
# policy-core's tests run under qemu-aarch64 (.cargo/config.toml's runner), then the ROS 2 peer
# tests with the aarch64 node under qemu-aarch64 against CycloneDDS on this machine.
set -euo pipefail
# shellcheck source=../lib.sh
. "$(dirname "${BASH_SOURCE[0]}")/../lib.sh"
cd "$TURTLENAV_ROOT"
log_tag=aarch64
target=aarch64-unknown-linux-gnu

# What only this machine shows: the NEON kernel (linted, and bit for bit against the portable one
# in policy-core's tests), the int8 network on it, and the node running there. The host's
# `cargo test` already runs turtlenav-ros2's tests and policy-core's property tests in full, so
# the node is only built here, and the property tests take 32 cases (of 256) under emulation.
lint_builds # clippy in the builds below (tools/lib.sh)
PROPTEST_CASES=32 cargo test --quiet -p policy-core --target "$target"
cargo build --quiet -p turtlenav-ros2 --bin turtlenav-ros2 --target "$target"
node="target/$target/debug/turtlenav-ros2"
[[ -x $node ]] || die "no aarch64 node at $node"
# ELF e_machine (bytes 18-19, little-endian) 0xb7: EM_AARCH64.
[[ $(od -An -tx1 -j18 -N2 "$node" | tr -d ' ') == b700 ]] || die "$node is not an aarch64 ELF"
TURTLENAV_NODE=$node TURTLENAV_NODE_RUNNER="qemu-aarch64 -L /usr/aarch64-linux-gnu" \
  tools/ros2/run-tests.sh
log "aarch64: policy-core's tests and the aarch64 node against CycloneDDS passed"
