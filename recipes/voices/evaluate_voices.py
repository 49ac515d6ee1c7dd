"""Inversion r per voice on a voices view (artic_sim.corpora.voices_view): for each model, the
mean over utterances of per-channel Pearson r against the corpus EMA, separately for the
VocalTractLab audio and for each diphone voice, on one split. The held-out voices' validation
figure is the one a choice may use; the test split's is reported only.

    python recipes/voices/evaluate_voices.py --corpus corpora/lab1_voices --split validation \
        --model new=exp/voices/final --model default=artic_sim/assets/default_model --out exp/voices/val.json
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np


def per_voice_r(model, corpus, names: list[str]) -> dict:
    """{voice: (mean r, per-channel mean r)} over the named utterances."""
    from artic_sim.conventions import EMA_CHANNELS
    from artic_sim.corpora.corpus import aligned_utterance
    from artic_sim.evaluation.metrics import pearson

    by_voice: dict = {}
    for u in names:
        feats, ema = aligned_utterance(corpus, u)
        pred = model.predict_ema_cm(feats)
        n = min(len(pred), len(ema))
        by_voice.setdefault(corpus.metadata(u).get("voice", "vocaltractlab"), []).append(pearson(pred[:n], ema[:n]))
    return {v: {"utterances": len(rs), "mean_r": round(float(np.nanmean(rs)), 4),
                "per_channel": dict(zip(EMA_CHANNELS, np.round(np.nanmean(rs, axis=0), 4).tolist()))}
            for v, rs in sorted(by_voice.items())}


def main(argv=None) -> int:
    from artic_sim.corpora.corpus import open_corpus
    from artic_sim.inversion.predict import load_model
    from artic_sim.io.atomic import write_json

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--corpus", required=True)
    ap.add_argument("--split", default="validation")
    ap.add_argument("--model", action="append", required=True, help="NAME=MODEL_DIR (repeatable)")
    ap.add_argument("--out", required=True)
    args = ap.parse_args(argv)
    corpus = open_corpus(args.corpus)
    names = corpus.utterances(args.split)
    out = {"corpus": args.corpus, "split": args.split, "models": {}}
    for spec in args.model:
        label, _, path = spec.partition("=")
        out["models"][label] = {"model": path, "voices": per_voice_r(load_model(path), corpus, names)}
        print(label, " ".join(f"{v} {d['mean_r']:.3f}" for v, d in out["models"][label]["voices"].items()), flush=True)
    write_json(args.out, out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
