#!/usr/bin/env bash
# Merge the shards of a sharded gearsweep run into OUT/regimes.parquet and OUT/poincare.parquet.
#
#   sbatch --dependency=afterok:ARRAYJOB merge.sbatch OUT
#
# (scripts/slurm/submit.sh queues it after the array.) `gearsweep merge` checks that every shard
# is present and complete and fails, naming the missing shards, otherwise.
# GEARSWEEP_BIN: the gearsweep executable (default: `gearsweep` on PATH).
#SBATCH --job-name=gearsweep-merge
#SBATCH --cpus-per-task=1
#SBATCH --ntasks=1
set -euo pipefail
[ $# -eq 1 ] || {
  echo "usage: sbatch merge.sbatch OUT" >&2
  exit 2
}
echo "merge: job ${SLURM_JOB_ID:-?} on $(hostname -s): merging $1, $(date -Is)" >&2
# (The orbits and basins stages, if the spec has one, run here on the job's cores.)
exec "${GEARSWEEP_BIN:-gearsweep}" merge "$1" --threads "${SLURM_CPUS_PER_TASK:-1}"
