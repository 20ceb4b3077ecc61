#!/usr/bin/env bash
# A one-node Slurm cluster on this machine, for testing `dragbench drag --cluster slurm` against a real
# scheduler (tests/validation/drag/test_slurm.py; CI through `scripts/setup.sh --cluster-test`).
#
#   scripts/slurm_single_node.sh install   Debian's slurmctld, slurmd, slurm-client and munge with apt
#   scripts/slurm_single_node.sh start     write /etc/slurm/slurm.conf for this host, start munged, slurmctld and
#                                          slurmd as daemons (no systemd: containers), wait until the node is idle
#   scripts/slurm_single_node.sh stop      stop the daemons this script started (by their pid files)
#   scripts/slurm_single_node.sh status    exit 0 when the node answers idle/mixed/allocated
#
# Idempotent: `start` on a running cluster only waits for the node, `stop` on a stopped one does nothing.
# It never touches a slurm.conf it did not write (the first line marks its own).  Needs root (daemons, /etc).
# Containers have no systemd and no writable cgroups: processes are tracked by parent pid
# (proctrack/linuxproc), tasks are not bound (task/none), no accounting database.  Memory requests are
# scheduled (select/cons_tres with CR_Core_Memory), so a job's `--mem` must fit RealMemory.
set -euo pipefail

CONF=/etc/slurm/slurm.conf
MARK="# written by dragbench scripts/slurm_single_node.sh"
STATE=/var/lib/slurm/slurmctld
SPOOL=/var/spool/slurmd
LOGS=/var/log/slurm
RUN=/run/dragbench-slurm
WAIT="${SLURM_START_WAIT:-60}"          # [s] for the node to come up idle

die() { echo "slurm_single_node: $*" >&2; exit 1; }

need_root() { [ "$(id -u)" -eq 0 ] || die "$1 needs root (daemons and /etc/slurm); run it with sudo"; }

install() {
  local need=""
  for pair in slurmctld:slurmctld slurmd:slurmd sbatch:slurm-client munged:munge; do
    command -v "${pair%%:*}" >/dev/null 2>&1 || need="$need ${pair#*:}"
  done
  [ -z "$need" ] && return 0
  need_root install
  echo "slurm_single_node: installing$need with apt" >&2
  # a fresh machine's set-up has just read the package index (scripts/setup.sh): read it only if it lacks them
  if ! apt-cache policy slurmd munge 2>/dev/null | grep -q "Candidate: [0-9]"; then
    apt-get update -qq || die "apt-get update failed"
  fi
  # policy-rc.d in containers keeps the packages' services from starting; `start` runs the daemons itself
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $need >/dev/null \
    || die "apt-get install$need failed"
}

alive() { [ -s "$RUN/$1.pid" ] && kill -0 "$(cat "$RUN/$1.pid")" 2>/dev/null; }

munge_works() { munge -n 2>/dev/null | unmunge >/dev/null 2>&1; }

# a controller that is not running makes sinfo retry for MessageTimeout (10 s): one that runs answers at once
node_state() { timeout 3 sinfo -h -N -n "$(hostname -s)" -o %T 2>/dev/null | head -n1; }

write_conf() {
  local host cpus line mem
  host="$(hostname -s)"
  cpus="$(nproc)"
  # slurmd -C reports this node's topology and memory as slurmd will see it: a node configured with more
  # than it has is drained as invalid, so RealMemory is its value minus a margin for the daemons and the OS
  line="$(slurmd -C 2>/dev/null | head -n1)" || die "slurmd -C failed (is slurmd installed?)"
  mem="$(sed -n 's/.*RealMemory=\([0-9]*\).*/\1/p' <<<"$line")"
  [ -n "$mem" ] || mem=$(( $(awk '/^MemTotal:/ {print $2}' /proc/meminfo) / 1024 ))
  mem=$(( mem - mem / 20 - 256 ))
  [ "$mem" -gt 512 ] || die "only ${mem} MiB of memory left for jobs on $host"
  if [ -e "$CONF" ] && [ "$(head -n1 "$CONF")" != "$MARK" ]; then
    die "$CONF exists and was not written by this script: not overwriting it"
  fi
  mkdir -p /etc/slurm "$STATE" "$SPOOL" "$LOGS" "$RUN"
  chown slurm:slurm "$STATE" "$LOGS"
  cat >"$CONF.tmp" <<EOF
$MARK
ClusterName=dragbench
# the loopback address: no need for this host's name to resolve (fresh CI machines, containers)
SlurmctldHost=$host(127.0.0.1)
SlurmUser=slurm
AuthType=auth/munge
StateSaveLocation=$STATE
SlurmdSpoolDir=$SPOOL
SlurmctldPidFile=$RUN/slurmctld.pid
SlurmdPidFile=$RUN/slurmd.pid
SlurmctldLogFile=$LOGS/slurmctld.log
SlurmdLogFile=$LOGS/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
SchedulerType=sched/backfill
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
MpiDefault=none
ReturnToService=2
# seconds between a cancelled job's SIGTERM and its SIGKILL: a dragbench worker checkpoints within a second
KillWait=30
InactiveLimit=0
MinJobAge=300
NodeName=$host NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=debug Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
  mv "$CONF.tmp" "$CONF"
}

start() {
  need_root start
  command -v slurmctld >/dev/null 2>&1 || die "slurmctld not found: run '$0 install' first"
  if ! alive munged || ! alive slurmctld || ! alive slurmd; then
    write_conf
    # a munged started elsewhere (the site's service) is used as it is
    if ! alive munged && ! munge_works; then
      [ -s /etc/munge/munge.key ] || { mungekey --create --keyfile /etc/munge/munge.key >/dev/null \
        && chown munge:munge /etc/munge/munge.key && chmod 600 /etc/munge/munge.key; } \
        || die "could not create /etc/munge/munge.key"
      mkdir -p /run/munge /var/log/munge /var/lib/munge
      chown munge:munge /run/munge /var/log/munge /var/lib/munge
      runuser -u munge -- munged --pid-file=/run/munge/munged.pid || die "munged did not start (see /var/log/munge/munged.log)"
      cp /run/munge/munged.pid "$RUN/munged.pid"
    fi
    munge_works || die "munge does not authenticate (see /var/log/munge/munged.log)"
    alive slurmctld || slurmctld || die "slurmctld did not start (see $LOGS/slurmctld.log)"
    alive slurmd || slurmd || die "slurmd did not start (see $LOGS/slurmd.log)"
  fi
  local deadline=$(( $(date +%s) + WAIT )) state=""
  while :; do
    state="$(node_state || true)"
    case "$state" in
      idle|mixed|allocated|completing) break ;;
      down*|drain*|inval*) scontrol update NodeName="$(hostname -s)" State=RESUME >/dev/null 2>&1 || true ;;
    esac
    [ "$(date +%s)" -lt "$deadline" ] || die "node $(hostname -s) is '${state:-not answering}' after ${WAIT} s (see $LOGS/)"
    sleep 0.5
  done
  echo "slurm_single_node: node $(hostname -s) $state ($(sinfo -h -o '%c CPUs, %m MiB'))" >&2
}

stop() {
  local name pid pids=""
  for name in slurmd slurmctld munged; do        # all at once: each takes a second or two to save its state
    if alive "$name"; then pid="$(cat "$RUN/$name.pid")"; kill "$pid"; pids="$pids $name:$pid"; fi
  done
  for _ in $(seq 100); do
    local left=""
    for pair in $pids; do kill -0 "${pair#*:}" 2>/dev/null && left="$left $pair"; done
    pids="$left"; [ -z "$pids" ] && break; sleep 0.1
  done
  for pair in $pids; do kill -9 "${pair#*:}" 2>/dev/null && echo "slurm_single_node: ${pair%%:*} (${pair#*:}) killed" >&2; done
  rm -f "$RUN"/slurmd.pid "$RUN"/slurmctld.pid "$RUN"/munged.pid
}

case "${1:-}" in
  install) install ;;
  start) start ;;
  stop) stop ;;
  status)
    # our own cluster with its controller stopped: no need to wait for sinfo to give up
    if [ "$(head -n1 "$CONF" 2>/dev/null)" = "$MARK" ] && ! alive slurmctld; then exit 1; fi
    case "$(node_state || true)" in idle|mixed|allocated|completing) exit 0 ;; *) exit 1 ;; esac ;;
  *) die "usage: $0 install|start|stop|status (got '${1:-}')" ;;
esac
