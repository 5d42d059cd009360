#!/usr/bin/env bash
# The Slurm executor's test: `trainer-host compare --executor slurm` against a real single-node
# Slurm (tools/slurm/cluster.sh, brought up here and, if this script started it, stopped at the
# end). Checks, each against the local executor on the same matrix (runs are deterministic per
# seed, so the results must agree exactly: report.md's tables, every run's metrics.csv but its
# wall-time column, every exported model byte for byte):
#   1. --dry-run prints the batch script and submits and writes nothing;
#   2. a small matrix (2 algorithms x 1 scenario x 2 seeds) through sbatch, with a compare
#      SIGKILLed after its first finished run: the next call waits for the earlier call's jobs
#      and re-runs nothing;
#   3. Ctrl-C cancels the jobs (none left in the queue), and the next call submits only the runs
#      still unfinished (resumed from their checkpoints) without touching the finished ones;
#   4. transfer runs as a second array after the matrix (afterok);
#   5. failures give one error line naming the run and its log: no sbatch on PATH, a refused
#      submission (bad partition), a task that fails (and the transfer task it cancels).
# Tiny budgets: a run is seconds. Extra arguments: none.
set -euo pipefail
# shellcheck source=../lib.sh
. "$(dirname "${BASH_SOURCE[0]}")/../lib.sh"
cd "$TURTLENAV_ROOT"
log_tag="slurm-test"

# The workspace's binaries: selecting packages (`-p trainer-host`) resolves their dependencies'
# features apart from the workspace's and builds 18 of them again, tch and rapier2d among them.
cargo build -q --workspace --bins
bin=$TURTLENAV_ROOT/target/debug/trainer-host

if tools/slurm/cluster.sh status >/dev/null 2>&1; then
  SLURM_CONF=$(tools/slurm/cluster.sh up)
else
  SLURM_CONF=$(tools/slurm/cluster.sh up)
  at_exit "$TURTLENAV_ROOT/tools/slurm/cluster.sh" down
fi
export SLURM_CONF
# One node: the scratch directory is the "shared file system".
work=$(mktemp -d "${TMPDIR:-/tmp}/slurm-test.XXXXXX")
at_exit rm -rf "$work"
at_exit cd "$TURTLENAV_ROOT" # first: out of the directory before it goes
cd "$work"

# shellcheck disable=SC2054 # the commas are compare's list separators
tiny=(--episodes 3 --max-steps 40 --eval-episodes 2 --calibration-episodes 1 --checkpoint-every 1)
# shellcheck disable=SC2054
matrix=(--algos dqn,per-d2mqn --scenarios static --seeds 1,2 "${tiny[@]}")
# shellcheck disable=SC2054
transfer=(--algos pmr-dqn --scenarios static --seeds 1 --transfer-from static
  --transfer-to dynamic "${tiny[@]}")
slurm=(--executor slurm --poll-s 0.3)

# Fails unless FILE has a line matching the extended regular expression PATTERN.
expect_line() {
  grep -qE -- "$2" "$1" || {
    cat "$1" >&2
    die "no line matching '$2' in $1"
  }
}

# metrics.csv without its wall-time column (time/wall_s), the one column a rerun changes.
without_wall() {
  awk -F, 'NR == 1 { for (i = 1; i <= NF; i++) if ($i == "time/wall_s") w = i }
    { out = ""; for (i = 1; i <= NF; i++) if (i != w) out = out (i > 1 ? "," : "") $i; print out }' "$1"
}

# Fails unless comparisons A and B (their --out) hold the same results.
same_results() {
  local a=$1 b=$2 rel runs=0
  diff <(grep '^|' "$a/report.md") <(grep '^|' "$b/report.md") >&2 ||
    die "report.md's tables differ between $a and $b"
  while read -r rel; do
    diff <(without_wall "$a/$rel") <(without_wall "$b/$rel") >/dev/null ||
      die "$rel differs between $a and $b (beyond wall times)"
    cmp -s "$a/${rel%metrics.csv}policy.postcard" "$b/${rel%metrics.csv}policy.postcard" ||
      die "${rel%metrics.csv}policy.postcard differs between $a and $b"
    runs=$((runs + 1))
  done < <(cd "$a" && find . -name metrics.csv | sort)
  ((runs > 0)) || die "no runs in $a"
  [[ $(cd "$b" && find . -name metrics.csv | wc -l) == "$runs" ]] || die "$b has other runs than $a"
  log "$a and $b agree: report tables, $runs runs' metrics and models"
}

# Fails unless no task of the jobs submitted for OUT (OUT/slurm/submitted.csv, header
# id,name,tasks) is still queued or running.
no_live_jobs() {
  local ids
  [[ $(head -n 1 "$1/slurm/submitted.csv") == id,name,tasks ]] || die "$1/slurm/submitted.csv: bad header"
  ids=$(tail -n +2 "$1/slurm/submitted.csv" | cut -d, -f1 | paste -sd, -)
  [[ -n $ids ]] || die "no job recorded in $1/slurm/submitted.csv"
  [[ -z $(squeue -h -j "$ids" -t PENDING,RUNNING,COMPLETING -o %i 2>/dev/null) ]] ||
    die "jobs $ids still have live tasks: $(squeue -h -r -j "$ids" -o '%i %T' | paste -sd' ' -)"
}

# Waits (at most 300 s) until some run in DIR is finished, while PID runs.
wait_first_finished() {
  wait_until 300 _some_finished "$1" || die "no run in $1 finished within 300 s"
  kill -0 "$2" 2>/dev/null || die "compare ended before the first run was seen finished"
}
_some_finished() { [[ -n $(find "$1" -name compare.json -print -quit 2>/dev/null) ]]; }

log "reference: the local executor"
"$bin" compare "${matrix[@]}" --jobs 2 --out local >local.log
"$bin" compare "${transfer[@]}" --jobs 2 --out local-transfer >local-transfer.log

log "1. --dry-run"
"$bin" compare "${matrix[@]}" "${slurm[@]}" --dry-run --out dry >dry.log
expect_line dry.log '^#SBATCH --array=0-3$'
# shellcheck disable=SC2016 # a literal $ in the pattern
expect_line dry.log 'compare-task --plan .*/dry/slurm/matrix.plan.json --index "\$SLURM_ARRAY_TASK_ID"'
expect_line dry.log '^sbatch --parsable .*/dry/slurm/matrix.sbatch$'
[[ ! -e dry ]] || die "--dry-run wrote $work/dry"

log "2. the matrix through sbatch; the first call SIGKILLed after its first finished run"
"$bin" compare "${matrix[@]}" "${slurm[@]}" --out slurm >slurm-1.log &
pid=$!
wait_first_finished slurm/runs "$pid"
kill -KILL "$pid"
wait "$pid" || true
mapfile -t finished < <(find slurm/runs -name compare.json | sort)
stamps=$(stat -c '%n %Y.%y' "${finished[@]}")
log "killed with ${#finished[@]} of 4 runs finished"
"$bin" compare "${matrix[@]}" "${slurm[@]}" --out slurm >slurm-2.log
expect_line slurm-2.log 'submitted by an earlier call'
if grep -q 'submitted the matrix array' slurm-2.log; then
  # Only runs the killed call's jobs had not reached may be submitted again.
  expect_line slurm-2.log "task\\(s\\)"
fi
[[ $(stat -c '%n %Y.%y' "${finished[@]}") == "$stamps" ]] || die "a finished run was re-run"
expect_line slurm-2.log 'compare: 4/4 runs finished'
same_results local slurm

log "3. Ctrl-C cancels the jobs; the next call submits only the unfinished runs"
"$bin" compare "${matrix[@]}" "${slurm[@]}" --out slurm-int >int-1.log 2>int-1.err &
pid=$!
wait_first_finished slurm-int/runs "$pid"
rc=0
stop_process "$pid" INT 30 || rc=$?
((rc != 0)) || die "an interrupted compare exited 0"
expect_line int-1.err 'interrupted; cancelled Slurm job\(s\) [0-9]+'
no_live_jobs slurm-int
mapfile -t finished < <(find slurm-int/runs -name compare.json | sort)
stamps=$(stat -c '%n %Y.%y' "${finished[@]}")
"$bin" compare "${matrix[@]}" "${slurm[@]}" --out slurm-int >int-2.log
left=$((4 - ${#finished[@]}))
log "interrupted with ${#finished[@]} of 4 runs finished: the next call submits $left"
if ((left > 0)); then
  expect_line int-2.log "submitted the matrix array as Slurm job [0-9]+: $left task\\(s\\)"
fi
[[ $(stat -c '%n %Y.%y' "${finished[@]}") == "$stamps" ]] || die "a finished run was re-run"
same_results local slurm-int

log "4. transfer: a second array after the matrix (afterok)"
"$bin" compare "${transfer[@]}" "${slurm[@]}" --out slurm-transfer >transfer.log
expect_line transfer.log 'submitted the transfer array as Slurm job [0-9]+: 1 task\(s\), after job [0-9]+ \(afterok\)'
same_results local-transfer slurm-transfer

log "5. failures: one clear line each"
rc=0
env PATH=/nonexistent "$bin" compare "${matrix[@]}" "${slurm[@]}" --out no-sbatch \
  >/dev/null 2>no-sbatch.err || rc=$?
((rc != 0)) || die "compare without sbatch exited 0"
# shellcheck disable=SC2016 # literal backquotes
expect_line no-sbatch.err '^error: compare --executor slurm: submitting the matrix array \(4 runs, .*\): cannot run `sbatch`'
[[ $(wc -l <no-sbatch.err) == 1 ]] || die "more than one line: $(cat no-sbatch.err)"
rc=0
"$bin" compare "${matrix[@]}" "${slurm[@]}" --partition nope --out bad-partition \
  >/dev/null 2>bad-partition.err || rc=$?
((rc != 0)) || die "compare with a bad partition exited 0"
expect_line bad-partition.err '^error: compare --executor slurm: submitting the matrix array .*invalid partition'
[[ $(wc -l <bad-partition.err) == 1 ]] || die "more than one line: $(cat bad-partition.err)"
# A run directory with a checkpoint but no config.toml: its task fails for real, in trainer-host,
# and the transfer task that starts from it is cancelled by Slurm (afterok can never hold).
broken=failing/runs/static/pmr-dqn/seed-1
mkdir -p "$broken"
echo "not a checkpoint" >"$broken/checkpoint.safetensors"
rc=0
"$bin" compare "${transfer[@]}" "${slurm[@]}" --out failing >failing.log 2>failing.err || rc=$?
((rc != 0)) || die "compare with a failing task exited 0"
expect_line failing.log "static/pmr-dqn/seed-1: FAILED: Slurm task [0-9]+_[0-9] ended FAILED without finishing the run; log $work/failing/slurm/logs/matrix-[0-9]+_[0-9]\\.log: .*config\\.toml"
expect_line failing.log "static-to-dynamic/pmr-dqn/seed-1: FAILED: Slurm task [0-9]+_0 ended CANCELLED without finishing the run; log .*/transfer-[0-9]+_0\\.log \\(none: the task never started\\)"
expect_line failing.err '^error: compare: 2 of 3 runs failed \(first: static/pmr-dqn/seed-1: Slurm task'
[[ -f failing/runs/dynamic/pmr-dqn/seed-1/compare.json ]] || die "the healthy run did not finish"
log "all Slurm executor checks passed"
