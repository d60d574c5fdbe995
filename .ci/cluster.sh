#!/usr/bin/env bash
# The cluster files, run for real: a one-node Slurm cluster on this machine (Debian's slurm-wlm
# and munge, started as root without systemd, everything in a temporary folder), then
#   (a) deploy/slurm-array.sh on sweeps/restitution.toml in two shards: the merged results.csv
#       byte for byte what one unsharded `koparka sweep` writes;
#   (b) a sweep made to outlast its shard's one-minute time limit (TIME=1): the shard killed by
#       Slurm at the limit (TIMEOUT), resumed from its journal by the merge's next round, and the
#       merged results.csv byte for byte the unsharded sweep's;
#   (c) the clean stop: a SIGTERM to the batch shell alone (what `--signal=B:TERM@GRACE` sends
#       before the limit) reaches koparka, which stops both shards with their finished runs kept
#       (exit 130); both resumed, the merge again byte for byte the unsharded sweep's;
#   (d) the Kubernetes manifests (claim, Indexed Job, merge Job) through kubernetes-validate,
#       strict, at the oldest Kubernetes that has their Job fields as GA (1.33) and the newest it
#       knows; their claim, image, shards and folders checked against each other; and what the
#       Containerfile copies there in the repository.
#
#   bash .ci/cluster.sh target/debug/koparka      # as root; about 4 minutes on 2 cores
#
# On any failure it says what failed, shows the jobs' and the daemons' logs and exits non-zero;
# on any exit it stops the daemons and removes its folder (kept with CLUSTER_KEEP=1).
set -euo pipefail

fail() {
    echo "cluster.sh: FAILED: $*" >&2
    exit 1
}
[ $# -eq 1 ] || fail "usage: bash .ci/cluster.sh PATH/TO/koparka"
if [ ! -f "$1" ] || [ ! -x "$1" ]; then fail "$1 is not an executable koparka"; fi
BIN=$(realpath "$1")
[ "$(id -u)" -eq 0 ] || fail "run it as root: it installs packages and starts the Slurm daemons"
cd "$(dirname "$0")/.."
repo=$PWD
started=$(date +%s)
say() { echo "cluster.sh [$(($(date +%s) - started)) s]: $*"; }

export DEBIAN_FRONTEND=noninteractive
if ! command -v slurmctld > /dev/null || ! command -v munged > /dev/null; then
    apt-get update -qq
    apt-get install -y -qq --no-install-recommends slurm-wlm munge > /dev/null
fi
python3 -m pip install --quiet --disable-pip-version-check --root-user-action=ignore \
    'kubernetes-validate==1.37.0'

# Everything of the cluster lives here. munged wants every folder above its socket searchable.
work=$(mktemp -d /tmp/koparka-cluster.XXXXXX)
chmod 755 "$work"
mkdir -p "$work/log" "$work/munge-key" "$work/munge" "$work/state" "$work/spool"
chmod 700 "$work/munge-key"
daemons=()
cleanup() {
    local status=$?
    trap - EXIT
    if [ $status -ne 0 ]; then
        for f in "$work"/*/*.log "$work"/log/*.log; do
            [ -f "$f" ] || continue
            echo "----- $f (its last 40 lines)" >&2
            tail -n 40 "$f" >&2
        done
    fi
    if [ ${#daemons[@]} -gt 0 ]; then
        # Jobs first, so that no koparka outlives the cluster (not waited for if the controller
        # is gone: each of its commands would take 10 s to give up).
        if timeout 30 scancel --user=root 2> /dev/null; then
            for _ in $(seq 20); do [ -z "$(squeue -h 2> /dev/null)" ] && break; sleep 0.5; done
        fi
        # slurmd first, munged last (the others talk through it).
        for ((i = ${#daemons[@]} - 1; i >= 0; i--)); do kill "${daemons[i]}" 2> /dev/null || true; done
        for pid in "${daemons[@]}"; do
            for _ in $(seq 50); do kill -0 "$pid" 2> /dev/null || break; sleep 0.1; done
            kill -KILL "$pid" 2> /dev/null || true
        done
    fi
    if [ -n "${CLUSTER_KEEP:-}" ]; then echo "cluster.sh: kept $work" >&2; else rm -rf "$work"; fi
    exit $status
}
trap cleanup EXIT

# munge: a fresh key, its own socket (no clash with a system munged).
mungekey --create --keyfile="$work/munge-key/munge.key"
munged --foreground --key-file="$work/munge-key/munge.key" --socket="$work/munge/socket" \
    --pid-file="$work/munge/munged.pid" --seed-file="$work/munge-key/seed" \
    < /dev/null > "$work/log/munged.log" 2>&1 &
daemons+=($!)
for _ in $(seq 50); do
    munge --socket="$work/munge/socket" --no-input > /dev/null 2>&1 && break
    sleep 0.1
done
munge --socket="$work/munge/socket" --no-input | unmunge --socket="$work/munge/socket" > /dev/null ||
    fail "munged did not start (its log is above)"

# Slurm: one node, this machine, with its real CPUs and memory as slurmd itself counts them.
node=$(hostname -s)
cpus=$(slurmd -C | sed -n 's/.* CPUs=\([0-9]*\) .*/\1/p')
memory=$(slurmd -C | sed -n 's/.* RealMemory=\([0-9]*\).*/\1/p')
if [ -z "$cpus" ] || [ -z "$memory" ]; then
    fail "slurmd -C did not tell this machine's CPUs and memory: $(slurmd -C)"
fi
export SLURM_CONF="$work/slurm.conf"
cat > "$SLURM_CONF" << EOF
# One node, everything as root, nothing outside $work; ports away from a system Slurm's.
ClusterName=koparka-ci
SlurmctldHost=$node(127.0.0.1)
SlurmctldPort=16817
SlurmdPort=16818
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$work/munge/socket
SlurmUser=root
SlurmdUser=root
StateSaveLocation=$work/state
SlurmdSpoolDir=$work/spool
SlurmctldPidFile=$work/slurmctld.pid
SlurmdPidFile=$work/slurmd.pid
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
MpiDefault=none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SchedulerType=sched/builtin
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
ReturnToService=2
# SIGKILL 10 s after a time limit's SIGTERM (30 by default); finished jobs kept 10 minutes, so
# that their states can be checked.
KillWait=10
MinJobAge=600
NodeName=$node NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$memory State=UNKNOWN
PartitionName=ci Nodes=ALL Default=YES MaxTime=INFINITE State=UP
EOF
slurmctld -D -f "$SLURM_CONF" < /dev/null > "$work/log/slurmctld.log" 2>&1 &
daemons+=($!)
slurmd -D -f "$SLURM_CONF" -N "$node" < /dev/null > "$work/log/slurmd.log" 2>&1 &
daemons+=($!)
state=
for _ in $(seq 60); do
    state=$(sinfo -h -N -o %t 2> /dev/null || true)
    [ "$state" = idle ] && break
    sleep 1
done
[ "$state" = idle ] ||
    fail "the node is not idle after 60 s (sinfo says '${state:-nothing}'): the daemons' logs are above"
say "Slurm is up: node $node, $cpus CPUs, $memory MB"

# Waits until the queue is empty, at most $1 seconds; $2 names the test for the message.
wait_for_queue() {
    local t0
    t0=$(date +%s)
    while [ -n "$(squeue -h)" ]; do
        if [ $(($(date +%s) - t0)) -gt "$1" ]; then
            squeue >&2
            fail "$2: jobs still queued after $1 s"
        fi
        sleep 2
    done
}

# Submits with deploy/slurm-array.sh (settings from the environment); prints the two job ids from
# its line `shards: job A (array of N); merge: job M; results in OUT`.
submit() {
    local line
    line=$(bash deploy/slurm-array.sh)
    echo "$line" >&2
    [[ $line =~ ^shards:\ job\ ([0-9]+)\ .*merge:\ job\ ([0-9]+) ]] ||
        fail "deploy/slurm-array.sh printed '$line', not the jobs' ids"
    echo "${BASH_REMATCH[1]} ${BASH_REMATCH[2]}"
}

# The state and exit code Slurm kept of a job: `TIMEOUT 0:15`.
job_state() {
    scontrol show job "$1" |
        sed -n 's/.*JobState=\([A-Z_]*\).*/\1/p; s/.*ExitCode=\([0-9:]*\).*/\1/p' | paste -sd' '
}

# The merged results.csv in $1 against the unsharded one in $2; $3 names the test.
same_results() {
    [ -f "$1/results.csv" ] || fail "$3: the merge wrote no results.csv (the logs are above)"
    cmp "$1/results.csv" "$2/results.csv" || fail "$3: the merged results.csv is not the unsharded sweep's"
}

passed=0

# (a) The bundled restitution sweep in two shards, merged, against one unsharded sweep.
ids=$(SHARDS=2 SWEEP=sweeps/restitution.toml OUT="$work/a/sharded" BIN="$BIN" submit)
read -r array merge <<< "$ids"
say "(a) submitted shards $array and merge $merge; the unsharded sweep meanwhile"
"$BIN" sweep sweeps/restitution.toml --out "$work/a/whole" --jobs 1 > /dev/null 2> "$work/a/whole.log" ||
    fail "(a) the unsharded sweep failed: $(tail -n 5 "$work/a/whole.log")"
wait_for_queue 300 "(a)"
same_results "$work/a/sharded" "$work/a/whole" "(a)"
say "(a) passed: 2 shards merged, results.csv byte for byte the unsharded sweep's"
passed=$((passed + 1))

# (b) A sweep that outlasts a one-minute limit: case a's strike and a second after it, many
# times over. Slurm looks at time limits every 30 s, so a shard is killed 60 to 90 s after it
# starts: the sweep is sized, from this machine's own speed, to take about 140 s on one CPU.
mkdir -p "$work/b"
long_sweep() {
    cat << EOF
title = "Outlasts a one-minute time limit"
scenes = ["$repo/scenes/krajewski2012_case_a.toml"]
set = ["simulation.duration_s=1.0"]
record = "none"

[[axis]]
key = "contact.restitution"
from = 0.0
to = 1.0
steps = $1
EOF
}
long_sweep 20 > "$work/b/calibrate.toml"
t0=$(date +%s%N)
"$BIN" sweep "$work/b/calibrate.toml" --out "$work/b/calibrate" --jobs 1 > /dev/null 2>&1 ||
    fail "(b) the calibration sweep failed"
ms_per_run=$((($(date +%s%N) - t0) / 20000000 + 1))
runs=$((140000 / ms_per_run))
long_sweep "$runs" > "$work/b/long.toml"
ids=$(SHARDS=1 TIME=1 GRACE=0 SWEEP="$work/b/long.toml" OUT="$work/b/sharded" BIN="$BIN" submit)
read -r array merge <<< "$ids"
say "(b) $runs runs of $ms_per_run ms in a shard of 1 minute: job $array, merge $merge; unsharded meanwhile"
"$BIN" sweep "$work/b/long.toml" --out "$work/b/whole" --jobs 1 > /dev/null 2> "$work/b/whole.log" ||
    fail "(b) the unsharded sweep failed: $(tail -n 5 "$work/b/whole.log")"
wait_for_queue 420 "(b)"
first=$(job_state "${array}_0")
[[ $first == TIMEOUT* ]] || fail "(b) the shard's first try ended $first, not TIMEOUT: make the sweep longer"
grep -q 'unfinished' "$work/b/sharded-merge.log" || fail "(b) the merge's first round sent no shard back"
grep -q '^resuming from' "$work/b/sharded-0.log" || fail "(b) the shard sent back did not resume"
same_results "$work/b/sharded" "$work/b/whole" "(b)"
say "(b) passed: the shard killed at its time limit ($first), resumed, merged to the unsharded results"
passed=$((passed + 1))

# (c) The same sweep in two shards, each told to stop, as the grace signal does, once it has done
# some runs: `scancel --batch` signals the batch shell alone, which `exec` made koparka.
ids=$(SHARDS=2 SWEEP="$work/b/long.toml" OUT="$work/c/sharded" BIN="$BIN" submit)
read -r array merge <<< "$ids"
say "(c) submitted shards $array and merge $merge"
for ((t = 0; ; t++)); do
    running=0
    for i in 0 1; do
        journal="$work/c/sharded/results-$i-of-2.journal"
        if [ -f "$journal" ] && [ "$(wc -l < "$journal")" -ge 5 ]; then running=$((running + 1)); fi
    done
    [ $running -eq 2 ] && break
    [ "$t" -lt 120 ] || fail "(c) the two shards have not both done some runs after 60 s"
    sleep 0.5
done
scancel --batch --signal=TERM "${array}_0" "${array}_1"
wait_for_queue 300 "(c)"
for i in 0 1; do
    first=$(job_state "${array}_$i")
    [ "$first" = "FAILED 130:0" ] || fail "(c) shard $i's first try ended '$first', not 'FAILED 130:0'"
    grep -q '^stopped: ' "$work/c/sharded-$i.log" || fail "(c) shard $i did not say it stopped"
    grep -q '^resuming from' "$work/c/sharded-$i.log" || fail "(c) shard $i did not resume from its journal"
done
same_results "$work/c/sharded" "$work/b/whole" "(c)"
say "(c) passed: both shards stopped cleanly by the signal, resumed, merged to the unsharded results"
passed=$((passed + 1))

# (d) The Kubernetes manifests: valid (strict: no unknown field), and consistent.
for version in 1.33.0 1.37.0; do
    python3 -m kubernetes_validate --strict --quiet -k "$version" deploy/kubernetes-*.yaml ||
        fail "(d) the Kubernetes manifests do not validate against Kubernetes $version"
done
python3 - deploy/kubernetes-*.yaml << 'EOF' || fail "(d) the Kubernetes manifests do not fit together"
import re, sys, yaml

docs = {}
for path in sys.argv[1:]:
    for d in yaml.safe_load_all(open(path)):
        if d:
            docs[(d["kind"], d["metadata"]["name"])] = (path, d)


def check(ok, what):
    if not ok:
        sys.exit(f"the Kubernetes manifests: {what}")


claims = {n: d for (k, n), (_, d) in docs.items() if k == "PersistentVolumeClaim"}
jobs = {n: (p, d) for (k, n), (p, d) in docs.items() if k == "Job"}
check({"koparka-sweep", "koparka-sweep-merge"} <= jobs.keys(), "no koparka-sweep or koparka-sweep-merge Job")
(shards_file, shards), (merge_file, merge) = jobs["koparka-sweep"], jobs["koparka-sweep-merge"]
check(shards_file != merge_file, "the merge Job is not in a file of its own")
check(shards["spec"].get("completionMode") == "Indexed", "the shards' Job is not Indexed")
for name, (_, job) in jobs.items():
    pod = job["spec"]["template"]["spec"]
    for v in pod.get("volumes", []):
        if "persistentVolumeClaim" in v:
            c = v["persistentVolumeClaim"]["claimName"]
            check(c in claims, f"{name}'s claim {c} is defined nowhere")
            check("ReadWriteMany" in claims[c]["spec"]["accessModes"], f"the claim {c} is not ReadWriteMany")
    for c in pod["containers"]:
        image = c["image"]
        check(":" in image and not image.endswith(":latest"), f"{name}'s image {image} has no fixed tag")
        check(c.get("imagePullPolicy") in ("IfNotPresent", "Never"), f"{name} pulls {image} every time")
        check("requests" in c.get("resources", {}), f"{name} does not ask for its CPU and memory")
shard_line = " ".join(shards["spec"]["template"]["spec"]["containers"][0].get("args", []))
n = re.search(r"--shards (\d+)", shard_line)
check(n and int(n.group(1)) == shards["spec"]["completions"], "--shards is not the Job's completions")
out = re.search(r"--out (\S+)", shard_line)
check(out and merge["spec"]["template"]["spec"]["containers"][0]["command"][-1] == out.group(1),
      "the merge does not read the folder the shards write")
EOF
# The image is not built here (no container runtime): at least what its Containerfile copies from
# the repository must be there.
copied=$(awk '$1 == "COPY" && $2 !~ /^--/ { for (i = 2; i < NF; i++) print $i }' Containerfile)
[ -n "$copied" ] || fail "(d) found no COPY in the Containerfile"
while read -r path; do
    [ -e "$path" ] || fail "(d) the Containerfile copies $path, which the repository does not have"
done <<< "$copied"
say "(d) passed: the Kubernetes manifests are valid against 1.33 and 1.37 and fit together"
passed=$((passed + 1))

echo "cluster: $passed passed, 0 failed"
