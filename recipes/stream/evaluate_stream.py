"""Stream accuracy on held-out speakers: the causal model run live (artic_sim.stream, 10 ms
blocks, no physics) against the offline shipped default and the measured EMA.

For every utterance of the given speakers: the streamed EMA (T, 12) cm; the offline default's
(its own MLPG setting, as sim-animate uses it); the offline causal model's (to check that the
stream reproduces it); the corpus EMA (the frame the networks are trained in). Reports Pearson
r per channel of stream vs offline default (pooled over the utterances' frames, and the mean
of per-utterance values), RMSE against the measured EMA (Eq. 7, cm) of the stream and of the
offline default, and the stream's per-block compute time.

    python recipes/stream/evaluate_stream.py --model exp/stream/tcn_causal \
        --corpus corpora/multi2 --speakers f12,f50,m60 --out recipes/stream/validation.json
    python recipes/stream/evaluate_stream.py --model artic_sim/assets/stream_model \
        --real ../shared/real_ema --out exp/stream_real.json

With ``--real`` the utterances are real recordings and "measured" is their EMA; the r of stream
against offline is then the agreement the stream keeps on real speech. A corpus with a voice
column (recipes/voices) also gets that r per voice.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np


class RealFolder:
    """Real recordings (a folder ``artic_sim.corpora.readers.open_corpus`` reads: the real check
    set's .npz layout, MOCHA, Haskins, ...) with the accessors this script uses; each
    recording's audio is written once as a wav in a temporary folder, for the stream to read."""

    def __init__(self, root):
        import tempfile

        from artic_sim.corpora.readers import open_corpus as open_recordings

        self.recordings = open_recordings(root)
        self.tmp = Path(tempfile.mkdtemp())
        self._last = None  # (id, Recording): each utterance's accessors come one after another

    def _load(self, u):
        if self._last is None or self._last[0] != u:
            self._last = (u, self.recordings.load(u))
        return self._last[1]

    def utterances(self, split):
        return self.recordings.ids() if split == "test" else []

    def speaker(self, u):
        return "real"

    def metadata(self, u):
        return {"voice": "real:" + (self._load(u).source or u.split("/")[0])}

    def wav_path(self, u):
        from artic_sim.io.audio import write_wav

        w = self.tmp / (u.replace("/", "__") + ".wav")
        if not w.is_file():
            rec = self._load(u)
            write_wav(w, rec.samples, rec.rate_hz)
        return w

    def ema_cm(self, u):
        return self._load(u).ema_cm.astype(np.float64)


def main(argv=None) -> int:
    from artic_sim.conventions import EMA_CHANNELS
    from artic_sim.corpora.corpus import open_corpus
    from artic_sim.evaluation.metrics import pearson, rmse_per_channel
    from artic_sim.inversion.predict import load_model
    from artic_sim.io.atomic import write_json
    from artic_sim.speech.spectral import features_from_file
    from artic_sim.stream.run import file_blocks, run_stream
    from artic_sim.stream.session import StreamSession, algorithmic_latency_ms
    from artic_sim.stream.timing import Durations

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", required=True)
    ap.add_argument("--reference", default=None, help="offline model folder (default: the bundled default)")
    ap.add_argument("--corpus", default=None)
    ap.add_argument("--speakers", default=None)
    ap.add_argument("--real", default=None, help="instead of --corpus/--speakers: a folder of real recordings "
                    "(<source>/<utt>.npz with wav and ema, as ../shared/real_ema)")
    ap.add_argument("--block-ms", type=float, default=10.0)
    ap.add_argument("--limit", type=int, default=None, help="at most this many utterances (spread)")
    ap.add_argument("--out", required=True)
    a = ap.parse_args(argv)

    if (a.real is None) == (a.corpus is None or a.speakers is None):
        ap.error("give --corpus and --speakers, or --real")
    corpus = open_corpus(a.corpus) if a.real is None else RealFolder(a.real)
    speakers = a.speakers.split(",") if a.real is None else ["real"]
    names = [u for s in ("train", "validation", "test") for u in corpus.utterances(s) if corpus.speaker(u) in speakers]
    if a.limit and len(names) > a.limit:
        names = [names[i] for i in np.linspace(0, len(names) - 1, a.limit).round().astype(int)]
    model, ref_model = load_model(a.model), load_model(a.reference)
    n_block = int(round(16 * a.block_ms))
    streamed, offline, causal, measured, rs, voices = [], [], [], [], [], []
    times, cpu = Durations(), Durations()
    for i, u in enumerate(names):
        wav = corpus.wav_path(u)
        session = StreamSession(model)
        blocks, n = file_blocks(wav, n_block)
        parts = []
        run_stream(session, blocks, lambda frames: parts.append(frames["ema_cm"]), n)
        s = np.concatenate(parts)
        o = ref_model.predict_wav_cm(wav)
        c = model.predict_ema_cm(features_from_file(wav, model.feature_spec), use_mlpg=False)
        m = corpus.ema_cm(u)
        t = min(len(s), len(o), len(m))
        streamed.append(s[:t]); offline.append(o[:t]); causal.append(c[:t]); measured.append(m[:t])
        times.merge(session.times.total)
        cpu.merge(session.times.cpu)
        rs.append(pearson(s[:t], o[:t]))
        voices.append(corpus.metadata(u).get("voice", "vocaltractlab"))
        print(f"{i + 1}/{len(names)} {u} ({corpus.speaker(u)}): r {np.nanmean(rs[-1]):.3f}", file=sys.stderr)
    S, O, C, M = (np.concatenate(x).astype(np.float64) for x in (streamed, offline, causal, measured))
    r_pooled = pearson(S, O)
    out = {
        "model": str(model.path), "reference": str(ref_model.path), "corpus": str(a.corpus), "speakers": speakers,
        "utterances": len(names), "frames": int(len(S)), "block_ms": a.block_ms,
        "lookahead_frames": int(model.config["architecture"]["lookahead_frames"]),
        "algorithmic_latency_ms": algorithmic_latency_ms(int(model.config["architecture"]["lookahead_frames"]), a.block_ms),
        "stream_vs_offline_causal_max_abs_cm": float(np.max(np.abs(S - C))),
        "r_stream_vs_reference": {
            "mean_pooled": float(np.nanmean(r_pooled)),
            "mean_per_utterance": float(np.nanmean([np.nanmean(r) for r in rs])),
            "per_channel_pooled": dict(zip(EMA_CHANNELS, map(float, r_pooled))),
            "mean_per_utterance_by_voice": {v: float(np.nanmean([np.nanmean(r) for r, w in zip(rs, voices) if w == v]))
                                            for v in sorted(set(voices))},
        },
        "rmse_vs_measured_cm": {
            "stream": float(np.mean(rmse_per_channel(S, M))),
            "reference_offline": float(np.mean(rmse_per_channel(O, M))),
            "stream_per_channel": dict(zip(EMA_CHANNELS, map(float, rmse_per_channel(S, M)))),
        },
        "r_vs_measured_mean_pooled": {"stream": float(np.nanmean(pearson(S, M))),
                                      "reference_offline": float(np.nanmean(pearson(O, M)))},
        "compute_per_block_ms": {"blocks": times.n, **times.summary_ms(),
                                 **{f"cpu_{k}": v for k, v in cpu.summary_ms().items()}},
        "command": "python " + " ".join([sys.argv[0]] + list(argv if argv is not None else sys.argv[1:])),
    }
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    write_json(a.out, out)
    print(json.dumps({k: out[k] for k in ("r_stream_vs_reference", "rmse_vs_measured_cm", "compute_per_block_ms")},
                     indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
