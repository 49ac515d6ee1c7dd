#!/usr/bin/env bash
# Stage 4: r per voice on the validation split (held-out voices: what a choice may use) and the test split
# (reported only), the synthetic test speakers' VocalTractLab audio, and the real check set, new model against
# the shipped default.
set -euo pipefail
cd "$(dirname "$0")/../.."
VIEW=${VIEW:-corpora/lab1_voices}
POINTS=${POINTS:-corpora/lab1_vtlpoints}
EXP=${EXP:-exp/voices}
REAL=${REAL:-../shared/real_ema}
for split in validation test; do
  python3 recipes/voices/evaluate_voices.py --corpus "$VIEW" --split "$split" \
    --model new="$EXP/final" --model default=artic_sim/assets/default_model --out "$EXP/voices_$split.json"
done
artic evaluate --network "$EXP/final" --also previous_default=artic_sim/assets/default_model \
  --corpus "$POINTS" --split test --no-linear --out "$EXP/test.json"
if [[ -d "$REAL" ]]; then
  artic evaluate --network "$EXP/final" --real "$REAL" --out "$EXP/real_final.json"
  ARTIC=artic python3 "$REAL/score.py" --network "$EXP/final" | tee "$EXP/real_score.txt"
fi
