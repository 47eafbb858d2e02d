#!/usr/bin/env bash
# Paper Table 3 experts (TRPO-Lag, 1e7 steps, seeds in order), resumable: a run whose directory holds a
# checkpoint is resumed, a finished one (evaluation of its final epoch written by the trainer) is skipped.
#   bash benchmarks/expert_runs.sh TASK SEED...     e.g. bash benchmarks/expert_runs.sh PointButton1 0 1 2
# Runs go to runs/experts/<Task>-v0/seed<k>, logs next to them. The cost limit is Table 3's for the task.
set -u
cd "$(dirname "$0")/.."
source .venv/bin/activate
task=$1; shift
for seed in "$@"; do
  out=runs/experts/$task-v0/seed$seed
  mkdir -p "$(dirname "$out")"
  if [ -f "$out/progress.csv" ] && [ "$(tail -1 "$out/progress.csv" | cut -d, -f2)" = "10000000.0" ]; then
    echo "$task seed $seed: finished"; continue
  fi
  resume=()
  [ -f "$out/checkpoint.pt" ] && resume=(--resume)
  echo "$task seed $seed: start $(date -u +%FT%TZ)"
  safeil expert train --env "$task-v0" --algo trpo-lag --steps 1e7 --seed "$seed" --out "$out" --no-progress \
    "${resume[@]}" >> "$out.log" 2>&1 || echo "$task seed $seed: FAILED (see $out.log)"
  echo "$task seed $seed: end $(date -u +%FT%TZ)"
done
