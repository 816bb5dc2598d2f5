#!/bin/bash
# A study as a Slurm job array: each task runs one shard into its own folder; merge them afterwards.
#   sbatch examples/slurm-array.sh                       # the default study, 8 shards
#   STUDY=studies/monte-carlo.toml OUT=runs/mc sbatch --array=0-15 examples/slurm-array.sh
# Shards follow the array: task ID runs shard (ID − MIN)/STEP of COUNT, so offsets (1-8), steps (0-14:2)
# and throttles (0-7%2) all work; an irregular list (1,4,9) is refused (pass --shard i/N yourself).
# Threads follow --cpus-per-task (SLURM_CPUS_PER_TASK). On GPU nodes ask for one GPU per task: remove one
# '#' from the --gres line; `mrasweep devices` in a task shows what it sees, WGPU_ADAPTER_NAME chooses.
#SBATCH --job-name=mrasweep
#SBATCH --array=0-7
#SBATCH --cpus-per-task=16
##SBATCH --gres=gpu:1
set -euo pipefail
STUDY="${STUDY:-studies/default.toml}"
OUT="${OUT:-runs/slurm}"
MRASWEEP="${MRASWEEP:-mrasweep}"
BACKEND="${BACKEND:-auto}"
"$MRASWEEP" run "$STUDY" --backend "$BACKEND" --out "$OUT/shard-${SLURM_ARRAY_TASK_ID}"
# afterwards, once all tasks are done: mrasweep merge "$OUT"/shard-* --out "$OUT/merged"
