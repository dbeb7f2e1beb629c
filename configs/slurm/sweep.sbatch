#!/bin/bash
# One isac sweep as a SLURM job array: every array task runs one shard.
#
#   sbatch --array=1-8 configs/slurm/sweep.sbatch configs/fig7.toml
#   # when all tasks are done (or chain it: see merge.sbatch):
#   isac merge results/fig7
#
# Shard I of N is taken from the array (SLURM_ARRAY_TASK_ID counted from
# SLURM_ARRAY_TASK_MIN, N = SLURM_ARRAY_TASK_COUNT), so the same script
# serves any --array=A-B. `isac check CONFIG --shards N` shows how the
# points split before you submit. A task that is killed or times out is
# resumed by resubmitting the same task: its finished points are kept.
#
#SBATCH --job-name=isac-sweep
#SBATCH --array=1-8
#SBATCH --cpus-per-task=8
#SBATCH --mem=8G
#SBATCH --time=04:00:00
#SBATCH --output=isac-%x-%A_%a.log

set -euo pipefail

CONFIG=${1:?usage: sbatch --array=1-N sweep.sbatch CONFIG [OUT]}
OUT=${2:-results}
# The isac binary (default: the one on PATH).
ISAC=${ISAC:-isac}
# Trained models are shared by every task through a folder all nodes see;
# writes are atomic, so tasks training the same model at once are safe.
export ISAC_CACHE=${ISAC_CACHE:-$HOME/.isac-cache}

"$ISAC" run "$CONFIG" --out "$OUT" --shard slurm --threads "${SLURM_CPUS_PER_TASK:-1}"
