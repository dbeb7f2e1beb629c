#!/bin/bash
# Merges the shards of a sweep once every array task has finished:
#
#   jid=$(sbatch --parsable --array=1-8 configs/slurm/sweep.sbatch configs/fig7.toml)
#   sbatch --dependency=afterok:$jid configs/slurm/merge.sbatch results/fig7
#
# `isac merge` refuses shards of different configs or isac versions and
# names every missing or duplicated point.
#
#SBATCH --job-name=isac-merge
#SBATCH --cpus-per-task=1
#SBATCH --time=00:10:00
#SBATCH --output=isac-%x-%j.log

set -euo pipefail

PREFIX=${1:?usage: sbatch merge.sbatch OUT/NAME}
ISAC=${ISAC:-isac}

"$ISAC" merge "$PREFIX"
