"""Shared pytest set-up: headless GL, one thread per worker, deterministic seeds."""

import json
import os

os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

# torch's optimisers import torch._dynamo on first use, and that imports triton, whose
# bundled LLVM crashed a worker (segfault while loading it) that had already loaded Mesa's
# LLVM for EGL rendering in an earlier test. Loading torch._dynamo first, in every worker,
# gives the one load order that works (the order sim-animate itself has: inversion before
# rendering).
try:  # noqa: SIM105
    import torch._dynamo  # noqa: E402,F401
except ImportError:  # torch missing: the tests that need it fail on their own
    pass


@pytest.fixture
def rng():
    """A fresh seeded generator per test."""
    return np.random.default_rng(1234)


def _write_tiny_multi_corpus(root):
    """Three utterances (train, validation, test) in the multi-speaker layout, with raw records."""
    from artic_sim.corpora.vtl_corpus import write_ema
    from artic_sim.io.audio import write_wav

    for d in ("vtl", "wav", "ema", "ema_raw", "filesets", "speakers"):
        (root / d).mkdir(parents=True)
    rows = [("vtl00000", "jd3", "train"), ("vtl00001", "f12", "validation"), ("vtl00002", "m30", "test")]
    rng = np.random.default_rng(0)
    for i, (utt, spk, split) in enumerate(rows):
        phones, durs = ["", "m", "a:", "n", ""], [0.1, 0.08, 0.2, 0.07, 0.1]
        n = int(round(sum(durs) * 200))
        np.savez(root / "vtl" / f"{utt}.npz", phones=np.array(phones), durations_s=np.array(durs),
                 coils_cm=rng.normal(size=(n, 6, 3)), seed=np.int64(1), index=np.int64(i),
                 compute_s=np.float64(1.0), duration_s=np.float64(sum(durs)), speaker=np.array(spk))
        write_wav(root / "wav" / f"{utt}.wav", 0.1 * rng.standard_normal(int(sum(durs) * 16000)), 16000)
        t = np.arange(n)[:, None] / 200.0
        ema = (rng.normal(size=12) + 0.2 * np.sin(2 * np.pi * 3 * t + rng.uniform(0, 6, 12))).astype(np.float32)
        write_ema(root / "ema" / f"{utt}.ema", None, ema_cm=ema)
        write_ema(root / "ema_raw" / f"{utt}.ema", None, ema_cm=ema)
    (root / "utterances.tsv").write_text("utt\tspeaker\tsplit\tgenerator\trate\tduration_s\n" + "".join(
        f"{u}\t{s}\t{p}\trandom\t1.0000\t0.550\n" for u, s, p in rows))
    for split, name in (("train", "trainfiles"), ("validation", "validationfiles"), ("test", "testfiles")):
        (root / "filesets" / f"{name}.txt").write_text("".join(u + "\n" for u, _, p in rows if p == split))
    (root / "speakers.tsv").write_text("speaker\n")
    (root / "speakers.json").write_text("{}\n")
    (root / "corpus.json").write_text(json.dumps({"multi": {"speakers": ["jd3", "f12", "m30"]}}) + "\n")
    return root


@pytest.fixture
def tiny_multi_corpus():
    """A function writing a three-utterance multi-speaker VocalTractLab-layout corpus (smooth
    made-up EMA, noise audio, raw records with phones and durations) at a path; returns it."""
    return _write_tiny_multi_corpus
