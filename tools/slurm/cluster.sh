#!/usr/bin/env bash
# A throw-away single-node Slurm cluster on this machine, for the tests of the Slurm launcher:
# munged, slurmctld and slurmd from Debian's packages (slurmctld, slurmd, slurm-client, munge),
# run as root in the background, with one partition `turtlenav` holding this host's CPUs.
#
#   tools/slurm/cluster.sh up        start it (idempotent); prints the path of its slurm.conf
#   tools/slurm/cluster.sh down      stop it (idempotent)
#   tools/slurm/cluster.sh status    print `sinfo` and exit 0 if it is up, else exit 1
#
# Clients use it as `SLURM_CONF=$(tools/slurm/cluster.sh up) sbatch ...`; all logging goes to
# stderr, so stdout is that one path. Everything (slurm.conf, the munge key and socket, spool,
# saved state, logs, pid files) lives in ${TURTLENAV_SLURM_DIR:-~/.cache/turtlenav/slurm}, never
# in /etc or /run: a real Slurm or munge installation on the machine is left alone. Ports are
# $TURTLENAV_SLURM_PORT (slurmctld, default 16817) and the next one (slurmd), not Slurm's 6817/6818,
# for the same reason. One such cluster per machine: the node is named after this host.
#
# Made for containers without systemd or cgroup delegation (our dev machines, CI): no cgroup
# plugins (proctrack/linuxproc, task/none, jobacct_gather/none), no accounting database (so no
# `sacct` history: finished jobs stay visible to `squeue --states=all` for MinJobAge=300 s), and
# select/cons_tres with CR_CPU, so that array tasks of one CPU each run side by side. Every fresh
# start clears the saved job state: the queue starts empty and job ids start at 1 again.
set -euo pipefail
# shellcheck source=../lib.sh
. "$(dirname "${BASH_SOURCE[0]}")/../lib.sh"
log_tag=slurm-cluster

dir=${TURTLENAV_SLURM_DIR:-$HOME/.cache/turtlenav/slurm}
port=${TURTLENAV_SLURM_PORT:-16817}
up_timeout=60 # seconds for a cold start, daemons to idle node (a few seconds here)

usage() {
  echo "usage: $0 up|down|status" >&2
  exit 2
}
(($# == 1)) || usage
cmd=$1
[[ $cmd == up || $cmd == down || $cmd == status ]] || usage

dir=$(realpath -m -- "$dir")
# slurm.conf has no quoting (AuthInfo=socket=... is split at commas) and Unix sockets (munged's,
# slurmstepd's in the spool) have a 108-byte path limit: refuse what would break later, obscurely.
[[ $dir =~ ^[A-Za-z0-9/._+-]+$ ]] ||
  die "TURTLENAV_SLURM_DIR=$dir: use only letters, digits and / . _ + - in the path"
((${#dir} <= 70)) || die "TURTLENAV_SLURM_DIR=$dir is too long for Unix socket paths (max 70)"

conf=$dir/slurm.conf
munge_socket=$dir/munge/munge.socket.2
pids=$dir/run
logs=$dir/log
daemons=(munged slurmctld slurmd) # start order

# Clients and daemons read this cluster's configuration, whatever the caller's environment says.
export SLURM_CONF=$conf

# The pid of daemon $1 from its pid file, if that process lives and is ours: a pid reused by
# another process, or a daemon of another state directory, does not count.
daemon_pid() {
  local pid
  pid=$(cat "$pids/$1.pid" 2>/dev/null) || return 1
  [[ $pid =~ ^[0-9]+$ ]] || return 1
  # Every daemon here is started with a path inside $dir on its command line.
  [[ $(tr '\0' ' ' <"/proc/$pid/cmdline" 2>/dev/null) == *"$1"*"$dir/"* ]] || return 1
  echo "$pid"
}

all_running() {
  local d
  for d in "${daemons[@]}"; do
    daemon_pid "$d" >/dev/null || return 1
  done
}

any_running() {
  local d
  for d in "${daemons[@]}"; do
    daemon_pid "$d" >/dev/null && return 0
  done
  return 1
}

# This host's node state as sinfo reports it (idle, mixed, allocated, down*, ...); bounded, since
# a client retries an unreachable controller for a while.
node_state() {
  timeout 10 sinfo -h -N -n "$host" -o %T 2>/dev/null | head -n1
}

# Up and answering: all three daemons live and the node is in a state that takes jobs.
is_up() {
  all_running || return 1
  [[ $(node_state) =~ ^(idle|mixed|allocated|completing)$ ]]
}

host=$(hostname -s)

# --- down ----------------------------------------------------------------------------------------

# SIGTERM to all of them at once (each takes a second or two to exit; none needs another to),
# up to 15 s for them to end, then SIGKILL. Not lib.sh's stop_process: these daemons are not
# children of this shell (they detached when a previous run started them).
stop_daemons() {
  local d pid signal live=()
  for d in "${daemons[@]}"; do
    if pid=$(daemon_pid "$d"); then
      signal=TERM
      # Without a controller, slurmd's clean exit retries it for MessageTimeout (11 s here).
      [[ $d == slurmd ]] && ! daemon_pid slurmctld >/dev/null && signal=KILL
      kill -s "$signal" "$pid" 2>/dev/null || true
      live+=("$d:$pid")
    fi
  done
  for d in "${live[@]}"; do
    pid=${d#*:}
    if ! wait_until 15 _process_gone "$pid"; then
      log "${d%:*} ($pid) still runs 15s after SIGTERM: killing it"
      kill -s KILL "$pid" 2>/dev/null || true
      wait_until 5 _process_gone "$pid" || log "${d%:*} ($pid) survives SIGKILL"
    fi
  done
  for d in "${daemons[@]}"; do
    rm -f "$pids/$d.pid"
  done
}

no_live_jobs() {
  [[ -z $(timeout 10 squeue -h -t RUNNING,COMPLETING,SUSPENDED -o %A 2>/dev/null) ]]
}

stop_cluster() {
  # Jobs first, while the controller can still end them: a slurmstepd outlives its slurmd, and
  # its job would keep running with no cluster left to see it.
  if all_running && timeout 10 scancel --quiet --partition=turtlenav 2>/dev/null; then
    # KillWait (5 s) between SIGTERM and SIGKILL, then the epilogue.
    wait_until 20 no_live_jobs || log "jobs still running after scancel: stopping anyway"
  fi
  stop_daemons # slurmctld saves its state on SIGTERM, which the next start clears anyway
}

# --- up ------------------------------------------------------------------------------------------

# NodeName=... CPUs=... Boards=... SocketsPerBoard=... CoresPerSocket=... ThreadsPerCore=...
# RealMemory=... for this host: what slurmd itself detects (so the node registers without a
# "configuration differs" drain), memory lowered by a margin since a node whose RealMemory
# exceeds what it reports is drained.
node_line() {
  local line mem
  # slurmd -C reads no slurm.conf, but a stale SLURM_CONF pointing at nothing can make it fail.
  line=$(env -u SLURM_CONF slurmd -C 2>/dev/null | grep -m1 '^NodeName=') || line=""
  if [[ $line =~ (CPUs=[0-9]+.*)RealMemory=([0-9]+) ]]; then
    line=${BASH_REMATCH[1]}
    mem=${BASH_REMATCH[2]}
  else
    line="CPUs=$(nproc) "
    mem=$(awk '/^MemTotal:/ { print int($2 / 1024) }' /proc/meminfo)
  fi
  echo "NodeName=$host NodeAddr=127.0.0.1 ${line}RealMemory=$((mem * 95 / 100)) State=UNKNOWN"
}

write_conf() {
  cat >"$conf.tmp" <<EOF
# Written by tools/slurm/cluster.sh for a throw-away single-node test cluster; rewritten by every
# fresh start (edits are lost). Not for a real installation.
ClusterName=turtlenav
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=$port
SlurmdPort=$((port + 1))
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$munge_socket

StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$pids/slurmctld.pid
SlurmdPidFile=$pids/slurmd.pid
SlurmctldLogFile=$logs/slurmctld.log
SlurmdLogFile=$logs/slurmd.log
SlurmctldDebug=info
SlurmdDebug=info
PlugStackConfig=$dir/plugstack.conf
MailProg=/bin/true

# A container: no cgroups, no accounting database.
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
MpiDefault=none
# The container's limits may not be raisable in a job step; jobs get slurmd's.
PropagateResourceLimits=NONE

# One CPU is the unit: array tasks asking one CPU each run side by side.
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/backfill
# Start jobs within about a second of their submission or dependency (defaults 3 s, 60 s, 30 s).
SchedulerParameters=batch_sched_delay=0,sched_interval=1,bf_interval=1

# Finished jobs stay visible to squeue --states=all for 5 minutes.
MinJobAge=300
# A node that was down comes back by itself when its slurmd registers.
ReturnToService=2
# Short timeouts: this is one machine, and tests should not wait.
SlurmctldTimeout=10
SlurmdTimeout=30
MessageTimeout=10
InactiveLimit=0
KillWait=5
Waittime=0

$(node_line)
PartitionName=turtlenav Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
  mv "$conf.tmp" "$conf"
}

# A key of its own (not /etc/munge/munge.key), kept across restarts.
make_munge_key() {
  local key=$dir/munge/munge.key
  [[ -s $key ]] && return 0
  rm -f "$key"
  if command -v mungekey >/dev/null; then
    mungekey --create --keyfile="$key" >/dev/null
  else
    (umask 077 && dd if=/dev/urandom of="$key" bs=1024 count=1 status=none)
  fi
  chmod 600 "$key"
}

show_logs() {
  local f
  for f in "$logs"/*.log "$logs"/*.out; do # this start's (not the *.old of the previous one)
    [[ -s $f ]] || continue
    log "--- $f (last 40 lines) ---"
    tail -n 40 "$f" >&2
  done
}

# The condition of the start-up wait; sets $why when it is time to give up early.
why=""
ready_or_dead() {
  local d
  for d in "${daemons[@]}"; do
    daemon_pid "$d" >/dev/null || { why="$d exited"; return 0; }
  done
  [[ $(node_state) == idle ]]
}

start_cluster() {
  local d start
  start=$(date +%s%N)
  mkdir -p "$dir" "$dir/munge" "$pids" "$logs"
  # The key is 0600; the directory stays searchable so that users other than root reach the socket.
  chmod 755 "$dir/munge"
  # An empty queue and a node with no leftovers: the controller's saved state and the spool of
  # any previous run go.
  rm -rf "$dir/state" "$dir/spool"
  mkdir -p "$dir/state" "$dir/spool"
  for d in "${daemons[@]}"; do
    [[ ! -f $logs/$d.log ]] || mv -f "$logs/$d.log" "$logs/$d.log.old"
    rm -f "$pids/$d.pid"
  done
  : >"$dir/plugstack.conf" # Debian's /etc/slurm/plugstack.conf is the real installation's
  make_munge_key
  write_conf

  # --force: munged refuses paths whose parents are group-writable (a CI runner's home may be).
  munged --force --socket="$munge_socket" --key-file="$dir/munge/munge.key" \
    --pid-file="$pids/munged.pid" --log-file="$logs/munged.log" \
    --seed-file="$dir/munge/munged.seed" </dev/null >>"$logs/munged.out" 2>&1 ||
    { show_logs; die "munged did not start (logs above, in $logs)"; }
  wait_until 10 test -S "$munge_socket" ||
    { show_logs; die "munged did not open $munge_socket (logs above, in $logs)"; }

  # They detach themselves; their early errors (before their log files open) go to *.out.
  slurmctld -f "$conf" </dev/null >>"$logs/slurmctld.out" 2>&1 ||
    { show_logs; die "slurmctld did not start (logs above, in $logs)"; }
  slurmd -f "$conf" </dev/null >>"$logs/slurmd.out" 2>&1 ||
    { show_logs; die "slurmd did not start (logs above, in $logs)"; }

  if ! wait_until "$up_timeout" ready_or_dead || [[ -n $why ]]; then
    show_logs
    stop_cluster
    die "the Slurm cluster did not come up: ${why:-node $host not idle after ${up_timeout}s \
(state: $(node_state || true))}; logs above and in $logs"
  fi
  log "up in $((($(date +%s%N) - start) / 1000000)) ms: node $host idle, partition turtlenav"
}

# --- main ----------------------------------------------------------------------------------------

case $cmd in
  up)
    need_debian_packages slurmctld slurmd slurm-client munge
    if is_up; then
      log "already up ($conf)"
    else
      # Whatever is left (stale pid files, a daemon that died, a half-started run) goes first.
      if any_running; then
        log "restarting: not all daemons of $dir are running and answering"
        stop_cluster
      fi
      start_cluster
    fi
    echo "$conf"
    ;;
  down)
    if any_running; then
      stop_cluster
      log "down"
    else
      rm -f "$pids"/*.pid 2>/dev/null || true
      log "already down"
    fi
    ;;
  status)
    if is_up; then
      sinfo
    else
      log "not up ($dir)"
      exit 1
    fi
    ;;
esac
