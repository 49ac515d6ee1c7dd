#!/usr/bin/env bash
# Stage 2: each member of the shipped ensemble (`artic ensemble --split`) fine-tuned on the voices view, two runs
# at once (one torch thread each). --resume continues an interrupted run from its checkpoint.
set -euo pipefail
cd "$(dirname "$0")/../.."
VIEW=${VIEW:-corpora/lab1_voices}
EXP=${EXP:-exp/voices}
CONFIG=${CONFIG:-recipes/configs/voices_tcn_lsf_ft.json}
MAX_SECONDS=${MAX_SECONDS:-1500}
mkdir -p "$EXP"
[[ -d "$EXP/start" ]] || artic ensemble --split artic_sim/assets/default_model --out "$EXP/start"
for i in 0 1; do
  resume=(); [[ -d "$EXP/ft_$i/checkpoint" ]] && resume=(--resume)
  artic train --config "$CONFIG" --corpus "$VIEW" --init-from "$EXP/start/member$i" --out "$EXP/ft_$i" \
    --max-seconds "$MAX_SECONDS" "${resume[@]}" > "$EXP/ft_$i.log" 2>&1 &
done
wait
tail -n 2 "$EXP"/ft_*.log
