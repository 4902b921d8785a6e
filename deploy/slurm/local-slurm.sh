#!/usr/bin/env bash
# A single-node Slurm on this machine, for trying the job arrays before a real cluster:
# both daemons (slurmctld, slurmd) and munge on localhost, as root (Debian's slurm-wlm and munge;
# `apt-get install -y slurm-wlm munge`).
#   deploy/slurm/local-slurm.sh start   # writes its config and state under $SLURM_HOME
#   deploy/slurm/local-slurm.sh stop
# SLURM_HOME defaults to /tmp/atrs-slurm; CPUS to the machine's core count.
set -euo pipefail
home=${SLURM_HOME:-/tmp/atrs-slurm}
conf="$home/slurm.conf"
cpus=${CPUS:-$(nproc)}
host=$(hostname)

start() {
    command -v slurmctld > /dev/null || { echo "slurm-wlm is not installed (apt-get install -y slurm-wlm munge)" >&2; exit 1; }
    mkdir -p "$home"/{spool,state,log}
    cat > "$conf" <<CONF
ClusterName=atrs-local
SlurmctldHost=$host
AuthType=auth/munge
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
JobAcctGatherType=jobacct_gather/none
SlurmctldPidFile=$home/slurmctld.pid
SlurmdPidFile=$home/slurmd.pid
SlurmdSpoolDir=$home/spool
StateSaveLocation=$home/state
SlurmctldLogFile=$home/log/slurmctld.log
SlurmdLogFile=$home/log/slurmd.log
SlurmUser=root
ReturnToService=2
NodeName=$host CPUs=$cpus State=UNKNOWN
PartitionName=local Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
    if ! pgrep -x munged > /dev/null; then
        mkdir -p /run/munge
        [ -f /etc/munge/munge.key ] || mungekey --create 2> /dev/null || create-munge-key -f
        munged --force
    fi
    SLURM_CONF="$conf" slurmctld
    SLURM_CONF="$conf" slurmd
    for _ in $(seq 30); do
        if SLURM_CONF="$conf" sinfo -h -o %T 2>/dev/null | grep -q idle; then
            echo "Slurm is up: export SLURM_CONF=$conf"
            return
        fi
        sleep 1
    done
    echo "the node did not come up; see $home/log" >&2
    exit 1
}

stop() {
    for daemon in slurmd slurmctld; do
        if [ -f "$home/$daemon.pid" ]; then kill "$(cat "$home/$daemon.pid")" 2> /dev/null || true; fi
    done
    echo "Slurm stopped (munged left running)"
}

case "${1:-}" in
    start) start ;;
    stop) stop ;;
    *) echo "usage: local-slurm.sh start|stop" >&2; exit 2 ;;
esac
