#!/usr/bin/env bash
# The workspace sweep as a Slurm job array: each array task runs one shard (`--shard env` reads
# SLURM_ARRAY_TASK_ID − SLURM_ARRAY_TASK_MIN of SLURM_ARRAY_TASK_COUNT), then a dependent job
# merges the shards into results.csv — byte for byte what one unsharded sweep writes — and draws
# the maps. Run from the repository's folder, with koparka built (`cargo build --release`):
#
#   bash deploy/slurm-array.sh            # submits both, prints their ids
#
# A task that is preempted or hits its time limit gets SIGTERM first: it stops cleanly with its
# finished runs in its journal, and a requeued task resumes from there.
set -euo pipefail
cd "$(dirname "$0")/.."
SHARDS=${SHARDS:-8}
SWEEP=${SWEEP:-sweeps/case_a_workspace.toml}
OUT=${OUT:-results/$(basename "$SWEEP" .toml)}
BIN=${BIN:-target/release/koparka}
mkdir -p "$(dirname "$OUT")"

array=$(sbatch --parsable --job-name=koparka-sweep --array=0-$((SHARDS - 1)) --cpus-per-task=4 --time=01:00:00 \
    --requeue --signal=TERM@60 --output="$OUT-%a.log" \
    --wrap "$BIN sweep $SWEEP --shard env --out $OUT --jobs \${SLURM_CPUS_PER_TASK:-1}")
merge=$(sbatch --parsable --job-name=koparka-merge --dependency=afterok:"$array" --output="$OUT-merge.log" \
    --wrap "$BIN sweep merge $OUT")
echo "shards: job $array (array of $SHARDS); merge: job $merge; results in $OUT"
