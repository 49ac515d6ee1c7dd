#!/usr/bin/env bash
# Stage 1: the voices view (issue 21 item 2). From a multi-speaker corpus with placed coils
# (recipes/lab/01_corpus.sh), its vertex view (VocalTractLab's own points, which the shipped default
# predicts), then each training utterance said by four festival diphone voices of real speakers on its own
# phones and durations, validation and test utterances by two other voices. Festival and its voices come
# from Debian (scripts/setup.sh installs them). About 20 s for 200 utterances. PER_UTTERANCE=k: each training
# utterance said by k drawn training voices instead of all four.
set -euo pipefail
cd "$(dirname "$0")/../.."
CORPUS=${CORPUS:-corpora/lab1}
POINTS=${POINTS:-${CORPUS}_vtlpoints}
VIEW=${VIEW:-${CORPUS}_voices}
command -v festival >/dev/null || { echo "error: festival is not installed (bash scripts/setup.sh installs it)" >&2; exit 1; }
[[ -d "$POINTS" ]] || python3 -c "import sys; from artic_sim.corpora.vertex_view import write_vertex_view as w; w(sys.argv[1], sys.argv[2])" "$CORPUS" "$POINTS"
[[ -d "$VIEW" ]] || python3 -c "import sys; from artic_sim.corpora.voices_view import write_voices_view as w
w(sys.argv[1], sys.argv[2], per_utterance=int(sys.argv[3]) if sys.argv[3] else None)" "$POINTS" "$VIEW" "${PER_UTTERANCE:-}"
grep -c . "$VIEW"/filesets/*.txt
