#!/usr/bin/env bash
# Issue 13's policy study, as run on 2026-12-18 (docs/training.md, "Learned speed"): a
# generalist policy with a target-speed head on the two built-in dynamic scenes, five
# DAgger rounds, the round picked on validation seeds (1,550,000 and 1,550,001: the
# cildrive-v2-val dynamic split's), then the test on the cildrive-v2 dynamic split's
# seeds (1,050,000 and 1,050,001) and that split itself. Each step is skipped when its
# output exists, so a stopped study resumes. About 90 minutes on two CPU cores, and
# about 60 more for rounds 6 to 10 (below).
# One difference from the run reported in issue 13's note: there, DAgger round 1 was
# collected with a first round-0 policy trained before optim.target_speed_yield_weight
# existed (an unweighted L1, which never predicted a stop); this script uses the weighted
# round 0 throughout, so its numbers can differ.
#
#   bash benchmarks/dynamic_policy.sh OUT_DIR
set -euo pipefail
O=${1:?usage: dynamic_policy.sh OUT_DIR}; mkdir -p "$O/data" "$O/train" "$O/eval"
C="python -m cildrive"
BOTH="--scene narrow_track_dynamic --scene parking_lot_dynamic"
SET="--config generalist --set model.target_speed=true"
log() { echo "[$(date +%T) load $(cut -d' ' -f1-3 /proc/loadavg)] $*"; }
SCENES="narrow_track_dynamic parking_lot_dynamic"
# the cildrive-v2-val / cildrive-v2 dynamic split's seeds of each scene
val_seed() { [ "$1" = narrow_track_dynamic ] && echo 1550000 || echo 1550001; }
test_seed() { [ "$1" = narrow_track_dynamic ] && echo 1050000 || echo 1050001; }
validate() {  # validate NAME K...: rounds K, 50 runs a scene -> eval/NAME_round<K>_<scene>
  local name=$1 k s d; shift
  for k; do
    for s in $SCENES; do
      d=$O/eval/${name}_round${k}_$s
      [ -f "$d/report.json" ] || $C evaluate --checkpoint "$O/train/round$k/best.pt" \
        --scene $s --runs 50 --seed "$(val_seed $s)" --batch-size 25 --out "$d" --no-progress
    done
  done
}
test_on() {  # test_on PREFIX [ROUND]: ROUND's policy (the expert without one), 100 runs a
  local prefix=$1 round=${2:-} s d driver  # scene on the test seeds -> eval/PREFIX_<scene>
  for s in $SCENES; do
    d=$O/eval/${prefix}_$s
    [ -f "$d/report.json" ] && continue
    if [ -n "$round" ]; then driver=(--checkpoint "$O/train/$round/best.pt")
    else driver=(--driver expert); fi
    $C evaluate "${driver[@]}" --scene $s --runs 100 --seed "$(test_seed $s)" \
      --batch-size 25 --out "$d" --no-progress
  done
}

# round 0: 60 expert episodes per scene (60 % with steering noise), 3 epochs
[ -f "$O/data/expert.h5" ] || { log expert; $C collect $BOTH --episodes 60 --seed 0 \
  --noise-probability 0.6 --workers 2 --batch-size 25 --out "$O/data/expert.h5" --no-progress; }
[ -f "$O/train/round0/best.pt" ] || { log round0; $C train --data "$O/data/expert.h5" $SET \
  --epochs 3 --out "$O/train/round0" --no-progress; }
# rounds 1 to 5: the last round's policy drives, the expert labels; fine-tune 1 epoch on
# everything so far (rounds 1 and 2 on both scenes, then the lot only, where it crashed)
data=("$O/data/expert.h5")
for k in 1 2 3 4 5; do
  prev=$O/train/round$((k - 1))/best.pt
  case $k in 1) where="$BOTH"; n=30;; 2) where="$BOTH"; n=40;;
              *) where="--scene parking_lot_dynamic"; n=60;; esac
  [ -f "$O/data/dagger$k.h5" ] || { log dagger$k; $C collect $where --episodes $n --seed $k \
    --checkpoint "$prev" --workers 2 --batch-size 20 --out "$O/data/dagger$k.h5" --no-progress; }
  data+=("$O/data/dagger$k.h5")
  extra=(); [ $k -lt 5 ] || extra=(--set data.samples_per_epoch=120000)
  [ -f "$O/train/round$k/best.pt" ] || { log round$k; $C train --data "${data[@]}" $SET \
    --set train.init_from="$prev" "${extra[@]}" --epochs 1 --out "$O/train/round$k" --no-progress; }
done
# validation: 50 runs per scene and round
validate val 0 1 2 3 4 5
# the test, for the round with the fewest validation crashes (then the most successes)
R=${ROUND:-round5}
test_on "test_${R}_policy" "$R"
test_on "test_${R}_expert"
[ -f "$O/bench_$R/benchmark.json" ] || $C benchmark --checkpoint "$O/train/$R/best.pt" \
  --suite cildrive-v2 --splits dynamic --out "$O/bench_$R" --no-progress

# Rounds 6 to 9 (stop 22): narrow_track_dynamic gained a slow car ahead, which the expert
# now passes where there is room (or makes way for, when it comes the other way). The
# round-5 policy had never seen it. Round 6: 40 expert episodes of the new scene (60 %
# noisy, seed 6) and a DAgger round there with round 5 driving (60 episodes, seed 7); a
# fine-tune of round 5 on everything, 120,000 frames drawn. Round 7: a DAgger round on the
# track (80 episodes, seed 8) with round 6 driving; a fine-tune of round 6 over the expert
# files, lot round 5 and the new track files, every frame once. Rounds 8 and 9: the same
# with 80 track and 30 lot episodes each (seed k + 1), on all of round 7's files and since.
[ -f "$O/data/expert_track_slow.h5" ] || { log expert_track_slow; $C collect \
  --scene narrow_track_dynamic --episodes 40 --seed 6 --noise-probability 0.6 --workers 2 \
  --batch-size 20 --out "$O/data/expert_track_slow.h5" --no-progress; }
[ -f "$O/data/dagger6.h5" ] || { log dagger6; $C collect --scene narrow_track_dynamic \
  --episodes 60 --seed 7 --checkpoint "$O/train/round5/best.pt" --workers 2 --batch-size 20 \
  --out "$O/data/dagger6.h5" --no-progress; }
data+=("$O/data/expert_track_slow.h5" "$O/data/dagger6.h5")
[ -f "$O/train/round6/best.pt" ] || { log round6; $C train --data "${data[@]}" $SET \
  --set train.init_from="$O/train/round5/best.pt" --set data.samples_per_epoch=120000 \
  --epochs 1 --out "$O/train/round6" --no-progress; }
late=("$O/data/expert.h5" "$O/data/dagger5.h5" "$O/data/expert_track_slow.h5" "$O/data/dagger6.h5")
for k in 7 8 9; do
  prev=$O/train/round$((k - 1))/best.pt
  [ -f "$O/data/dagger$k.h5" ] || { log dagger$k; $C collect --scene narrow_track_dynamic \
    --episodes 80 --seed $((k + 1)) --checkpoint "$prev" --workers 2 --batch-size 20 \
    --out "$O/data/dagger$k.h5" --no-progress; }
  late+=("$O/data/dagger$k.h5")
  if [ $k -gt 7 ]; then
    [ -f "$O/data/dagger${k}_lot.h5" ] || { log dagger${k}_lot; $C collect \
      --scene parking_lot_dynamic --episodes 30 --seed $((k + 1)) --checkpoint "$prev" \
      --workers 2 --batch-size 15 --out "$O/data/dagger${k}_lot.h5" --no-progress; }
    late+=("$O/data/dagger${k}_lot.h5")
  fi
  [ -f "$O/train/round$k/best.pt" ] || { log round$k; $C train --data "${late[@]}" $SET \
    --set train.init_from="$prev" --epochs 1 --out "$O/train/round$k" --no-progress; }
done
validate v3val 5 6 7 8 9  # validation of rounds 5 to 9 on today's scenes
# the test, for the round with the fewest validation crashes on both scenes (round 9)
R9=${ROUND9:-round9}
test_on "v3test_${R9}_policy" "$R9"
test_on v3test_expert
[ -f "$O/bench3_$R9/benchmark.json" ] || $C benchmark --checkpoint "$O/train/$R9/best.pt" \
  --suite cildrive-v3 --splits dynamic --out "$O/bench3_$R9" --no-progress

# Round 10: round 9 drives 20 generated scenes with agents (training generator seeds 100
# to 109 of each kind, 3 episodes each, seed 11) and the expert drives them too (2 each,
# 60 % noisy, seed 12); a fine-tune of round 9 on everything of round 9 and these. Rounds
# 9 and 10 are compared on the cildrive-v3-val dynamic split; the better is tested.
GEN=(); for kind in parking_lot narrow_track; do
  for sd in $(seq 100 109); do GEN+=(--scene "generated:$kind:$sd:agents"); done; done
[ -f "$O/data/dagger10_gen.h5" ] || { log dagger10_gen; $C collect "${GEN[@]}" --episodes 3 \
  --seed 11 --checkpoint "$O/train/round9/best.pt" --workers 2 --batch-size 20 \
  --out "$O/data/dagger10_gen.h5" --no-progress; }
[ -f "$O/data/expert10_gen.h5" ] || { log expert10_gen; $C collect "${GEN[@]}" --episodes 2 \
  --seed 12 --noise-probability 0.6 --workers 2 --batch-size 20 \
  --out "$O/data/expert10_gen.h5" --no-progress; }
late+=("$O/data/dagger10_gen.h5" "$O/data/expert10_gen.h5")
[ -f "$O/train/round10/best.pt" ] || { log round10; $C train --data "${late[@]}" $SET \
  --set train.init_from="$O/train/round9/best.pt" --epochs 1 --out "$O/train/round10" \
  --no-progress; }
for k in 9 10; do
  [ -f "$O/v3val_dyn_round$k/report.json" ] || $C benchmark --checkpoint \
    "$O/train/round$k/best.pt" --suite cildrive-v3-val --splits dynamic --no-expert \
    --out "$O/v3val_dyn_round$k" --no-progress
done
test_on v3test_round10_policy round10
[ -f "$O/bench3_round10/report.json" ] || $C benchmark --checkpoint "$O/train/round10/best.pt" \
  --suite cildrive-v3 --splits dynamic --no-expert --out "$O/bench3_round10" --no-progress
log done
