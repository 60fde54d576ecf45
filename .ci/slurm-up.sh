#!/usr/bin/env bash
# Starts a single-node Slurm cluster on this machine, as root and without systemd (CI, or a
# developer's machine, for the Slurm integration test `cluster::slurm_array_and_merge_on_a_real_slurm`).
# Idempotent: returns at once when a node already answers as idle. Debian's slurm-wlm and munge;
# proctrack/linuxproc and task/none need no cgroups, SlurmUser=root needs no slurm account.
# Logs: /var/log/slurm/. Stop with: kill $(cat /run/slurmd.pid /run/slurmctld.pid)
# $(cat /run/munge/munged.pid).
set -euo pipefail
export DEBIAN_FRONTEND=noninteractive

idle() { sinfo -h -o '%T' 2>/dev/null | grep -qx 'idle'; }

if command -v sinfo >/dev/null && idle; then
    echo "slurm-up: a Slurm node is already idle"
    exit 0
fi
if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
    apt-get install -y --no-install-recommends slurm-wlm munge
fi

host=$(hostname -s)
# The node's real shape (CPUs, sockets, threads, memory), as slurmd sees it.
node=$(slurmd -C | head -n 1 | sed "s/^NodeName=[^ ]*/NodeName=${host} NodeAddr=127.0.0.1/")
mkdir -p /etc/slurm /var/spool/slurmctld /var/spool/slurmd /var/log/slurm /run/munge
cat > /etc/slurm/slurm.conf <<CONF
# Written by .ci/slurm-up.sh: a one-node cluster for tests.
ClusterName=auvmc-ci
SlurmctldHost=${host}(127.0.0.1)
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
MpiDefault=none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/backfill
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
ReturnToService=2
MinJobAge=600
StateSaveLocation=/var/spool/slurmctld
SlurmdSpoolDir=/var/spool/slurmd
SlurmctldPidFile=/run/slurmctld.pid
SlurmdPidFile=/run/slurmd.pid
SlurmctldLogFile=/var/log/slurm/slurmctld.log
SlurmdLogFile=/var/log/slurm/slurmd.log
${node} State=UNKNOWN
PartitionName=debug Nodes=ALL Default=YES MaxTime=INFINITE State=UP
CONF

if [ ! -s /etc/munge/munge.key ]; then
    mkdir -p /etc/munge
    dd if=/dev/urandom of=/etc/munge/munge.key bs=1024 count=1 status=none
fi
chmod 0400 /etc/munge/munge.key
running() { [ -s "$1" ] && kill -0 "$(cat "$1")" 2>/dev/null; }
running /run/munge/munged.pid || munged --force
running /run/slurmctld.pid || slurmctld
running /run/slurmd.pid || slurmd

for _ in $(seq 1 60); do
    if idle; then
        sinfo
        echo "slurm-up: node ${host} is idle"
        exit 0
    fi
    # A node left down by an earlier run (e.g. after a reboot) is brought back.
    scontrol update nodename="${host}" state=resume >/dev/null 2>&1 || true
    sleep 1
done
echo "slurm-up: Slurm did not come up; logs:" >&2
tail -n 30 /var/log/slurm/slurmctld.log /var/log/slurm/slurmd.log >&2 || true
sinfo >&2 || true
exit 1
