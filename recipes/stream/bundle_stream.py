"""Bundle a trained causal model as the stream model: its config and float32 weights, and
the fixed calibration a live run needs (it cannot estimate one from the whole utterance):
``estimate_calibration`` of the measured EMA of the model's training speakers (the frame the
network predicts in), every utterance stacked.

    python recipes/stream/bundle_stream.py --model exp/stream/tcn_causal --corpus corpora/multi2 \
        --out artic_sim/assets/stream_model

MODEL_CARD.md is written by hand beside it (figures from evaluate_stream.py).
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path

import numpy as np


def main(argv=None) -> int:
    from artic_sim.articulator.calibrate import estimate_calibration
    from artic_sim.articulator.model import ArticulatorModel
    from artic_sim.training.data import open_training_corpus
    from artic_sim.inversion.predict import load_model

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", required=True)
    ap.add_argument("--corpus", required=True)
    ap.add_argument("--out", required=True)
    a = ap.parse_args(argv)
    src, out = Path(a.model), Path(a.out)
    load_model(src)  # a readable model folder
    cfg = json.loads((src / "config.json").read_text())
    names = cfg["corpus"]["utterances_used"]["train"]
    corpus = open_training_corpus(a.corpus, allow_partial=True)  # the corpus it was trained on
    ema = np.concatenate([corpus.ema_cm(u) for u in names])
    cal = estimate_calibration(ema, ArticulatorModel.load(), speaker="stream model training speakers")
    out.mkdir(parents=True, exist_ok=True)
    shutil.copy2(src / "config.json", out / "config.json")
    shutil.copy2(src / "model.safetensors", out / "model.safetensors")
    cal.save(out / "calibration.json")
    print(f"{out}: {len(names)} training utterances' EMA ({len(ema)} frames) calibrated; "
          f"{(out / 'model.safetensors').stat().st_size / 1e6:.1f} MB weights")
    return 0


if __name__ == "__main__":
    sys.exit(main())
