#!/usr/bin/env bash
# How the shipped pretrained:generalist is made (docs/generalization.md, "Two seeds as one
# policy: an ensemble"): two runs of `cildrive recipe generalist` (the FULL plan; training
# and collection seeds 0, then 2), the ensemble of their exported networks, its benchmark
# on cildrive-v1, and the ensemble written again with the benchmark's rows inside.
# Each step is skipped when its output exists; a stopped recipe or benchmark resumes when
# the script is run again with the same OUT_DIR.
#
#   bash benchmarks/generalist_ensemble.sh OUT_DIR            # about 50 minutes on the
#                                                             # fastest two-core machine
#                                                             # measured, 95 on the slowest
#   bash benchmarks/generalist_ensemble.sh OUT_DIR --quick    # every step at toy sizes
#
# The result is OUT_DIR/generalist.pt (the shipped file's counterpart; the shipped seed-0
# member was trained on another machine, so its weights need not be these bit for bit).
set -euo pipefail
O=${1:?usage: generalist_ensemble.sh OUT_DIR [--quick]}; shift
QUICK=() RUNS=1.0
if [ "${1:-}" = "--quick" ]; then QUICK=(--quick); RUNS=0.1; fi
mkdir -p "$O"
log() { echo "[$(date +%T) load $(cut -d' ' -f1-3 /proc/loadavg)] $*"; }

member() {  # member NAME SEED
  local name=$1 seed=$2
  [ -f "$O/$name/generalist.pt" ] && { log "$name: done before"; return; }
  local seeds=()  # seed 0 is the plan's own (gF's plan); another adds both seeds
  [ "$seed" != 0 ] && seeds=(--seed "$seed" --plan "collect_seed=$seed")
  log "$name: cildrive recipe generalist, training and collection seed $seed"
  python -m cildrive recipe generalist --out "$O/$name" --no-benchmark --no-progress \
    "${QUICK[@]}" "${seeds[@]}"
}

member seed0 0
member seed2 2
MEMBERS=("$O/seed0/generalist.pt" "$O/seed2/generalist.pt")
if [ ! -f "$O/ensemble.pt" ]; then
  log "ensemble of the two"
  python -m cildrive ensemble "${MEMBERS[@]}" -o "$O/ensemble.pt"
fi
if [ ! -f "$O/benchmark/report.json" ]; then
  log "cildrive-v1 on the ensemble (runs x$RUNS)"
  python -m cildrive benchmark --suite cildrive-v1 --checkpoint "$O/ensemble.pt" \
    --no-expert --runs-scale "$RUNS" --out "$O/benchmark" --no-progress
fi
log "the ensemble with its benchmark rows -> $O/generalist.pt"
python -m cildrive ensemble "${MEMBERS[@]}" -o "$O/generalist.pt" --force \
  --benchmark "$O/benchmark/report.json"
