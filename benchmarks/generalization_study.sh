#!/usr/bin/env bash
# Issue 11's study (docs/generalization.md, "The study"): success on cildrive-v1's unseen
# splits against the number of generated training scenes (1, 10, 50, 200), three
# ablations at 50 scenes (no appearance randomisation, no DAgger, a larger backbone) and
# a second training seed at 200 scenes. Every point is `cildrive recipe generalist` with
# the STUDY plan below, which is the FULL recipe made small enough for eight runs in
# about 80 minutes on two CPU cores:
#   - a fixed data volume: 200 generated expert episodes at every point, spread over the
#     N scenes (200 x 1 scene ... 1 x 200 scenes), plus 8 on each built-in scene, so that
#     the curve measures diversity, not volume;
#   - one DAgger round on the *same* scenes (dagger_reuse_scenes): 40 episodes on the first
#     min(N, 40) of them, and 4 on each built-in, so that DAgger adds no new scenes;
#   - 3 epochs, then 1 fine-tuning epoch of 60,000 frames;
#   - no validation stage (the last round ships: no setting is chosen), and the benchmark
#     stage on unseen-layout and unseen-appearance only, at --runs-scale 0.25 (40 runs
#     each, on every scene of the split).
# Each point is skipped when its export exists, and a stopped point resumes (the
# recipe's own resume).
#
#   bash benchmarks/generalization_study.sh OUT_DIR
#   python benchmarks/plot_generalization.py OUT_DIR docs/generalization.png
set -euo pipefail
O=${1:?usage: generalization_study.sh OUT_DIR}; mkdir -p "$O"
log() { echo "[$(date +%T) load $(cut -d' ' -f1-3 /proc/loadavg)] $*"; }

point() {  # point NAME SCENES [extra recipe flags...]
  local name=$1 n=$2; shift 2
  [ -f "$O/$name/generalist.pt" ] && { log "$name: done before"; return; }
  local ds=$(( n < 40 ? n : 40 )) de=$(( 40 / n > 1 ? 40 / n : 1 ))
  log "$name: $n scenes x $(( 200 / n )) episodes"
  python -m cildrive recipe generalist --out "$O/$name" --no-progress \
    --plan scenes="$n" --plan episodes_per_scene=$(( 200 / n )) --plan builtin_episodes=8 --plan builtin_dressings=0 --plan overrides= \
    --plan epochs=3 --plan dagger_rounds=1 --plan dagger_reuse_scenes=true \
    --plan dagger_scenes=$ds --plan dagger_episodes_per_scene=$de \
    --plan dagger_builtin_episodes=4 --plan dagger_samples=60000 \
    --plan validation_runs_scale=0 --plan benchmark_runs_scale=0.25 \
    --plan benchmark_splits=unseen-layout,unseen-appearance "$@"
}

point n50 50
point n200 200
point n10 10
point n1 1
point n200_seed1 200 --seed 1
point n50_no_appearance 50 --plan randomize_appearance=false
point n50_cnn_l 50 --set model.backbone=cil_cnn_l
# no DAgger: round 0 of the 50-scene point (the same recipe with dagger_rounds=0)
[ -f "$O/n50_no_dagger/report.json" ] || { log n50_no_dagger; python -m cildrive benchmark \
  --checkpoint "$O/n50/train/round0/best.pt" --suite cildrive-v1 \
  --splits unseen-layout,unseen-appearance --runs-scale 0.25 --no-expert \
  --out "$O/n50_no_dagger" --no-progress; }
log done
