#!/usr/bin/env bash
# Tests of tools/lib.sh (tools/test.sh runs them): clean-up at exit on success, failure and
# signals, waiting for a log line, stopping a process, lints in builds, the default model, a
# recipe's seeds run in parallel. About 4 s. Prints `N passed, 0 failed`; exits 1 on any failure.
set -euo pipefail
# shellcheck source=lib.sh
. "$(dirname "${BASH_SOURCE[0]}")/lib.sh"
log_tag="lib-test"

passed=0 failed=0
fails() { ! "$@" 2>/dev/null; } # COMMAND... fails (its log lines hidden)
check() { # NAME COMMAND...: COMMAND must succeed
  local name=$1
  shift
  if "$@"; then
    passed=$((passed + 1))
  else
    failed=$((failed + 1))
    log "FAIL: $name"
  fi
}

scratch=$(mktemp -d)
at_exit rm -rf "$scratch"
lib=$TURTLENAV_ROOT/tools/lib.sh

# A child script that registers clean-ups, then ends as $1 says; prints its exit status.
run_child() {
  local rc=0
  bash -c '
    set -euo pipefail
    . "$1"
    mkdir "$2/tmp"; at_exit rm -rf "$2/tmp"
    at_exit touch "$2/second-ran"
    at_exit false # a failing clean-up stops neither the others nor changes the status
    case $3 in
      ok) exit 0 ;;
      status) exit 7 ;;
      error) false ;;
      term) kill -TERM $$; sleep 5 ;;
    esac' child "$lib" "$scratch" "$1" || rc=$?
  echo "$rc"
}
for how in ok status error term; do
  rm -rf "$scratch/second-ran"
  rc=$(run_child "$how")
  want=$(case $how in ok) echo 0 ;; status) echo 7 ;; error) echo 1 ;; term) echo 143 ;; esac)
  check "at_exit, $how: exit status $rc, want $want" test "$rc" = "$want"
  check "at_exit, $how: temporary directory removed" test ! -e "$scratch/tmp"
  check "at_exit, $how: every clean-up ran" test -e "$scratch/second-ran"
done

# wait_for_line: found while the process runs; fails at once when the process dies without it
# (well before the timeout); fails after the timeout without a process.
log_file=$scratch/fw.log
: >"$log_file"
(sleep 0.3 && echo "firmware-demo: listening on vcan0" >>"$log_file" && sleep 30) &
pid=$!
check "wait_for_line finds the line" wait_for_line "$log_file" '^firmware-demo: listening' 10 "$pid"
start=$SECONDS
rc=0
stop_process "$pid" TERM 5 || rc=$?
check "stop_process returns the status of a process it ended (TERM: 143, got $rc)" test "$rc" = 143
check "stop_process ends it well before its 30 s" test $((SECONDS - start)) -lt 5
check "stop_process left no process" _process_gone "$pid"

echo "other" >"$log_file"
(exit 3) &
pid=$!
start=$SECONDS
check "wait_for_line fails when the process died without the line" \
  fails wait_for_line "$log_file" listening 20 "$pid"
check "... at once, not at the timeout" test $((SECONDS - start)) -lt 5
rc=0
stop_process "$pid" || rc=$?
check "stop_process reaps an ended process and returns its status (3, got $rc)" test "$rc" = 3
check "wait_for_line fails after its timeout" fails wait_for_line "$log_file" listening 1

# lint_builds: a build under it fails on a clippy lint and on a compiler warning, and names both;
# the same crate builds clean without them.
canary=$scratch/lint-canary
mkdir -p "$canary/src"
printf '[package]\nname = "lint-canary"\nversion = "0.1.0"\nedition = "2021"\n[workspace]\n' \
  >"$canary/Cargo.toml"
printf 'fn len(v: &Vec<u8>) -> usize { let unused = 1; v.len() }\nfn main() { len(&vec![]); }\n' \
  >"$canary/src/main.rs"
lint_output=$(lint_builds && cargo build -q --manifest-path "$canary/Cargo.toml" 2>&1) &&
  lint_rc=0 || lint_rc=$?
check "lint_builds: a build with a lint fails" test "$lint_rc" != 0
check "lint_builds: ... on clippy's ptr_arg" grep -q 'clippy::ptr.arg' <<<"$lint_output"
check "lint_builds: ... and on rustc's unused_variables" grep -q 'unused.variables' <<<"$lint_output"
plain_build() { env -u RUSTC_WORKSPACE_WRAPPER -u CLIPPY_ARGS "$@" 2>/dev/null; }
check "lint_builds: the canary builds without it" \
  plain_build cargo build -q --manifest-path "$canary/Cargo.toml"

# default_model / describe_model.
check "default_model: TURTLENAV_MODEL first" \
  test "$(TURTLENAV_MODEL=/x/m.postcard default_model)" = /x/m.postcard
committed=$TURTLENAV_ROOT/models/per-d2mqn-static.postcard
if [[ ! -f $TURTLENAV_ROOT/runs/default/policy.postcard ]]; then
  check "default_model: the committed model without a training run" \
    test "$(TURTLENAV_MODEL='' default_model)" = "$committed"
fi
check "describe_model: the committed model" \
  test "$(describe_model "$committed")" = "trained (models/per-d2mqn-static.postcard, committed)"
check "describe_model: any other file is given" test "$(describe_model /x/m.postcard)" = given

# for_each_seed: every seed runs, never more than the limit at once, and a failed one fails it.
seed_job() { # SEED: notes how many ran beside it, then fails for seed 3
  touch "$scratch/running-$1"
  sleep 0.2
  find "$scratch" -name 'running-*' | wc -l >"$scratch/beside-$1"
  rm "$scratch/running-$1"
  test "$1" != 3
}
check "for_each_seed: seeds 1 2 4 all run" for_each_seed 2 seed_job 1 2 4
check "for_each_seed: never more than the limit at once" \
  test "$(cat "$scratch"/beside-{1,2,4} | sort -n | tail -1)" -le 2
rm "$scratch"/beside-*
check "for_each_seed: a failed seed fails it" fails for_each_seed 2 seed_job 1 3 4
check "for_each_seed: ... after the others ran" test -f "$scratch/beside-4"

echo "$passed passed, $failed failed"
((failed == 0))
