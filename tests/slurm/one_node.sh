#!/usr/bin/env bash
# A throw-away one-node SLURM cluster for the campaign test: munge, slurmctld and slurmd from
# Debian's packages, every file under one folder, no systemd, no root-owned system paths.
#   one_node.sh start DIR   writes DIR/slurm.conf, starts the daemons, waits until the node is idle
#   one_node.sh stop DIR    stops the daemons by pid
# Clients then use SLURM_CONF=DIR/slurm.conf. Needs root (slurmd runs jobs as their user).
set -euo pipefail
cmd=${1:?start or stop}
dir=$(realpath -m "${2:?the cluster folder}")

stop() {
  # Jobs first (their step daemons outlive slurmd), then the daemons.
  if [ -f "$dir/slurmctld.pid" ]; then
    SLURM_CONF="$dir/slurm.conf" scancel --quiet --user="$(id -un)" 2>/dev/null || true
    # Wait (up to 20 s) for the jobs to leave, so no job step outlives the daemons.
    for _ in $(seq 20); do
      [ -z "$(SLURM_CONF="$dir/slurm.conf" squeue -h 2>/dev/null)" ] && break
      sleep 1
    done
  fi
  for d in slurmd slurmctld munged; do
    if [ -f "$dir/$d.pid" ]; then
      kill "$(cat "$dir/$d.pid")" 2>/dev/null || true
    fi
  done
  # Give them a moment, then make sure.
  sleep 1
  for d in slurmd slurmctld munged; do
    if [ -f "$dir/$d.pid" ]; then
      kill -9 "$(cat "$dir/$d.pid")" 2>/dev/null || true
      rm -f "$dir/$d.pid"
    fi
  done
}

if [ "$cmd" = stop ]; then stop; exit 0; fi
[ "$cmd" = start ] || { echo "usage: $0 start|stop DIR" >&2; exit 2; }

for tool in munged mungekey slurmctld slurmd sinfo; do
  command -v "$tool" >/dev/null || { echo "$tool not found: apt-get install -y slurmctld slurmd slurm-client munge" >&2; exit 3; }
done
mkdir -p "$dir/state" "$dir/spool" "$dir/log"
chmod 700 "$dir"
host=$(hostname -s)
cpus=$(nproc)
mem=$(( $(awk '/MemTotal/ {print $2}' /proc/meminfo) / 1024 / 2 ))
mungekey --create --keyfile="$dir/munge.key" --force
munged --force --key-file="$dir/munge.key" --socket="$dir/munge.socket" \
  --pid-file="$dir/munged.pid" --log-file="$dir/log/munged.log" --seed-file="$dir/munge.seed"

cat > "$dir/slurm.conf" <<CONF
ClusterName=rubblepile-test
SlurmctldHost=$host(127.0.0.1)
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$dir/munge.socket,cred_expire=5
CredType=cred/munge
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/log/slurmctld.log
SlurmdLogFile=$dir/log/slurmd.log
SlurmctldPort=${RUBBLEPILE_SLURMCTLD_PORT:-16817}
SlurmdPort=${RUBBLEPILE_SLURMD_PORT:-16818}
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
MpiDefault=none
ReturnToService=2
JobRequeue=1
KillWait=10
SchedulerType=sched/backfill
SchedulerParameters=bf_interval=1,sched_interval=2
MessageTimeout=30
SlurmdParameters=config_overrides
NodeName=$host NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=test Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
export SLURM_CONF="$dir/slurm.conf"
slurmctld -f "$dir/slurm.conf"
slurmd -f "$dir/slurm.conf"
for _ in $(seq 60); do
  state=$(sinfo -h -N -o %t 2>/dev/null || true)
  case "$state" in idle*|mix*) echo "slurm up: $host, $cpus CPUs, state $state"; exit 0 ;; esac
  sleep 1
done
echo "the node did not come up (state: ${state:-none}); logs in $dir/log" >&2
stop
exit 4
