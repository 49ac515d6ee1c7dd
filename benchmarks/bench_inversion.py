"""Inference speed of the inversion models as a multiple of real time (200 frames = 1 s).

Times ``InversionModel.predict_ema_cm`` on random features of each model's width (extraction
excluded) for the bundled default model and its bundled alternatives, with and without
MLPG (inference runs the numpy forward pass, ``artic_sim.inversion.numpy_networks``); the baseline in
the same run is the torch forward of the same network on the same inputs, at ``--threads``
threads (the ratio: torch forward time / whole numpy prediction time, normalisation,
windowing and de-normalisation included).

    python3 benchmarks/bench_inversion.py [--seconds 30] [--threads 2] [--network DIR ...]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import torch

from artic_sim.conventions import FRAME_RATE_HZ
from artic_sim.inversion.predict import load_model
from artic_sim.resources import default_model_dir
from artic_sim.inversion.numpy_networks import is_sequence
from artic_sim.training.networks import torch_network


def _best_of(fn, repeats: int = 3) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=30.0, help="seconds of speech per timing")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--network", nargs="*", default=None, help="model folders (default: bundled ones)")
    a = ap.parse_args()
    torch.set_num_threads(a.threads)
    if a.network:
        dirs = [Path(m) for m in a.network]
    else:
        root = default_model_dir()
        dirs = [root] + sorted(p.parent for p in root.glob("*/*/config.json"))
    rng = np.random.default_rng(0)
    n = int(a.seconds * FRAME_RATE_HZ)
    print(f"{a.seconds:.0f} s of speech ({n} frames), {a.threads} threads")
    for d in dirs:
        m = load_model(d)
        base = np.asarray(m.input_norm.mean, np.float32)
        feats = (base + 0.1 * rng.normal(size=(n, m.feature_spec.width))).astype(np.float32)
        t_plain = _best_of(lambda: m.predict_ema_cm(feats, use_mlpg=False))
        x = torch.from_numpy(m.network_inputs(feats))
        tn = torch_network(m)
        with torch.no_grad():
            net_fn = (lambda: tn(x[None])) if is_sequence(m.config["architecture"]) else (lambda: tn(x))
            t_net = _best_of(net_fn)
        line = (f"{m.kind:>10} {str(d.relative_to(d.parents[2]) if len(d.parents) > 2 else d):<40} "
                f"{a.seconds / t_plain:8.0f}x real time without MLPG")
        if m.mlpg_variance_cm2 is not None:
            t_mlpg = _best_of(lambda: m.predict_ema_cm(feats, use_mlpg=True))
            line += f", {a.seconds / t_mlpg:6.0f}x with MLPG"
        line += (f"; torch forward alone (baseline) {a.seconds / t_net:8.0f}x "
                 f"(ratio torch forward / numpy prediction {t_net / t_plain:.2f})")
        print(line)


if __name__ == "__main__":
    main()
