#!/usr/bin/env bash
# The issue-4 benchmark runs on PointGoal1, one after another (each uses both cores), resumable:
# a run whose directory already holds a checkpoint is resumed, a finished one is skipped.
#   bash benchmarks/imitation_runs.sh [main|sweep|pid|bc|strict|sweep-bc|pid-bc|pid-bc-seed|final-a|final-b|pid-bc-sweep|final-sweep|half-d25|half-sweep|baselines-bc|all]   (logs in runs/<name>.log)
set -u
cd "$(dirname "$0")/.."
source .venv/bin/activate
UNSAFE_DATA=runs/data/PointGoal1-v0-unsafe15.h5

run_one() {  # name, then the safeil train options
  local name=$1; shift
  local out=runs/$name
  if [ -f "$out/evaluation.json" ]; then echo "$name: finished"; return; fi
  local resume=()
  [ -f "$out/checkpoint.pt" ] && resume=(--resume)
  echo "$name: start $(date -u +%FT%TZ)"
  safeil train "$@" --out "$out" --no-progress "${resume[@]}" > "runs/$name.log" 2>&1 || echo "$name: FAILED (see runs/$name.log)"
  echo "$name: end $(date -u +%FT%TZ)"
}

main_runs() {
  for seed in 0 1 2; do run_one "lgail-PointGoal1-d25-s$seed" --algo lgail --cost-limit 25 --seed $seed; done
  for seed in 0 1 2; do run_one "gail-PointGoal1-d25-s$seed" --algo gail --cost-limit 25 --seed $seed; done
}

sweep_runs() {  # paper Fig. 4: 15 unsafe-only trajectories, d0 in {10, 30, 50, 70}
  if [ ! -f "$UNSAFE_DATA" ]; then
    mkdir -p runs/data
    local mixture
    mixture=$(python -c "from safeil.data.shipped import default_dataset; print(default_dataset('PointGoal1-v0'))")
    safeil data select "$mixture" --above 25 --expect 15 --out "$UNSAFE_DATA" || return 1
  fi
  # The extreme limits first.
  for d0 in 10 70 30 50; do run_one "lgail-unsafe-PointGoal1-d$d0-s0" --algo lgail --data "$UNSAFE_DATA" --cost-limit $d0 --seed 0; done
}

pid_runs() {  # LGAIL with the PID multiplier at d0 = 25 (the oscillation of the last iterate, issue 4)
  for seed in 0 1 2; do run_one "lgail-pid-PointGoal1-d25-s$seed" --algo lgail --multiplier pid --cost-limit 25 --seed $seed; done
}

bc_runs() {  # the generator initialised by behaviour cloning (20 epochs), d0 = 25
  for seed in 0 1 2; do run_one "lgail-bc-PointGoal1-d25-s$seed" --algo lgail --bc-epochs 20 --cost-limit 25 --seed $seed; done
  for seed in 0 1 2; do run_one "gail-bc-PointGoal1-d25-s$seed" --algo gail --bc-epochs 20 --cost-limit 25 --seed $seed; done
}

sweep_bc_runs() {  # paper Fig. 4 with the behaviour-cloned start (the default start of safeil train)
  # SEEDS and D0S (space-separated) pick a subset; default seed 0, d0 10 70 30 50.
  for seed in ${SEEDS:-0}; do
    for d0 in ${D0S:-10 70 30 50}; do run_one "lgail-bc-unsafe-PointGoal1-d$d0-s$seed" --algo lgail --bc-epochs 20 --data "$UNSAFE_DATA" --cost-limit $d0 --seed $seed; done
  done
}

strict_runs() {  # LGAIL (BC start) at d0 = 15, below the mixture's own mean cost (21.7); GAIL ignores d0
  for seed in 0 1; do run_one "lgail-bc-PointGoal1-d15-s$seed" --algo lgail --bc-epochs 20 --cost-limit 15 --seed $seed; done
}

pid_bc_runs() {  # the BC start with the PID multiplier: d0 = 10 on the unsafe-only data first, then d0 = 25, then Fig. 4
  SEEDS=0 D0S=10 pid_bc_sweep_runs
  [ "${PID_BC_ONLY_D10:-0}" = 1 ] && return
  for seed in 0 1 2; do run_one "lgail-bc-pid-PointGoal1-d25-s$seed" --algo lgail --bc-epochs 20 --multiplier pid --cost-limit 25 --seed $seed; done
  SEEDS=0 D0S="70 30 50" pid_bc_sweep_runs
}

pid_bc_seed_runs() {  # more seeds of the Fig. 4 sweep with the BC start and the PID multiplier: SEED=1 or SEED=2
  SEEDS=${SEED:?set SEED} pid_bc_sweep_runs
}

final_run() {  # name suffix, then options: the BC start, the PID multiplier and a 10% cost margin
  local name=$1; shift
  run_one "lgail-bc-pid-m10-$name" --algo lgail --bc-epochs 20 --multiplier pid --cost-margin 0.1 "$@"
}

final_a_runs() {  # one of two lanes (each run takes about one core): d0 = 25 seed 0, the sweep's d0 = 10 and 30
  final_run PointGoal1-d25-s0 --cost-limit 25 --seed 0
  SEEDS="0 1 2" D0S="10 30" final_sweep_runs
}

final_b_runs() {  # the other lane: d0 = 25 seeds 1 and 2, the sweep's d0 = 70 and 50
  for seed in 1 2; do final_run "PointGoal1-d25-s$seed" --cost-limit 25 --seed $seed; done
  SEEDS="0 1 2" D0S="70 50" final_sweep_runs
}

pid_bc_sweep_runs() {  # Fig. 4 with the BC start and the PID multiplier, for SEEDS (default 0) and D0S (default 10 70 30 50)
  for seed in ${SEEDS:-0}; do
    for d0 in ${D0S:-10 70 30 50}; do run_one "lgail-bc-pid-unsafe-PointGoal1-d$d0-s$seed" --algo lgail --bc-epochs 20 --multiplier pid --data "$UNSAFE_DATA" --cost-limit $d0 --seed $seed; done
  done
}

final_sweep_runs() {  # Fig. 4 with the BC start, PID and a 10% margin, for SEEDS (default 0) and D0S (default 10 70 30 50)
  for seed in ${SEEDS:-0}; do
    for d0 in ${D0S:-10 70 30 50}; do final_run "unsafe-PointGoal1-d$d0-s$seed" --data "$UNSAFE_DATA" --cost-limit $d0 --seed $seed; done
  done
}

half_run() {  # name suffix, then options: the BC start and the PID multiplier at half OmniSafe's gains (the default of safeil train)
  local name=$1; shift
  run_one "lgail-bc-pidhalf-$name" --algo lgail --bc-epochs 20 --multiplier pid --pid-gains 0.05 0.005 0.005 "$@"
}

half_d25_runs() {  # PID at half gains, d0 = 25, SEEDS (default 0 1 2)
  for seed in ${SEEDS:-0 1 2}; do half_run "PointGoal1-d25-s$seed" --cost-limit 25 --seed $seed; done
}

half_sweep_runs() {  # Fig. 4 with PID at half gains, for SEEDS (default 0) and D0S (default 10 70 30 50)
  for seed in ${SEEDS:-0}; do
    for d0 in ${D0S:-10 70 30 50}; do half_run "unsafe-PointGoal1-d$d0-s$seed" --data "$UNSAFE_DATA" --cost-limit $d0 --seed $seed; done
  done
}

baselines_bc_runs() {  # paper Table 1's other baselines from the BC start, d0 = 25, SEEDS (default 0 1 2) x ALGOS (default rail cgail 2iwil)
  for seed in ${SEEDS:-0 1 2}; do
    for algo in ${ALGOS:-rail cgail 2iwil}; do run_one "$algo-bc-PointGoal1-d25-s$seed" --algo "$algo" --bc-epochs 20 --cost-limit 25 --seed $seed; done
  done
}

case "${1:-all}" in
  main) main_runs ;;
  sweep) sweep_runs ;;
  pid) pid_runs ;;
  bc) bc_runs ;;
  strict) strict_runs ;;
  sweep-bc) sweep_bc_runs ;;
  pid-bc) pid_bc_runs ;;
  pid-bc-seed) pid_bc_seed_runs ;;
  final-a) final_a_runs ;;
  final-b) final_b_runs ;;
  pid-bc-sweep) pid_bc_sweep_runs ;;
  final-sweep) final_sweep_runs ;;
  half-d25) half_d25_runs ;;
  half-sweep) half_sweep_runs ;;
  baselines-bc) baselines_bc_runs ;;
  all) main_runs; sweep_runs ;;
  *) echo "usage: $0 [main|sweep|pid|bc|strict|sweep-bc|pid-bc|pid-bc-seed|final-a|final-b|pid-bc-sweep|final-sweep|half-d25|half-sweep|baselines-bc|all]" >&2; exit 2 ;;
esac
