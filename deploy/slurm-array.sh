#!/usr/bin/env bash
# A sweep as a Slurm job array: each array task runs one shard (`--shard I/N`), then a merge job
# joins the shards into $OUT/results.csv — byte for byte what one unsharded `koparka sweep` writes
# — and draws the maps. Run it from anywhere, with koparka built (`cargo build --release`):
#
#   SHARDS=8 SWEEP=sweeps/case_a_workspace.toml bash deploy/slurm-array.sh
#
# It prints the two job ids (`shards: job A (array of N); merge: job M; results in OUT`). Its
# settings come from the environment; paths are relative to the repository's folder, which is
# every job's working folder:
#
#   SHARDS=8                            array tasks, one shard each
#   SWEEP=sweeps/case_a_workspace.toml  the sweep file
#   OUT=results/<sweep's stem>          the results' folder
#   BIN=target/release/koparka          koparka
#   CPUS=1                              CPUs of each shard, and its --jobs
#   MEM=512M                            memory of each job (a sweep needs some tens of MB)
#   TIME=01:00:00                       each shard's time limit
#   MERGE_TIME=00:30:00                 the merge's
#   GRACE=120                           seconds before its time limit a shard is told to stop
#                                       (0: not told; Slurm's own SIGTERM at the limit then)
#   RESUMES=3                           rounds of resuming unfinished shards before the merge fails
#
# Partition, account and the like come from Slurm's own SBATCH_PARTITION, SBATCH_ACCOUNT, ...
# Each shard's log is $OUT-<shard>.log and the merge's $OUT-merge.log, appended to on a resume.
# The merge job printed may hand over to a later one: its log says so. To cancel everything:
# `scancel -n koparka-merge; scancel -n koparka-sweep` (the merge first, or it sends the cancelled
# shards back; submitting again later resumes them). To stop a shard cleanly by hand, as the
# grace signal does: `scancel --batch --signal=TERM JOB_I`; the merge resumes it.
#
# How a shard that does not finish is finished all the same:
# - `--signal=B:TERM@GRACE`: GRACE seconds (up to 30 more: Slurm looks every 30 s) before the
#   time limit, Slurm sends SIGTERM to the batch shell (`B:`) — and the batch shell *is* koparka
#   (`exec` below), so koparka gets it, lets the runs under way end, keeps every finished run in
#   its journal ($OUT/results-I-of-N.journal) and exits 130. Without `B:` the signal goes only to
#   job steps, and a batch script has none. At the limit itself Slurm sends SIGTERM to everything
#   in the job and SIGKILL KillWait seconds later: the journal holds every finished run either way
#   (a line cut short is the run that was being written, and runs again).
# - `--requeue` only covers node failure and preemption, not a time limit, and an `afterok` merge
#   waits for ever on a shard that did not succeed. So the merge depends with `afterany`, which
#   starts it once every shard has ended, however, and first checks the shards' files. If one is
#   unfinished (a journal left, or no results-I-of-N.json written since the submission), it
#   submits those shards again as a new array, each resuming from its journal, and a new merge
#   after them; at most RESUMES times, and then it fails, naming the shards. It never merges an
#   incomplete sweep (and `koparka sweep merge` itself refuses one, naming the missing runs).
set -euo pipefail

SHARDS=${SHARDS:-8}
SWEEP=${SWEEP:-sweeps/case_a_workspace.toml}
OUT=${OUT:-results/$(basename "$SWEEP" .toml)}
BIN=${BIN:-target/release/koparka}
CPUS=${CPUS:-1}
MEM=${MEM:-512M}
TIME=${TIME:-01:00:00}
MERGE_TIME=${MERGE_TIME:-00:30:00}
GRACE=${GRACE:-120}
RESUMES=${RESUMES:-3}
OUT=${OUT%/}
for n in SHARDS CPUS; do
    [[ ${!n} =~ ^[1-9][0-9]*$ ]] || { echo "slurm-array.sh: $n=${!n}: not 1 or more" >&2; exit 2; }
done
for n in GRACE RESUMES; do
    [[ ${!n} =~ ^[0-9]+$ ]] || { echo "slurm-array.sh: $n=${!n}: not 0 or more" >&2; exit 2; }
done
# The jobs see these (sbatch passes the environment on), so a resubmission is the same sweep.
export SHARDS SWEEP OUT BIN CPUS MEM TIME MERGE_TIME GRACE RESUMES

# Submits the shards in $1 (`0-7`, or `1,5` on a resume) as one array; prints its job id.
submit_shards() {
    local signal=()
    if [ "$GRACE" -gt 0 ]; then signal=(--signal="B:TERM@$GRACE"); fi
    sbatch --parsable --job-name=koparka-sweep --array="$1" --cpus-per-task="$CPUS" --mem="$MEM" \
        --time="$TIME" --requeue "${signal[@]}" --open-mode=append --output="$OUT-%a.log" \
        deploy/slurm-array.sh shard | cut -d';' -f1
}

# Submits the merge, to start when job $1 (every task of it) has ended; $2 is its round.
submit_merge() {
    sbatch --parsable --job-name=koparka-merge --dependency="afterany:$1" --cpus-per-task=1 \
        --mem="$MEM" --time="$MERGE_TIME" --open-mode=append --output="$OUT-merge.log" \
        deploy/slurm-array.sh merge "$2" | cut -d';' -f1
}

case "${1:-submit}" in
submit)
    # The repository's folder: every job starts in the folder it was submitted from.
    cd "$(dirname "$0")/.."
    if [ ! -x "$BIN" ]; then echo "slurm-array.sh: no executable $BIN (set BIN)" >&2; exit 1; fi
    if [ ! -f "$SWEEP" ]; then echo "slurm-array.sh: no file $SWEEP (set SWEEP)" >&2; exit 1; fi
    mkdir -p "$OUT"
    # Shard results older than this mark are not this submission's: a shard that fails before
    # it even starts its journal must not pass for finished on an earlier run's file.
    touch "$OUT/.slurm-submitted"
    array=$(submit_shards "0-$((SHARDS - 1))")
    merge=$(submit_merge "$array" 1)
    echo "shards: job $array (array of $SHARDS); merge: job $merge; results in $OUT"
    ;;
shard)
    # Shard I of N, I the array index: explicit, so that a resubmitted array of only some
    # indexes (`--array=1,5`) runs the same shards. `exec`, so that koparka gets the B: signal.
    exec "$BIN" sweep "$SWEEP" --shard "$SLURM_ARRAY_TASK_ID/$SHARDS" --out "$OUT" --jobs "$CPUS"
    ;;
merge)
    round=${2:-1}
    unfinished=()
    for ((i = 0; i < SHARDS; i++)); do
        stem="$OUT/results-$i-of-$SHARDS"
        if [ -e "$stem.journal" ] || [ ! "$stem.json" -nt "$OUT/.slurm-submitted" ]; then
            unfinished+=("$i")
        fi
    done
    if [ ${#unfinished[@]} -eq 0 ]; then
        echo "koparka-merge (round $round): every shard finished; merging"
        exec "$BIN" sweep merge "$OUT"
    fi
    list=$(IFS=,; echo "${unfinished[*]}")
    if [ "$round" -gt "$RESUMES" ]; then
        echo "koparka-merge: FAILED: shards $list of $SHARDS are still unfinished after" \
            "$RESUMES resumes; nothing merged. See $OUT-<shard>.log; fix the cause, then run" \
            "this script again (the shards resume from their journals)" >&2
        exit 1
    fi
    array=$(submit_shards "$list")
    merge=$(submit_merge "$array" $((round + 1)))
    echo "koparka-merge (round $round): shards $list unfinished (time limit, stop or failure):" \
        "resumed as job $array; the merge is now job $merge"
    ;;
*)
    echo "usage: [SHARDS=N SWEEP=... OUT=... BIN=...] bash deploy/slurm-array.sh" >&2
    exit 2
    ;;
esac
