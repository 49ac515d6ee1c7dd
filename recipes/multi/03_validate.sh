#!/usr/bin/env bash
# Stage 3: every grid model on the validation speakers (per speaker RMSE / std and mean r), and the
# comparison table the default is chosen from (recipes/results/multi/comparison.md); with DEGRADE (an
# augmentation config, e.g. recipes/configs/degrade_room.json) also on one degraded copy of the validation audio
# (recipes/results/multi/comparison_degraded.md), a stand-in for recorded speech.
set -euo pipefail
cd "$(dirname "$0")/../.."
CORPUS=${CORPUS:-corpora/multi}
EXP=${EXP:-exp/multi}
GRID=${GRID:-"multi_tcn_lsf multi_tcn_logmel multi_tcn_mfcc multi_tcn_logmel_aug"}
FLAGS=(); [[ "${PARTIAL:-0}" == 1 ]] && FLAGS+=(--partial)
ARGS=(); DARGS=()
for name in $GRID; do
  [[ -f "$EXP/$name/config.json" ]] || continue
  nice -n 10 artic evaluate --network "$EXP/$name" --corpus "$CORPUS" --split validation --no-linear \
    --out "$EXP/val_$name.json" "${FLAGS[@]}"
  ARGS+=("$name=$EXP/val_$name.json")
  if [[ -n "${DEGRADE:-}" ]]; then
    nice -n 10 artic evaluate --network "$EXP/$name" --corpus "$CORPUS" --split validation --no-linear \
      --degrade "$DEGRADE" --out "$EXP/val_degraded_$name.json" "${FLAGS[@]}"
    DARGS+=("$name=$EXP/val_degraded_$name.json")
  fi
done
mkdir -p recipes/results/multi
python3 -m artic_sim.training.evaluation compare --out recipes/results/multi/comparison.md "${ARGS[@]}"
if [[ -n "${DEGRADE:-}" ]]; then
  python3 -m artic_sim.training.evaluation compare --out recipes/results/multi/comparison_degraded.md "${DARGS[@]}"
fi
