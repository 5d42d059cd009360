#!/usr/bin/env bash
# Fuzzes the decoders that read untrusted bytes (policy-core/fuzz: `from_bytes`, the model file;
# `can_decode`, the CAN frames) with cargo-fuzz (libFuzzer, AddressSanitizer, debug assertions)
# for a fixed time per target, starting from the committed seeds, and fails if any target finds a
# crash. Prints one line per target: executions, rate, edges covered, corpus size. Also holds the fuzz crate to
# rustfmt and clippy.
#
#   tools/fuzz.sh [SECONDS [TARGET...]]    (default: $FUZZ_SECONDS or 60 s, every target)
#   tools/fuzz.sh --write-seeds            (rewrite policy-core/fuzz/seeds/ from the golden files)
#
# Runs on the stable toolchain: cargo-fuzz needs nightly's -Z flags (sanitizer, coverage passes),
# which RUSTC_BOOTSTRAP=1 unlocks. Set-up is idempotent: cargo-fuzz (pinned below) is installed
# from crates.io on first use (about 2 minutes of compiling on 2 cores). Builds go to the fuzz
# workspace's own target dir (policy-core/fuzz/target).
#
# Per target, libFuzzer reads policy-core/fuzz/seeds/TARGET (committed, never written) and
# policy-core/fuzz/corpus/TARGET (git-ignored: what earlier runs found, kept between runs here,
# empty in a fresh clone), and adds new inputs to the latter. A crash leaves its input in
# policy-core/fuzz/artifacts/TARGET/ (git-ignored); the script prints it and the command that
# replays it. libFuzzer's own output goes to policy-core/fuzz/target/TARGET.log.
set -euo pipefail
# shellcheck source=lib.sh
. "$(dirname "${BASH_SOURCE[0]}")/lib.sh"
cd "$TURTLENAV_ROOT"

cargo_fuzz_version=0.13.2
fuzz=policy-core/fuzz
targets=(from_bytes can_decode)
# Longest input per target: a model file is 15 256 bytes (format v2, dueling), 16 352 (format v3,
# the state with motion) or 18 524 (format v3, the generalist on the state with others' motion),
# and 24 KiB leaves room to grow them; a CAN input is a 2-byte id and a payload, which the decoder
# must refuse past 8 bytes.
declare -A max_len=([from_bytes]=24576 [can_decode]=16)

# Writes the seeds: the golden model file and the committed trained models (the static one, format
# v2, the one on the state with motion and the generalist, format v3), the golden file cut at
# each field boundary of the header and inside the body and the layers, and every golden CAN frame
# as its id (u16 little-endian) followed by its payload, the can_decode target's input layout.
write_seeds() {
  rm -rf "$fuzz/seeds"
  mkdir -p "$fuzz/seeds/from_bytes" "$fuzz/seeds/can_decode"
  python3 - "$fuzz/seeds" <<'PY'
import pathlib, sys
out = pathlib.Path(sys.argv[1])
golden = pathlib.Path("policy-core/tests/golden/dueling_v2.tb3q").read_bytes()
models = out / "from_bytes"
(models / "golden-dueling-v2.tb3q").write_bytes(golden)
(models / "trained-per-d2mqn-static.tb3q").write_bytes(
    pathlib.Path("models/per-d2mqn-static.postcard").read_bytes())
(models / "trained-per-d2mqn-dynamic-robotis-history-v3.tb3q").write_bytes(
    pathlib.Path("models/per-d2mqn-dynamic-robotis-history.postcard").read_bytes())
(models / "trained-turtlenav-general-motion-v3.tb3q").write_bytes(
    pathlib.Path("models/turtlenav-general.postcard").read_bytes())
n = len(golden)
# Header fields end at 4 (magic), 6 (version) and 10 (body length); 400: inside the
# normalisation; then inside hidden1, hidden2 and the head; the last two: no CRC, a CRC cut short.
for cut in (4, 6, 10, 400, n // 4, n // 2, n - 200, n - 4, n - 1):
    (models / f"golden-dueling-v2.cut-{cut:05}.tb3q").write_bytes(golden[:cut])
frames = out / "can_decode"
for line in pathlib.Path("tools/can/golden-frames.txt").read_text().splitlines():
    if line.startswith("#") or not line.strip():
        continue
    name, ident, payload = line.split()
    (frames / f"{name}.bin").write_bytes(int(ident, 16).to_bytes(2, "little") + bytes.fromhex(payload))
PY
  log "wrote $(find "$fuzz/seeds" -type f | wc -l) seeds into $fuzz/seeds"
}

if [[ ${1:-} == --write-seeds ]]; then
  write_seeds
  exit 0
fi

seconds=${1:-${FUZZ_SECONDS:-60}}
[[ $seconds =~ ^[1-9][0-9]*$ ]] || die "SECONDS must be a positive whole number, not '$seconds'"
if (($# > 1)); then targets=("${@:2}"); fi
for t in "${targets[@]}"; do
  [[ -n ${max_len[$t]:-} ]] || die "unknown fuzz target '$t' (known: ${!max_len[*]})"
  [[ -n $(find "$fuzz/seeds/$t" -type f -print -quit 2>/dev/null) ]] ||
    die "no seeds in $fuzz/seeds/$t (tools/fuzz.sh --write-seeds writes them)"
done

# --- set-up (idempotent) -------------------------------------------------------------------------
if [[ $(cargo fuzz --version 2>/dev/null) != "cargo-fuzz $cargo_fuzz_version" ]]; then
  log "installing cargo-fuzz $cargo_fuzz_version from crates.io"
  start=$SECONDS
  cargo install --locked --quiet cargo-fuzz --version "$cargo_fuzz_version"
  log "installed cargo-fuzz in $((SECONDS - start)) s"
fi
# The fuzz workspace is outside the root one, whose fmt step does not see it; clippy lints its
# targets in their build (tools/lib.sh lint_builds).
cargo fmt --check --manifest-path "$fuzz/Cargo.toml"
lint_builds
export RUSTC_BOOTSTRAP=1
# cargo-fuzz's default build: release, debug assertions (overflow checks), AddressSanitizer.
(cd policy-core && cargo fuzz build) || die "building the fuzz targets failed"

# --- runs ----------------------------------------------------------------------------------------
# libFuzzer's value of STAT (a `stat::NAME: VALUE` line of -print_final_stats) in log $1.
fuzz_stat() { sed -n "s/^stat::$2: *//p" "$1" | tail -1; }

# The targets run side by side (one libFuzzer process each, one core each): the step takes one
# target's time, not the sum.
for t in "${targets[@]}"; do
  mkdir -p "$fuzz/corpus/$t" "$fuzz/artifacts/$t"
  touch "$fuzz/target/$t.started"
  log "$t: fuzzing for $seconds s"
  (
    rc=0
    (cd policy-core && cargo fuzz run "$t" "fuzz/corpus/$t" "fuzz/seeds/$t" -- \
      -max_total_time="$seconds" -max_len="${max_len[$t]}" -timeout=10 -print_final_stats=1) \
      >"$fuzz/target/$t.log" 2>&1 || rc=$?
    echo "$rc" >"$fuzz/target/$t.rc"
  ) &
done
wait

failed=()
for t in "${targets[@]}"; do
  log_file=$fuzz/target/$t.log
  stamp=$fuzz/target/$t.started
  rc=$(cat "$fuzz/target/$t.rc")
  runs=$(fuzz_stat "$log_file" number_of_executed_units)
  rate=$(fuzz_stat "$log_file" average_exec_per_sec)
  edges=$(sed -nE 's/.*DONE +cov: ([0-9]+).*/\1/p' "$log_file" | tail -1)
  corpus=$(find "$fuzz/corpus/$t" -type f | wc -l)
  if ((rc == 0)); then
    echo "fuzz/$t: ${runs:-?} executions in $seconds s (${rate:-?}/s), ${edges:-?} edges," \
      "$corpus inputs in fuzz/corpus/$t, no crash"
    continue
  fi
  failed+=("$t")
  echo "fuzz/$t: FAILED (exit $rc) after ${runs:-?} executions; libFuzzer's log: $log_file"
  # The panic (location and message) or the sanitizer's report, else the end of the log.
  grep -E -A1 "panicked at|^==[0-9]+==ERROR: AddressSanitizer|^SUMMARY" "$log_file" | head -12 |
    sed 's/^/  /' || true
  grep -qE "panicked at|^SUMMARY" "$log_file" || tail -20 "$log_file" | sed 's/^/  /'
  while IFS= read -r artifact; do
    echo "  input $artifact ($(stat -c %s "$artifact") bytes), replay with:"
    echo "    (cd policy-core && RUSTC_BOOTSTRAP=1 cargo fuzz run $t ${artifact#policy-core/})"
    od -A x -t x1z -v "$artifact" | head -8 | sed "s/^/    /" || true
  done < <(find "$fuzz/artifacts/$t" -type f -newer "$stamp" | sort)
done
((${#failed[@]} == 0)) || die "fuzzing failed (a crash, or libFuzzer did not run): ${failed[*]}"
