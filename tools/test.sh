#!/usr/bin/env bash
# The whole test suite, as CI runs it (.ci/run calls this). Installs what it needs first.
set -euo pipefail
# shellcheck source=lib.sh
. "$(dirname "${BASH_SOURCE[0]}")/lib.sh"
cd "$TURTLENAV_ROOT"

# Each step's start, also as CSV (target/test-steps.csv: step,start_s,seconds; the last row is the
# whole suite), the form that docs/PERFORMANCE.md's suite table is made from.
steps_csv=target/test-steps.csv
mkdir -p target
printf 'step,start_s,seconds\n' >"$steps_csv.partial"
step_name="" step_start=0
end_step() {
  [[ -z $step_name ]] || printf '"%s",%d,%d\n' "${step_name//\"/\'}" "$step_start" \
    "$((SECONDS - step_start))" >>"$steps_csv.partial"
}
step() {
  end_step
  step_name=$* step_start=$SECONDS
  # Free disk beside the time: the suite's build folders are tens of GB, and a full disk fails a
  # step with a message that names neither (docs/PERFORMANCE.md, "The test suite").
  printf '\n==> %s   (%d s into the suite, %s free)\n' "$*" "$SECONDS" \
    "$(df -h --output=avail . | tail -1 | tr -d ' ')" >&2
}

# A fresh clone (CI) never reuses incremental caches, and writing them costs compile time and disk.
if [[ -n ${CI:-} ]]; then export CARGO_INCREMENTAL=0; fi
# Clippy, warnings as errors, in every build of our crates below (tools/lib.sh): one compile
# lints and builds them, where `cargo clippy` beside `cargo test` checked every dependency again.
lint_builds

step "set-up"
tools/setup.sh

step "shell scripts: bash -n, shellcheck, tools/lib.sh's tests"
mapfile -t scripts < <(find tools -name '*.sh' | sort)
for script in "${scripts[@]}"; do bash -n "$script"; done
shellcheck "${scripts[@]}" # tools/.shellcheckrc: follow sourced files (tools/lib.sh)
log "${#scripts[@]} scripts clean"
tools/lib-test.sh

step "tracked files: no build products (ELF, shared object, archive, wheel)"
tools/check-tracked.sh

step "docs/results/check_report.py (the reports' tables against their CSV files)"
# It exits 1 on a mismatch; the count line also proves that it found cells to check.
for report_dir in docs/results docs/results/ranking-10 docs/results/new-scenarios; do
  report_check=$(python3 docs/results/check_report.py "$report_dir")
  echo "$report_dir: $report_check"
  grep -qE '^[1-9][0-9]* cells checked, 0 mismatches' <<<"$report_check" ||
    die "check_report.py checked no cell of $report_dir"
done

step "docs: every docs/SPEC.md section and repository path the docs name exists (tools/check-docs.py)"
doc_check=$(python3 tools/check-docs.py) || die "tools/check-docs.py: $doc_check"
echo "$doc_check"
grep -qE '^[1-9][0-9]* section references, [1-9][0-9]* paths checked, 0 wrong' <<<"$doc_check" ||
  die "tools/check-docs.py checked nothing"

step "code shape: no import circle (tools/module-graph.py), no function over 100 lines (tools/long-functions.py), the wheel built from the workspace's builds (tools/py/check-resolution.py)"
python3 tools/module-graph.py --self-test
python3 tools/module-graph.py --check
python3 tools/long-functions.py --check
python3 tools/py/check-resolution.py --check

step "cargo fmt --check"
cargo fmt --all --check

step "no_std checks"
tools/check-nostd.sh

step "sim-host's library with each robot alone (check-builds/; without either: the wheel's, in the Python step)"
# Each on the workspace's builds of everything under sim-host (tools/py/check-resolution.py checks
# that), so only sim-host itself is compiled again, and linted. The library without its CLI and
# robots is the wheel's sim-host, which the Python step builds and lints.
cargo build -q -p sim-host-bus-build
cargo build -q -p sim-host-ros2-build
if cargo tree -p sim-host --no-default-features -e normal --prefix none |
  grep -E '^(socketcan|clap|anyhow|ros2-client|turtlenav-ros2) '; then
  die "sim-host's library pulls the CLI, bus or ROS 2 dependencies above"
fi

step "cargo test (clippy in the build: lib, bins, tests, examples; then the benchmarks built)"
# Tests that cannot run on this machine record themselves here (trainer-host/tests/common):
# printed and counted below, not passed in silence.
skipped_file=target/tmp/skipped-tests.txt
rm -f "$skipped_file"
cargo test --workspace
# `cargo clippy --all-targets` also covered the benchmarks, which `cargo test` does not build.
cargo test --workspace --benches --no-run --quiet
if [[ -s $skipped_file ]]; then
  log "$(wc -l <"$skipped_file") test(s) skipped on this machine:"
  sed 's/^/  skipped: /' "$skipped_file" >&2
else
  log "0 tests skipped"
fi

step "ROS 2: turtlenav-ros2 against CycloneDDS, and driving sim-host ros2-robot = trainer-host eval"
tools/ros2/run-tests.sh

step "aarch64 (the robot's Raspberry Pi): policy-core and turtlenav-ros2 under qemu-aarch64"
tools/aarch64/test.sh

step "Python package turtlenav (py/): wheel, check_env, vector env, Policy, TensorBoard reader"
tools/py/test.sh

step "Slurm executor: compare --executor slurm on a single-node Slurm (Debian packages)"
tools/slurm/test.sh

# 30 s per target from the committed seeds reach about 97% of the edges that 60 s reach
# (docs/PERFORMANCE.md, "Fuzzing"); longer runs are `tools/fuzz.sh SECONDS`.
step "fuzzing: ${FUZZ_SECONDS:-30} s per target (policy-core/fuzz)"
tools/fuzz.sh "${FUZZ_SECONDS:-30}"

step "Cortex-M7 firmware under QEMU: the default model, one on the state with motion, the generalist, the taught student"
tools/qemu/run-m7.sh "$(default_model)" models/per-d2mqn-dynamic-robotis-history.postcard \
  models/turtlenav-general.postcard models/turtlenav-taught.postcard

step "CAN bus tests (vcan0, in a qemu guest where the kernel has no SocketCAN)"
tools/vcan/run-bus-tests.sh

end_step
step_name="the whole suite" step_start=0
end_step
mv "$steps_csv.partial" "$steps_csv"
printf '\nall checks passed (step times: %s)\n' "$steps_csv" >&2
