#!/usr/bin/env bash
# The quickstart unsharded and as a 3-shard Slurm array with its merge, side by side, alternately,
# on a one-node Slurm this script starts on this machine and stops at the end (as the tests do:
# root, Debian's slurm-wlm and munge). Each round prints both wall times and, per job, when
# Slurm started and ended it, which shows where the array's time goes.
#
#   analysis/bench/slurm_quickstart.sh [ROUNDS]        # 3 unless given; builds --release first
set -euo pipefail
rounds=${1:-3}
root=$(cd "$(dirname "$0")/../.." && pwd)
cargo build --release --quiet --manifest-path "$root/Cargo.toml"
binary=$root/target/release/mfea-rl
dir=$(mktemp -d)
chmod 755 "$dir"
mkdir -p "$dir"/{state,spool,log}
cd "$dir"
ln -s "$root/pipelines" pipelines
dd if=/dev/urandom of=munge.key bs=1024 count=1 2>/dev/null
chmod 400 munge.key
host=$(hostname -s)
port() { python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'; }
cat > slurm.conf <<CONF
ClusterName=timing
SlurmctldHost=$host(127.0.0.1)
SlurmUser=root
SlurmctldPort=$(port)
SlurmdPort=$(port)
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$dir/munge.socket
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/log/slurmctld.log
SlurmdLogFile=$dir/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
MpiDefault=none
ReturnToService=2
MinJobAge=3600
NodeName=$host NodeAddr=127.0.0.1 CPUs=$(nproc) State=UNKNOWN
PartitionName=timing Nodes=ALL Default=YES MaxTime=INFINITE State=UP
CONF
export SLURM_CONF=$dir/slurm.conf
stop() {
    scancel --user root 2>/dev/null || true
    sleep 2
    for daemon in slurmd slurmctld munged; do
        [ -f "$dir/$daemon.pid" ] && kill "$(cat "$dir/$daemon.pid")" 2>/dev/null || true
    done
    sleep 1
    rm -rf "$dir"
}
trap stop EXIT
/usr/sbin/munged --key-file="$dir/munge.key" --socket="$dir/munge.socket" --pid-file="$dir/munged.pid" \
    --log-file="$dir/log/munged.log" --seed-file="$dir/munge.seed"
/usr/sbin/slurmctld -f "$SLURM_CONF"
/usr/sbin/slurmd -f "$SLURM_CONF"
until sinfo -h -o %t | grep -q idle; do sleep 0.2; done
for round in $(seq "$rounds"); do
    rm -rf unsharded sharded
    start=$(date +%s.%N)
    "$binary" pipeline pipelines/quickstart.toml --out unsharded --quiet
    middle=$(date +%s.%N)
    MFEA_RL=$binary sh pipelines/cluster/slurm/submit.sh pipelines/quickstart.toml 3 sharded --cpus-per-task=1 >/dev/null
    read -r array merge < sharded/slurm/jobs
    until scontrol show job -o "$merge" | grep -qE "JobState=(COMPLETED|FAILED|CANCELLED)"; do sleep 0.1; done
    end=$(date +%s.%N)
    printf 'round %s: unsharded %.1f s; 3-shard array and merge %.1f s\n' "$round" \
        "$(echo "$middle - $start" | bc)" "$(echo "$end - $middle" | bc)"
    for job in "${array}_0" "${array}_1" "${array}_2" "$merge"; do
        echo "  job $job: $(scontrol show job -o "$job" | grep -oE '(JobState|StartTime|EndTime)=[^ ]+' | tr '\n' ' ')"
    done
done
