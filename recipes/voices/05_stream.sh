#!/usr/bin/env bash
# Stage 5: the stream model taught to agree with the offline default on other voices. The teacher view of the
# voices view and of 600 new phone strings (training.distill: EMA = the offline default's prediction from each
# utterance's clean audio), the stream model fine-tuned on it (one run; the shipped weights came from two such runs,
# the first without the phone strings and voices_stream_distill.json, recipes/voices/RESULTS.md), then streamed against the offline default on the validation
# speakers (the choice: VocalTractLab audio and the held-out voices), the test speakers and the real check set.
set -euo pipefail
cd "$(dirname "$0")/../.."
VIEW=${VIEW:-corpora/lab1_voices}
TEACHER=${TEACHER:-${VIEW}_teacher2}
STRINGS=${STRINGS:-corpora/phone_strings600}
EXP=${EXP:-exp/voices}
REAL=${REAL:-../shared/real_ema}
mkdir -p "$EXP"
# 600 new phone strings said by the training voices: speech without articulation, the teacher gives their target
[[ -d "$STRINGS" ]] || python3 -c "import sys; from artic_sim.corpora.voices_view import write_phone_string_renditions as w
w(sys.argv[1], 600)" "$STRINGS"
[[ -d "$TEACHER" ]] || python3 -c "import sys; from artic_sim.training.distill import write_teacher_view as w
w(sys.argv[1], sys.argv[2], 'artic_sim/assets/default_model', extra=sys.argv[3])" "$VIEW" "$TEACHER" "$STRINGS"
resume=(); [[ -d "$EXP/stream_distill/checkpoint" ]] && resume=(--resume)
artic train --config recipes/configs/voices_stream_distill2.json --corpus "$TEACHER" \
  --init-from artic_sim/assets/stream_model --out "$EXP/stream_distill" --max-seconds "${MAX_SECONDS:-1200}" \
  "${resume[@]}" > "$EXP/stream_distill.log" 2>&1
for split in validation:f12,f50,m60 test:m30,m08,f35; do
  python3 recipes/stream/evaluate_stream.py --model "$EXP/stream_distill" --corpus "$VIEW" --speakers "${split#*:}" \
    --out "$EXP/stream_${split%%:*}_distill.json" > /dev/null
done
if [[ -d "$REAL" ]]; then  # (a bare `[[ ]] && ...` as the last command would exit 1 without the folder)
  python3 recipes/stream/evaluate_stream.py --model "$EXP/stream_distill" --real "$REAL" \
    --out "$EXP/stream_real_distill.json" > /dev/null
fi
# to ship it: copy config.json and model.safetensors into artic_sim/assets/stream_model (calibration.json stays:
# the network predicts in the same frame as the offline default it learnt from)
