#!/usr/bin/env bash
# A single-node Slurm cluster on this machine, for trying the sweep scripts and for the test
# crates/stopgo-cli/tests/slurm.rs. Needs root and Debian's `slurm-wlm` and `munge` packages.
#
#   local-cluster.sh start  [STATE_DIR]   configure and start munged, slurmctld and slurmd
#   local-cluster.sh stop   [STATE_DIR]   cancel its jobs and stop the three daemons
#   local-cluster.sh status [STATE_DIR]   exit 0 when the node answers, 1 otherwise
#
# Everything lives in STATE_DIR (default /tmp/stopgo-slurm): a private munge key and socket,
# slurm.conf, the daemons' state, spool, pid files and logs. Nothing under /etc is read or
# written, and no systemd is needed (the daemons are started directly), so it runs in a
# container. Clients find this cluster through SLURM_CONF; after `start`, run
#   export SLURM_CONF=STATE_DIR/slurm.conf     (also in STATE_DIR/env)
# Ports: LOCAL_SLURM_CTLD_PORT (default 6817) and LOCAL_SLURM_SLURMD_PORT (default 6818).
# LOCAL_SLURM_TIMEOUT (default 60) is how many seconds `start` waits for the node.
# Running `start` on a cluster that is up, or `stop` on one that is down, does nothing.
set -euo pipefail
export PATH="$PATH:/usr/sbin:/sbin" # munged, slurmctld and slurmd live in sbin

usage() {
  echo "usage: $0 start|stop|status [STATE_DIR]" >&2
  exit 2
}
if [ $# -lt 1 ] || [ $# -gt 2 ]; then usage; fi
action=$1
state=${2:-/tmp/stopgo-slurm}
ctld_port=${LOCAL_SLURM_CTLD_PORT:-6817}
slurmd_port=${LOCAL_SLURM_SLURMD_PORT:-6818}
timeout_s=${LOCAL_SLURM_TIMEOUT:-60}

case "$action" in start | stop | status) ;; *) usage ;; esac

if [ "$action" = start ]; then
  mkdir -p "$state"
fi
if [ ! -d "$state" ]; then
  # Nothing was ever started there.
  [ "$action" = status ] && { echo "no cluster in $state"; exit 1; }
  exit 0
fi
state=$(cd "$state" && pwd -P) # the daemons chdir to /, so every path must be absolute

conf=$state/slurm.conf
mdir=$state/munge
socket=$mdir/munge.socket
export SLURM_CONF=$conf

die() {
  echo "local-cluster: $*" >&2
  exit 1
}

# A start that fails: the log tails, a hint, and the daemons of this state dir stopped.
fail_start() {
  logs
  if grep -qs 'Address already in use' "$state/slurmctld.log" "$state/slurmd.log"; then
    echo "local-cluster: port $ctld_port or $slurmd_port is taken (another Slurm on this machine?);" \
      "set LOCAL_SLURM_CTLD_PORT and LOCAL_SLURM_SLURMD_PORT to free ports" >&2
  fi
  stop >&2
  die "$*"
}

# True if the pid in FILE is alive and is the daemon named after the file (a stale pid file
# whose number now belongs to another process does not count).
alive() {
  local pid name
  name=$(basename "$1" .pid)
  [ -s "$1" ] || return 1
  pid=$(cat "$1" 2>/dev/null) || return 1
  [ -n "$pid" ] && kill -0 "$pid" 2>/dev/null || return 1
  [ "$(cat "/proc/$pid/comm" 2>/dev/null || echo "$name")" = "$name" ]
}

munge_ok() {
  [ -S "$socket" ] && munge -S "$socket" -n 2>/dev/null | unmunge -S "$socket" >/dev/null 2>&1
}

# The node's state as sinfo reports it ("idle", "mixed", "down*", ...), empty if no answer.
node_state() {
  timeout 10 sinfo -h -N -o '%T' 2>/dev/null | head -n 1 || true
}

up() {
  alive "$state/slurmctld.pid" && alive "$state/slurmd.pid" || return 1
  case "$(node_state)" in
    idle | mixed | allocated | completing) return 0 ;;
    *) return 1 ;;
  esac
}

logs() {
  local f
  for f in "$state/slurmctld.log" "$state/slurmd.log" "$mdir/munged.log"; do
    if [ -f "$f" ]; then
      echo "----- last lines of $f" >&2
      tail -n 30 "$f" >&2
    fi
  done
}

# Stops the daemon whose pid is in FILE: TERM, then KILL after 10 s.
stop_daemon() {
  local pidfile=$1 name=$2 pid i
  if alive "$pidfile"; then
    pid=$(cat "$pidfile")
    kill "$pid" 2>/dev/null || true
    for ((i = 0; i < 100; i++)); do
      kill -0 "$pid" 2>/dev/null || break
      sleep 0.1
    done
    if kill -0 "$pid" 2>/dev/null; then
      kill -9 "$pid" 2>/dev/null || true
    fi
    echo "stopped $name (pid $pid)"
  fi
  rm -f "$pidfile"
}

write_conf() {
  local host node
  host=$(hostname -s)
  # "NodeName=HOST CPUs=.. Boards=.. SocketsPerBoard=.. CoresPerSocket=.. ThreadsPerCore=..
  # RealMemory=..": the machine as slurmd sees it.
  node=$(slurmd -C | grep -m 1 '^NodeName=') || die "slurmd -C printed no NodeName line"
  node=${node#NodeName=* }
  cat >"$conf.tmp" <<EOF
# Written by examples/slurm/local-cluster.sh: a single-node cluster on $host.
ClusterName=stopgo-local
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=$ctld_port
SlurmdPort=$slurmd_port
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$socket
StateSaveLocation=$state/ctld
SlurmdSpoolDir=$state/spool
SlurmctldPidFile=$state/slurmctld.pid
SlurmdPidFile=$state/slurmd.pid
SlurmctldLogFile=$state/slurmctld.log
SlurmdLogFile=$state/slurmd.log
SlurmctldDebug=info
SlurmdDebug=info
# No cgroups: processes tracked through /proc, no task binding (works in containers).
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
MpiDefault=none
# Cores are the consumable: several one-CPU array tasks run side by side.
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
SchedulerType=sched/backfill
ReturnToService=2
MailProg=/bin/true
KillWait=5
MinJobAge=300
NodeName=$host NodeAddr=127.0.0.1 $node State=UNKNOWN
PartitionName=debug Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
  mv "$conf.tmp" "$conf"
  # Slurm 22.05 and 23.x need no cgroup.conf with the plugins above. From 24.05 on, slurmd
  # accepts CgroupPlugin=disabled, which keeps slurmd away from cgroups (often missing in containers).
  local version
  version=$(slurmd -V | awk '{ print $NF }')
  if [ "${version%%.*}" -ge 24 ] 2>/dev/null; then
    echo "CgroupPlugin=disabled" >"$state/cgroup.conf"
  else
    rm -f "$state/cgroup.conf"
  fi
  printf 'export SLURM_CONF=%q\n' "$conf" >"$state/env"
}

start() {
  [ "$(id -u)" -eq 0 ] || die "start needs root (the daemons run as SlurmUser=root)"
  local c
  for c in munged munge unmunge slurmctld slurmd sinfo; do
    command -v "$c" >/dev/null 2>&1 \
      || die "$c not found: install Debian's slurm-wlm and munge packages (apt-get install slurm-wlm munge)"
  done
  if up; then
    echo "cluster already up in $state"
    echo "export SLURM_CONF=$conf"
    return 0
  fi

  # munge: a private key and socket. The socket's directory must be 0711 for munged.
  mkdir -p "$mdir"
  chmod 0711 "$mdir"
  if [ ! -s "$mdir/munge.key" ]; then
    mungekey -c -k "$mdir/munge.key" 2>/dev/null \
      || dd if=/dev/urandom of="$mdir/munge.key" bs=1024 count=1 status=none
  fi
  chmod 0600 "$mdir/munge.key"
  if ! munge_ok; then
    stop_daemon "$mdir/munged.pid" munged
    rm -f "$socket" "$socket.lock"
    munged --socket="$socket" --key-file="$mdir/munge.key" --pid-file="$mdir/munged.pid" \
      --log-file="$mdir/munged.log" --seed-file="$mdir/munged.seed" \
      || fail_start "munged did not start"
    munge_ok || fail_start "munged started but does not answer on $socket"
  fi

  mkdir -p "$state/ctld" "$state/spool"
  # The configuration is rewritten only while no slurm daemon reads it.
  if ! alive "$state/slurmctld.pid" && ! alive "$state/slurmd.pid"; then
    write_conf
  fi
  alive "$state/slurmctld.pid" || slurmctld -f "$conf" || fail_start "slurmctld did not start"
  alive "$state/slurmd.pid" || slurmd -f "$conf" -N "$(hostname -s)" || fail_start "slurmd did not start"

  local deadline=$((SECONDS + timeout_s)) s=""
  while ((SECONDS < deadline)); do
    s=$(node_state)
    case "$s" in
      idle | mixed | allocated | completing)
        echo "cluster up in $state: node $(hostname -s) $s"
        echo "export SLURM_CONF=$conf"
        return 0
        ;;
    esac
    if ! alive "$state/slurmctld.pid" || ! alive "$state/slurmd.pid"; then
      # Daemons write their pid file a moment after forking: give them that moment.
      sleep 1
      alive "$state/slurmctld.pid" || fail_start "slurmctld exited"
      alive "$state/slurmd.pid" || fail_start "slurmd exited"
    fi
    sleep 0.5
  done
  echo "local-cluster: the node is not idle after ${timeout_s} s (sinfo says '${s:-nothing}')" >&2
  timeout 10 sinfo -N -l >&2 || true
  fail_start "the node did not come up"
}

stop() {
  local jobs
  if alive "$state/slurmctld.pid"; then
    jobs=$(timeout 10 squeue -h -o '%i' 2>/dev/null || true)
    if [ -n "$jobs" ]; then
      # shellcheck disable=SC2086
      timeout 10 scancel $jobs 2>/dev/null || true
      sleep 1
    fi
  fi
  stop_daemon "$state/slurmd.pid" slurmd
  stop_daemon "$state/slurmctld.pid" slurmctld
  stop_daemon "$mdir/munged.pid" munged
  rm -f "$socket" "$socket.lock"
}

status() {
  local d
  for d in "$mdir/munged.pid:munged" "$state/slurmctld.pid:slurmctld" "$state/slurmd.pid:slurmd"; do
    if alive "${d%%:*}"; then
      echo "${d##*:}: running (pid $(cat "${d%%:*}"))"
    else
      echo "${d##*:}: not running"
    fi
  done
  if up; then
    timeout 10 sinfo || true
    echo "export SLURM_CONF=$conf"
    return 0
  fi
  return 1
}

"$action"
