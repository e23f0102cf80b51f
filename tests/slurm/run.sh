#!/usr/bin/env bash
# The Slurm executor suite, against a real single-node Slurm on this machine: installs
# slurm-wlm and munge with apt-get when they are missing, starts munged, slurmctld and
# slurmd with their state, spool, pid and log files in a scratch folder (as
# ../shared/ENVIRONMENT.md describes), runs tests/slurm/test_slurm.py (the real daemon
# with --executor slurm on a loopback port, and the local executor for comparison), then
# stops what it started by the PIDs in their pid files. Needs root. Builds nothing:
# $BUILD/linkaged and $BUILD/linkage (BUILD default build) must exist.
# Closes with "slurm: N passed, N failed"; exits non-zero on failures.
# Arguments are test-name filters passed to test_slurm.py. LK_KEEP=1 keeps the scratch
# folder and the logs.
set -u
cd "$(dirname "$0")/../.." || exit 1
BUILD=${BUILD:-build}
export BUILD
T0=$(date +%s)

fatal() {
    echo "slurm: $*"
    echo "slurm: 0 passed, 1 failed, 0 skipped"
    exit 1
}

[ "$(id -u)" = 0 ] || fatal "needs root (slurmd, munged and apt-get)"
for p in linkaged linkage; do
    [ -x "$BUILD/$p" ] || fatal "$BUILD/$p is missing (build it with make)"
done

# ---------------------------------------------------------------- packages
if ! command -v slurmctld >/dev/null || ! command -v slurmd >/dev/null ||
    ! command -v sbatch >/dev/null || ! command -v munged >/dev/null; then
    echo "slurm: installing slurm-wlm and munge"
    export DEBIAN_FRONTEND=noninteractive
    (apt-get update -qq && apt-get install -y -qq slurm-wlm munge) >/tmp/lk-slurm-apt.log 2>&1 ||
        fatal "apt-get install slurm-wlm munge failed (see /tmp/lk-slurm-apt.log)"
fi

# ---------------------------------------------------------------- scratch folder
S=${LK_SLURM_DIR:-/tmp/lk-slurm-test}
CONF=/etc/slurm/slurm.conf
# pid FILE: the live process named in FILE, or nothing.
pid_of() { [ -s "$1" ] && kill -0 "$(cat "$1")" 2>/dev/null && cat "$1"; }
stop_pidfile() { # FILE NAME
    local pid
    pid=$(pid_of "$1") || return 0
    kill "$pid" 2>/dev/null
    for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || return 0; sleep 0.2; done
    echo "slurm: $2 ($pid) did not stop on SIGTERM; killing it"
    kill -9 "$pid" 2>/dev/null
}
# Leftovers of an interrupted run: stop them by their pid files.
stop_pidfile "$S/slurmd.pid" slurmd
stop_pidfile "$S/slurmctld.pid" slurmctld
if pgrep -x slurmctld >/dev/null || pgrep -x slurmd >/dev/null; then
    fatal "a slurmctld or slurmd not started by this test is running (ports 6817/6818)"
fi
rm -rf "$S"
mkdir -p "$S/state" "$S/spool" "$S/tmp"
chmod 755 "$S"

STARTED_MUNGE=0
CONF_SAVED=0
cleanup() {
    # The test cluster's jobs are all ours: none may outlive it (slurmstepd would).
    if pid_of "$S/slurmctld.pid" >/dev/null; then
        scancel --user="$(id -un)" 2>/dev/null
        for _ in $(seq 50); do [ -z "$(squeue -h 2>/dev/null)" ] && break; sleep 0.2; done
    fi
    stop_pidfile "$S/slurmd.pid" slurmd
    stop_pidfile "$S/slurmctld.pid" slurmctld
    [ "$STARTED_MUNGE" = 1 ] && stop_pidfile /run/munge/munged.pid munged
    if [ "$CONF_SAVED" = 1 ]; then
        if [ -e "$S/slurm.conf.orig" ]; then cp -p "$S/slurm.conf.orig" "$CONF"; else rm -f "$CONF"; fi
    fi
}
trap cleanup EXIT
trap 'exit 130' INT TERM

# ---------------------------------------------------------------- munge
if ! pid_of /run/munge/munged.pid >/dev/null; then
    if [ ! -s /etc/munge/munge.key ]; then
        mkdir -p /etc/munge
        dd if=/dev/urandom of=/etc/munge/munge.key bs=1024 count=1 status=none
    fi
    chown munge:munge /etc/munge /etc/munge/munge.key
    chmod 700 /etc/munge
    chmod 400 /etc/munge/munge.key
    mkdir -p /run/munge /var/lib/munge /var/log/munge
    chown munge:munge /run/munge /var/lib/munge /var/log/munge
    runuser -u munge -- /usr/sbin/munged || fatal "munged did not start"
    STARTED_MUNGE=1
    for _ in $(seq 50); do [ -S /run/munge/munge.socket.2 ] && break; sleep 0.1; done
fi
munge -n | unmunge >/dev/null 2>&1 || fatal "munge does not work (munge -n | unmunge)"

# ---------------------------------------------------------------- slurm
HOST=$(hostname -s)
CPUS=$(nproc)
mkdir -p /etc/slurm
if [ -e "$CONF" ]; then cp -p "$CONF" "$S/slurm.conf.orig"; fi
CONF_SAVED=1
cat >"$CONF" <<EOF
# Written by tests/slurm/run.sh for a single-node test cluster; restored afterwards.
ClusterName=lk-test
SlurmctldHost=$HOST
SlurmUser=root
AuthType=auth/munge
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
MpiDefault=none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
KillWait=2
StateSaveLocation=$S/state
SlurmdSpoolDir=$S/spool
SlurmctldPidFile=$S/slurmctld.pid
SlurmdPidFile=$S/slurmd.pid
SlurmctldLogFile=$S/slurmctld.log
SlurmdLogFile=$S/slurmd.log
NodeName=$HOST CPUs=$CPUS State=UNKNOWN
PartitionName=lktest Nodes=$HOST Default=YES MaxTime=INFINITE State=UP
EOF
/usr/sbin/slurmctld || fatal "slurmctld did not start (see $S/slurmctld.log)"
/usr/sbin/slurmd || fatal "slurmd did not start (see $S/slurmd.log)"
state=""
for _ in $(seq 100); do
    state=$(sinfo -h -n "$HOST" -o %t 2>/dev/null)
    case "$state" in idle*|mix*|alloc*) break ;; esac
    sleep 0.3
done
case "$state" in
    idle*|mix*|alloc*) ;;
    *) tail -5 "$S/slurmctld.log" "$S/slurmd.log"; fatal "the node is '$state', not idle" ;;
esac
got=$(timeout 60 srun -N1 hostname 2>&1) || fatal "srun -N1 hostname failed: $got"
echo "slurm: single-node cluster up in $(( $(date +%s) - T0 )) s ($HOST, $CPUS CPUs," \
    "$(sbatch --version))"

# ---------------------------------------------------------------- the tests
LK_SLURM_DIR=$S LK_SLURM_T0=$T0 python3 tests/slurm/test_slurm.py "$@"
rc=$?
if [ "$rc" = 0 ] && [ -z "${LK_KEEP:-}" ]; then
    cleanup
    trap - EXIT
    rm -rf "$S"
else
    echo "slurm: Slurm's logs are in $S"
fi
exit "$rc"
