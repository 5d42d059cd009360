# shellcheck shell=bash
# What the tools' scripts share: logging, clean-up at exit, Debian packages, lints in builds, the
# default model, vcan detection and waiting for a condition instead of sleeping. Sourced, never
# run:
#
#   . "$(dirname "${BASH_SOURCE[0]}")/lib.sh"        (tools/*.sh; ../lib.sh one level down)
#
# Bash only. The vcan guest's /init (tools/vcan/init.sh) runs under busybox sh before any bash
# exists and does not source it; the commands that guest.sh runs inside the guest run under the
# host's /bin/bash and may. Sourcing it changes no shell option and no directory, and sets no
# trap until the first `at_exit`.

# The repository root (absolute), whatever the caller's directory.
TURTLENAV_ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
# The tag of `log` lines: the script's name without .sh unless the script sets another.
log_tag=$(basename "${0%.sh}")

# Prints `[TAG] MESSAGE` on stderr (stdout stays the script's result, e.g. setup-python.sh's path).
log() { printf '[%s] %s\n' "$log_tag" "$*" >&2; }

# Logs `error: MESSAGE` and exits 1.
die() {
  log "error: $*"
  exit 1
}

# --- clean-up ------------------------------------------------------------------------------------
_at_exit=()

# Runs COMMAND [ARGS...] when the script exits (normally, on an error under `set -e`, or on
# SIGINT/SIGTERM), last registered first; a failing clean-up command does not stop the others and
# leaves the exit status as it was. Replaces any EXIT, INT or TERM trap of the caller.
at_exit() {
  if ((${#_at_exit[@]} == 0)); then
    trap _run_at_exit EXIT
    trap 'exit 130' INT
    trap 'exit 143' TERM
  fi
  _at_exit+=("$(printf '%q ' "$@")")
}

_run_at_exit() {
  local i
  for ((i = ${#_at_exit[@]} - 1; i >= 0; i--)); do
    eval "${_at_exit[i]}" || true
  done
  _at_exit=()
}

# Sends SIGNAL (default INT: the binaries stop cleanly on Ctrl-C) to PID, a child of this shell,
# waits at most SECONDS (default 10) for it to end, then kills it. Returns its exit status; a
# process that has already ended is only reaped (its status returned).
stop_process() {
  local pid=$1 signal=${2:-INT} seconds=${3:-10} rc=0
  kill -s "$signal" "$pid" 2>/dev/null || true
  if ! wait_until "$seconds" _process_gone "$pid"; then
    log "process $pid still runs ${seconds}s after SIG$signal: killing it"
    kill -s KILL "$pid" 2>/dev/null || true
  fi
  wait "$pid" 2>/dev/null || rc=$?
  return "$rc"
}

_process_gone() { ! kill -0 "$1" 2>/dev/null; }

# --- waiting -------------------------------------------------------------------------------------

# Runs COMMAND [ARGS...] every 50 ms until it succeeds; returns 1 if it has not after SECONDS
# (a whole number).
wait_until() {
  local seconds=$1 deadline
  shift
  deadline=$((SECONDS + seconds))
  until "$@"; do
    ((SECONDS < deadline)) || return 1
    sleep 0.05
  done
}

# Waits until FILE has a line matching the extended regular expression PATTERN: at most SECONDS,
# and, given PID, only while that process lives (a process that died before printing the line
# fails at once). On failure logs why, shows FILE and returns 1.
wait_for_line() {
  local file=$1 pattern=$2 seconds=$3 pid=${4:-} why
  if wait_until "$seconds" _line_or_gone "$file" "$pattern" "$pid"; then
    grep -qE -- "$pattern" "$file" 2>/dev/null && return 0
    why="process $pid ended"
  else
    why="${seconds}s passed"
  fi
  log "$why before a line matching '$pattern' appeared in $file:"
  cat "$file" >&2 2>/dev/null || true
  return 1
}

_line_or_gone() {
  grep -qE -- "$2" "$1" 2>/dev/null || { [[ -n $3 ]] && _process_gone "$3"; }
}

# --- set-up --------------------------------------------------------------------------------------

# Installs whichever of the Debian packages PACKAGE... is not installed, in one apt-get call
# (quiet, no recommends). A no-op, without apt-get, when all are in place.
need_debian_packages() {
  local pkg missing=()
  for pkg; do
    [[ $(dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null) == 'install ok installed' ]] ||
      missing+=("$pkg")
  done
  ((${#missing[@]})) || return 0
  log "installing Debian packages: ${missing[*]}"
  DEBIAN_FRONTEND=noninteractive apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${missing[@]}" \
    >/dev/null
}

# --- lints ---------------------------------------------------------------------------------------

# Makes every cargo build of this shell and its children lint the workspace's own crates with
# clippy, warnings as errors, while it compiles them: clippy-driver (the compiler `cargo clippy`
# runs) as cargo's RUSTC_WORKSPACE_WRAPPER, given what `cargo clippy -- -D warnings` gives it
# (CLIPPY_ARGS, each argument followed by __CLIPPY_HACKERY__). A `cargo clippy` beside a build
# checks every dependency a second time (233 s of the suite cold, docs/PERFORMANCE.md, "The test
# suite"); dependencies are compiled by plain rustc under both. The wrapper is part of cargo's
# hash of a crate, so a build with it and one without keep separate copies of our crates. That
# it still fails on a warning is tested by tools/lib-test.sh.
lint_builds() {
  RUSTC_WORKSPACE_WRAPPER="$(rustc --print sysroot)/bin/clippy-driver"
  [[ -x $RUSTC_WORKSPACE_WRAPPER ]] ||
    die "no clippy-driver in the toolchain (rustup component add clippy)"
  CLIPPY_ARGS=-D__CLIPPY_HACKERY__warnings__CLIPPY_HACKERY__
  export RUSTC_WORKSPACE_WRAPPER CLIPPY_ARGS
}

# --- Python ------------------------------------------------------------------------------------

# Prints the interpreter of the venv NAME under $TURTLENAV_CACHE (default ~/.cache/turtlenav),
# creating it and installing the pinned REQUIREMENTS file into it when the file changed since the
# last install (a stamp of its SHA-256 in the venv). Fast when all is in place.
python_venv() {
  local name=$1 requirements=$2 venv stamp want
  venv=${TURTLENAV_CACHE:-$HOME/.cache/turtlenav}/$name
  [[ -x $venv/bin/python ]] || python3 -m venv "$venv" >&2
  stamp=$venv/.requirements.sha256
  want=$(sha256sum "$requirements" | cut -d' ' -f1)
  if [[ ! -f $stamp || $(cat "$stamp") != "$want" ]]; then
    log "installing $(grep -v '^#' "$requirements" | tr '\n' ' ')into $venv"
    "$venv/bin/python" -m pip install -q --disable-pip-version-check -r "$requirements" >&2
    echo "$want" >"$stamp"
  fi
  echo "$venv/bin/python"
}

# --- instruction counts ------------------------------------------------------------------------

# Prints "LO-HI" (hex) of the function symbol NAME in the ELF FILE, from nm's address and size:
# the range the TCG plugin tools/qemu/insn-count.c takes.  range_of FILE NAME
range_of() {
  local addr size
  read -r addr size < <(nm -S -C "$1" | awk -v n="$2" '$4 == n { print $1, $2 }')
  [[ -n "$addr" ]] || die "no symbol $2 in $1"
  printf '%x-%x' $((16#$addr)) $((16#$addr + 16#$size))
}

# --- the model and the bus -----------------------------------------------------------------------

# Prints the absolute path of the model file that the bus demo, the bus tests, the latency bench
# and the Cortex-M7 check run when none is given: $TURTLENAV_MODEL if set, else the export of a
# tools/train.sh run (runs/default/policy.postcard), else the committed trained model
# (models/per-d2mqn-static.postcard, models/README.md; what a fresh clone and CI get).
default_model() {
  if [[ -n ${TURTLENAV_MODEL:-} ]]; then
    realpath -m -- "$TURTLENAV_MODEL"
  elif [[ -f $TURTLENAV_ROOT/runs/default/policy.postcard ]]; then
    echo "$TURTLENAV_ROOT/runs/default/policy.postcard"
  else
    echo "$TURTLENAV_ROOT/models/per-d2mqn-static.postcard"
  fi
}

# Prints what the model file PATH is, for logs: "trained (runs/default)", "trained
# (models/per-d2mqn-static.postcard, committed)" or "given".
describe_model() {
  case $(realpath -m -- "$1") in
    "$TURTLENAV_ROOT/runs/default/policy.postcard") echo "trained (runs/default)" ;;
    "$TURTLENAV_ROOT/models/per-d2mqn-static.postcard")
      echo "trained (models/per-d2mqn-static.postcard, committed)" ;;
    *) echo given ;;
  esac
}

# --- a recipe's seeds ------------------------------------------------------------------------------

# Runs `FN SEED` in the background for every SEED, at most LIMIT at a time, and waits for them all;
# fails when one of them failed.
#   for_each_seed LIMIT FN SEED...
for_each_seed() {
  local limit=$1 fn=$2 seed failed=0
  shift 2
  for seed in "$@"; do
    "$fn" "$seed" &
    while (($(jobs -rp | wc -l) >= limit)); do wait -n || failed=1; done
  done
  while (($(jobs -rp | wc -l) > 0)); do wait -n || failed=1; done
  return "$failed"
}

# Copies OUT/seed-SEED's policy.postcard, policy.safetensors and config.toml to models/NAME.*.
#   install_seed_model OUT SEED NAME
install_seed_model() {
  local run=$1/seed-$2 name=$3
  cp "$run/policy.postcard" "models/$name.postcard"
  cp "$run/policy.safetensors" "models/$name.safetensors"
  cp "$run/config.toml" "models/$name.config.toml"
  log "models/$name.{postcard,safetensors,config.toml} from $run"
}

# True when this kernel has vcan0, creating it (and bringing it up) where the kernel can: root
# and the vcan module. False on kernels without SocketCAN (our dev machines and CI), where the
# bus runs in the qemu guest of tools/vcan/guest.sh instead.
have_vcan() {
  command -v ip >/dev/null || return 1
  ip link show vcan0 >/dev/null 2>&1 && return 0
  ip link add dev vcan0 type vcan 2>/dev/null && ip link set up vcan0
}
