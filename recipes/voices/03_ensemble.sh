#!/usr/bin/env bash
# Stage 3: the fine-tuned members averaged into one model folder (MLPG chosen on the validation split).
set -euo pipefail
cd "$(dirname "$0")/../.."
VIEW=${VIEW:-corpora/lab1_voices}
EXP=${EXP:-exp/voices}
artic ensemble --member "$EXP/ft_0" --member "$EXP/ft_1" --corpus "$VIEW" --out "$EXP/final" --force
