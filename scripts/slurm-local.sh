#!/usr/bin/env bash
# A real single-node Slurm on this machine, for tests: munged, slurmctld and slurmd run
# as the current user's processes with their state, logs, sockets and config in one
# private directory, on loopback ports, and are stopped by their PIDs.
#
#   scripts/slurm-local.sh run CMD [ARGS...]   # start, run CMD with SLURM_CONF set, stop
#   scripts/slurm-local.sh start               # start; prints `export SLURM_CONF=...`
#   scripts/slurm-local.sh stop                # stop what `start` started
#
# Environment: TANDEM_SLURM_DIR (state directory, default /tmp/tandem-slurm-$USER),
# TANDEM_SLURM_PORT (slurmctld's port, default 16817; slurmd uses the next one).
# Installs Debian's slurm-wlm and munge when missing (needs root). The node gets this
# host's cores and memory as `slurmd -C` reports them, one partition `local`.
set -euo pipefail

user=$(id -un)
dir=${TANDEM_SLURM_DIR:-/tmp/tandem-slurm-$user}
port=${TANDEM_SLURM_PORT:-16817}
conf=$dir/etc/slurm.conf
pids=(munged slurmctld slurmd)

die() { echo "slurm-local.sh: $*" >&2; exit 1; }

install_missing() {
    local need=() cmd
    for cmd in slurmctld slurmd sbatch munged; do
        command -v "$cmd" >/dev/null 2>&1 || need=(slurm-wlm munge)
    done
    if [ ${#need[@]} -gt 0 ]; then
        [ "$(id -u)" = 0 ] || die "slurm-wlm and munge are missing and installing them needs root"
        export DEBIAN_FRONTEND=noninteractive
        apt-get update -qq
        apt-get install -y -qq slurm-wlm munge >/dev/null
    fi
}

write_conf() {
    local host node cpus mem
    host=$(hostname -s)
    # `slurmd -C` prints this host's node line (CPUs, sockets, cores, RealMemory in MB).
    node=$(slurmd -C | head -n1)
    cpus=$(sed -n 's/.*CPUs=\([0-9]*\).*/\1/p' <<<"$node")
    mem=$(sed -n 's/.*RealMemory=\([0-9]*\).*/\1/p' <<<"$node")
    [ -n "$cpus" ] && [ -n "$mem" ] || die "cannot read CPUs and RealMemory from \`slurmd -C\`: $node"
    mkdir -p "$dir"/{etc,state,spool,log,run,munge}
    cat >"$conf" <<EOF
# Written by scripts/slurm-local.sh: one node ($host), this host's $cpus CPUs and $mem MB.
ClusterName=tandem-local
SlurmctldHost=$host(127.0.0.1)
SlurmUser=$user
SlurmdUser=$user
SlurmctldPort=$port
SlurmdPort=$((port + 1))
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$dir/munge/munge.socket
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/run/slurmctld.pid
SlurmdPidFile=$dir/run/slurmd.pid
SlurmctldLogFile=$dir/log/slurmctld.log
SlurmdLogFile=$dir/log/slurmd.log
SlurmctldDebug=info
SlurmdDebug=info
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
SwitchType=switch/none
MpiDefault=none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
ReturnToService=2
SlurmdTimeout=60
InactiveLimit=0
KillWait=5
MinJobAge=600
NodeName=$host NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=local Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
}

alive() { [ -f "$dir/run/$1.pid" ] && kill -0 "$(cat "$dir/run/$1.pid")" 2>/dev/null; }

start() {
    install_missing
    for d in "${pids[@]}"; do
        ! alive "$d" || die "$d is already running (pid $(cat "$dir/run/$d.pid")); run \`$0 stop\` first"
    done
    write_conf
    if [ ! -f "$dir/munge/munge.key" ]; then
        head -c 1024 /dev/urandom >"$dir/munge/munge.key"
    fi
    chmod 0700 "$dir/munge"
    chmod 0400 "$dir/munge/munge.key"
    # --force: munged refuses a key or socket directory outside its usual places and
    # root's processes unless told; the directory is this user's own, mode 0700.
    munged --force --key-file="$dir/munge/munge.key" --socket="$dir/munge/munge.socket" \
        --pid-file="$dir/run/munged.pid" --log-file="$dir/log/munged.log" \
        --seed-file="$dir/munge/munged.seed" \
        || die "munged did not start: $(tail -n3 "$dir/log/munged.log" 2>/dev/null)"
    export SLURM_CONF=$conf
    slurmctld -f "$conf" || die "slurmctld did not start: $(tail -n5 "$dir/log/slurmctld.log")"
    slurmd -f "$conf" || die "slurmd did not start: $(tail -n5 "$dir/log/slurmd.log")"
    local state=""
    for _ in $(seq 1 60); do
        state=$(sinfo -h -N -o '%T' 2>/dev/null | head -n1 || true)
        if [ "$state" = idle ]; then
            echo "export SLURM_CONF=$conf"
            return 0
        fi
        sleep 1
    done
    echo "slurm-local.sh: the node is not idle after 60 s (state: ${state:-none})" >&2
    tail -n5 "$dir/log/slurmctld.log" "$dir/log/slurmd.log" >&2 || true
    stop
    exit 1
}

stop() {
    local d pid
    for d in slurmd slurmctld munged; do
        if alive "$d"; then
            pid=$(cat "$dir/run/$d.pid")
            kill "$pid"
            for _ in $(seq 1 30); do
                kill -0 "$pid" 2>/dev/null || break
                sleep 0.5
            done
            if kill -0 "$pid" 2>/dev/null; then
                echo "slurm-local.sh: $d (pid $pid) ignored SIGTERM; sending SIGKILL" >&2
                kill -9 "$pid" 2>/dev/null || true
            fi
        fi
        rm -f "$dir/run/$d.pid"
    done
}

case "${1:-}" in
start) start ;;
stop) stop ;;
run)
    shift
    [ $# -gt 0 ] || die "run: expected a command"
    start >/dev/null
    trap stop EXIT
    SLURM_CONF=$conf "$@"
    ;;
*)
    sed -n '2,13p' "$0" >&2
    exit 2
    ;;
esac
