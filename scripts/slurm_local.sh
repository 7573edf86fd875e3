#!/usr/bin/env bash
# A single-node Slurm cluster on this machine, for the Slurm tests (tests/test_slurm.py) and for
# trying `granperc campaign run --cluster slurm` without a real cluster.
#
#   sudo bash scripts/slurm_local.sh start    # install slurm-wlm + munge if missing, start munged,
#                                             # slurmctld and slurmd as root, wait for the node to be idle
#   sudo bash scripts/slurm_local.sh status   # running or not (exit 0 / 3), sinfo
#   sudo bash scripts/slurm_local.sh stop     # stop what `start` started, restore /etc/slurm/slurm.conf
#
# No systemd needed: the daemons are started by hand and their pids recorded under $GRANPERC_SLURM_DIR
# (default /var/lib/granperc-slurm, also the state, spool and log directory). `start` when the cluster
# is already up does nothing. The configuration is minimal: one node (this host, its CPUs and memory),
# one partition `debug`, no accounting (so no sacct: use `scontrol show job` or the job's output file),
# proctrack/linuxproc and task/none (no cgroups), and every daemon bound to 127.0.0.1.
# Environment: GRANPERC_SLURM_DIR, GRANPERC_SLURM_WAIT (seconds to wait for the node, default 60).
set -euo pipefail
# nproc and slurmd count the CPUs OMP_NUM_THREADS allows (CI sets it to 1): the node gets them all
unset OMP_NUM_THREADS OMP_THREAD_LIMIT

DIR="${GRANPERC_SLURM_DIR:-/var/lib/granperc-slurm}"
WAIT="${GRANPERC_SLURM_WAIT:-60}"
CONF=/etc/slurm/slurm.conf
BACKUP="$DIR/slurm.conf.before"      # the slurm.conf that was there before `start` (restored by `stop`)
MARK="# written by granperc scripts/slurm_local.sh"
NODE="$(hostname -s)"

say() { echo "slurm_local: $*"; }
die() { echo "slurm_local: ERROR: $*" >&2; exit 1; }

alive() {  # alive NAME: the daemon whose pid is recorded in $DIR/NAME.pid is running
  local f="$DIR/$1.pid" pid
  [ -s "$f" ] || return 1
  pid="$(cat "$f")"
  [ -n "$pid" ] && kill -0 "$pid" 2>/dev/null
}

dead() {  # dead NAME T0: its pid file names a dead process, or it has written none 10 s after T0
  if [ -s "$DIR/$1.pid" ]; then ! alive "$1"; else [ $(( $(date +%s) - $2 )) -ge 10 ]; fi
}

node_state() { sinfo -h -n "$NODE" -o '%T' 2>/dev/null | head -n1 || true; }

tails() {
  for f in "$DIR"/log/slurmctld.log "$DIR"/log/slurmd.log /var/log/munge/munged.log; do
    [ -f "$f" ] && { echo "---- last lines of $f"; tail -n 25 "$f"; }
  done >&2
}

install_missing() {
  local missing="" p
  for p in slurm-wlm slurm-client slurmctld slurmd munge; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing="$missing $p"
  done
  if [ -n "$missing" ]; then
    say "installing Debian packages:$missing"
    export DEBIAN_FRONTEND=noninteractive
    apt-get install -y -q --no-install-recommends $missing >/dev/null 2>&1 || {
      apt-get update -q >/dev/null
      apt-get install -y -q --no-install-recommends $missing
    }
  fi
  for c in munged munge slurmctld slurmd sbatch sinfo scontrol; do
    command -v "$c" >/dev/null || die "$c not found after installing slurm-wlm and munge"
  done
}

start_munge() {
  if munge -n 2>/dev/null | unmunge >/dev/null 2>&1; then return 0; fi   # a munged already answers
  if [ ! -s /etc/munge/munge.key ]; then
    say "creating /etc/munge/munge.key"
    mkdir -p /etc/munge
    if command -v mungekey >/dev/null; then mungekey --create --keyfile=/etc/munge/munge.key --force
    else dd if=/dev/urandom bs=1 count=1024 of=/etc/munge/munge.key 2>/dev/null; fi
  fi
  # munged refuses a key or directories that are not owned by the user it runs as: run it as munge
  chown munge:munge /etc/munge /etc/munge/munge.key; chmod 0700 /etc/munge; chmod 0600 /etc/munge/munge.key
  mkdir -p /run/munge /var/lib/munge /var/log/munge
  chown munge:munge /run/munge /var/lib/munge /var/log/munge
  chmod 0755 /run/munge; chmod 0700 /var/lib/munge /var/log/munge
  rm -f /run/munge/munged.pid
  runuser -u munge -- munged --pid-file=/run/munge/munged.pid --log-file=/var/log/munge/munged.log \
    || die "munged did not start"
  cat /run/munge/munged.pid > "$DIR/munged.pid"
  local i
  for i in $(seq 1 50); do
    munge -n 2>/dev/null | unmunge >/dev/null 2>&1 && return 0
    sleep 0.1
  done
  tails; die "munged started but munge -n | unmunge fails"
}

write_conf() {
  local cpus mem topo
  cpus="$(nproc)"
  # the node's topology as slurmd sees it (so slurmd does not drain the node for a mismatch)
  topo="$(slurmd -C 2>/dev/null | head -n1 | grep -o 'Boards=[0-9]* SocketsPerBoard=[0-9]* CoresPerSocket=[0-9]* ThreadsPerCore=[0-9]*' || true)"
  # memory: what free -m sees, less a margin (10%, at least 256 MB), so slurmd never reports less
  mem="$(free -m | awk '/^Mem:/ {m = $2; d = int(m / 10); if (d < 256) d = 256; print (m - d > 256 ? m - d : m)}')"
  mkdir -p /etc/slurm
  if [ -e "$CONF" ] && ! grep -qF "$MARK" "$CONF"; then
    cp -p "$CONF" "$BACKUP"
    say "saved the existing $CONF as $BACKUP (restored by stop)"
  fi
  cat > "$CONF" <<EOF
$MARK ($(date -u +%FT%TZ)); \`scripts/slurm_local.sh stop\` restores the previous one
ClusterName=granperc
SlurmctldHost=$NODE(127.0.0.1)
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
MpiDefault=none
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
SchedulerType=sched/backfill
SlurmctldPort=6817
SlurmdPort=6818
CommunicationParameters=NoCtldInAddrAny,NoInAddrAny
StateSaveLocation=$DIR/ctld
SlurmdSpoolDir=$DIR/spool
SlurmctldPidFile=$DIR/slurmctld.pid
SlurmdPidFile=$DIR/slurmd.pid
SlurmctldLogFile=$DIR/log/slurmctld.log
SlurmdLogFile=$DIR/log/slurmd.log
SlurmctldDebug=info
SlurmdDebug=info
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
JobCompType=jobcomp/none
SlurmctldTimeout=30
SlurmdTimeout=60
InactiveLimit=0
MinJobAge=300
KillWait=10
Waittime=0
NodeName=$NODE NodeAddr=127.0.0.1 NodeHostname=$NODE CPUs=$cpus ${topo} RealMemory=$mem State=UNKNOWN
PartitionName=debug Nodes=ALL Default=YES MaxTime=INFINITE State=UP
EOF
  chmod 0644 "$CONF"
}

running() { alive slurmctld && alive slurmd && scontrol ping >/dev/null 2>&1; }

cmd_start() {
  [ "$(id -u)" = 0 ] || die "start needs root (it installs packages and runs the daemons as root)"
  mkdir -p "$DIR/ctld" "$DIR/spool" "$DIR/log"
  if running && grep -qF "$MARK" "$CONF" 2>/dev/null; then
    say "already running (node $NODE: $(node_state))"
    return 0
  fi
  install_missing
  # a half-started cluster of ours (one daemon died): stop what is left and start again
  alive slurmctld && kill "$(cat "$DIR/slurmctld.pid")" 2>/dev/null || true
  alive slurmd && kill "$(cat "$DIR/slurmd.pid")" 2>/dev/null || true
  if pgrep -x slurmctld >/dev/null || pgrep -x slurmd >/dev/null; then
    die "a slurmctld or slurmd not started by this script is running (pids: $(pgrep -x 'slurmctld|slurmd' | tr '\n' ' ')); stop it first"
  fi
  start_munge
  write_conf
  rm -f "$DIR/slurmctld.pid" "$DIR/slurmd.pid"
  # -c: clear state (a fresh cluster, no jobs from an earlier run); -i: ignore state errors
  slurmctld -c -i -f "$CONF" || { tails; die "slurmctld did not start"; }
  slurmd -f "$CONF" || { tails; die "slurmd did not start"; }
  local t0 st
  t0=$(date +%s)
  while :; do
    st="$(node_state)"
    case "$st" in
      idle|mixed|allocated) break ;;
      *drain*|*down*)
        # ReturnToService=2 brings it back once slurmd registers; nudge it in case it was set by hand
        scontrol update NodeName="$NODE" State=RESUME >/dev/null 2>&1 || true ;;
    esac
    if dead slurmctld "$t0" || dead slurmd "$t0"; then
      echo "slurm_local: ERROR: $(dead slurmctld "$t0" && echo slurmctld) $(dead slurmd "$t0" && echo slurmd) died while starting" >&2
      tails
      exit 1
    fi
    if [ $(( $(date +%s) - t0 )) -ge "$WAIT" ]; then
      echo "slurm_local: ERROR: node $NODE is '${st:-unknown}' after ${WAIT}s, not idle" >&2
      sinfo -N -l >&2 2>&1 || true
      scontrol show node "$NODE" >&2 2>&1 || true
      tails
      exit 1
    fi
    sleep 0.5
  done
  say "started: node $NODE $st ($(nproc) CPUs), partition debug; state and logs in $DIR"
}

cmd_stop() {
  [ "$(id -u)" = 0 ] || die "stop needs root"
  local name pid i stopped=""
  for name in slurmd slurmctld; do
    if alive "$name"; then
      pid="$(cat "$DIR/$name.pid")"
      kill "$pid" 2>/dev/null || true
      for i in $(seq 1 100); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
      kill -0 "$pid" 2>/dev/null && kill -9 "$pid" 2>/dev/null || true
      stopped="$stopped $name"
    fi
    rm -f "$DIR/$name.pid"
  done
  # munged: only the one this script started
  if alive munged; then
    pid="$(cat "$DIR/munged.pid")"
    kill "$pid" 2>/dev/null || true
    for i in $(seq 1 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
    stopped="$stopped munged"
  fi
  rm -f "$DIR/munged.pid"
  if [ -f "$CONF" ] && grep -qF "$MARK" "$CONF"; then
    if [ -f "$BACKUP" ]; then mv -f "$BACKUP" "$CONF"; say "restored the previous $CONF"
    else rm -f "$CONF"; fi
  fi
  say "stopped:${stopped:- nothing was running}"
}

cmd_status() {
  if running; then
    say "running: slurmctld $(cat "$DIR/slurmctld.pid"), slurmd $(cat "$DIR/slurmd.pid"), node $NODE $(node_state)"
    sinfo
    return 0
  fi
  say "not running"
  return 3
}

case "${1:-}" in
  start) cmd_start ;;
  stop) cmd_stop ;;
  status) cmd_status ;;
  *) echo "usage: $0 start|stop|status" >&2; exit 2 ;;
esac
