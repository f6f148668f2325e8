#!/usr/bin/env bash
# A one-node Slurm cluster on localhost for tests (../shared/SLURM.md), everything under DIR:
#   local-cluster.sh start DIR   writes DIR/slurm.conf, starts munged (if not running),
#                                slurmctld and slurmd, waits until the node is idle
#   local-cluster.sh stop DIR    stops the daemons it started (pid files in DIR/run)
# Clients then need SLURM_CONF=DIR/slurm.conf. Needs root and Debian's slurm-wlm + munge.
set -euo pipefail
cmd=${1:?start|stop}
dir=$(realpath -m "${2:?DIR}")
export SLURM_CONF="$dir/slurm.conf"

stop() {
  for d in slurmd slurmctld; do
    if [ -f "$dir/run/$d.pid" ]; then
      kill "$(cat "$dir/run/$d.pid")" 2>/dev/null || true
    fi
  done
  if [ -f "$dir/run/munged.started" ] && [ -f /var/run/munge/munged.pid ]; then
    kill "$(cat /var/run/munge/munged.pid)" 2>/dev/null || true
  fi
  sleep 1
}

case "$cmd" in
start)
  mkdir -p "$dir"/{state,spool,run,log}
  node=$(hostname)
  cpus=$(nproc)
  mem=$(( $(awk '/MemTotal/ {print $2}' /proc/meminfo) / 1024 * 8 / 10 ))
  cat > "$dir/slurm.conf" <<CONF
ClusterName=csdtest
SlurmctldHost=$node
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/run/slurmctld.pid
SlurmdPidFile=$dir/run/slurmd.pid
SlurmctldLogFile=$dir/log/ctld.log
SlurmdLogFile=$dir/log/d.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
ReturnToService=2
MpiDefault=none
NodeName=$node CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=debug Nodes=$node Default=YES MaxTime=INFINITE State=UP
CONF
  printf 'CgroupPlugin=cgroup/v1\nIgnoreSystemd=yes\n' > "$dir/cgroup.conf"
  mkdir -p /etc/munge /var/run/munge /var/lib/munge /var/log/munge
  [ -f /etc/munge/munge.key ] || dd if=/dev/urandom of=/etc/munge/munge.key bs=1024 count=1 2>/dev/null
  chmod 400 /etc/munge/munge.key
  if ! munge -n >/dev/null 2>&1; then
    munged --force
    touch "$dir/run/munged.started"
  fi
  slurmctld -f "$SLURM_CONF"
  slurmd -f "$SLURM_CONF"
  for _ in $(seq 1 60); do
    if sinfo -h -o '%T' 2>/dev/null | grep -qx idle; then
      exit 0
    fi
    sleep 1
  done
  echo "local-cluster: the node did not become idle within 60 s; see $dir/log" >&2
  stop
  exit 1
  ;;
stop)
  stop
  ;;
*)
  echo "usage: local-cluster.sh start|stop DIR" >&2
  exit 2
  ;;
esac
