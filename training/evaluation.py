"""Evaluation of inversion models on a corpus split: Eq. 7 RMSE and Pearson per channel for
the model, the ANN and the linear-regression baseline on the same utterances and windows,
per speaker (RMSE / that speaker's mean per-channel std, mean r), and the paper's Fig. 6
plot (T1, T2, UL over 400 frames: measured vs predicted).

Models may read different features (LSFs, log-mel, MFCC): :class:`UtteranceSet` computes
each kind once for the same utterances, so every model is scored on the same frames.
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import numpy as np

from artic_sim.conventions import EMA_CHANNELS, N_EMA
from artic_sim.evaluation.metrics import channel_report
from artic_sim.inversion.predict import InversionModel, load_model
from artic_sim.io.atomic import atomic_file
from artic_sim.training.data import Utterance

NO_LI = [i for i, c in enumerate(EMA_CHANNELS) if not c.startswith("LI")]
"""UL, LL, T1, T2, T3 (x, y): the channels a real EMA corpus shares with the issue's test."""


class UtteranceSet:
    """The same utterances of a corpus with features of any kind, each kind loaded once.
    ``get(spec)`` -> list[Utterance]; ``base`` (LSF utterances) may be given up front.

    ``degrade`` (transform blocks of :mod:`artic_sim.training.augment`, e.g. a room: reverb,
    noise, microphone tilt): every utterance is scored on one degraded copy of its audio
    (drawn with ``degrade_seed``, the same for every model) instead of the clean one, a
    stand-in for recorded speech; the targets are unchanged."""

    def __init__(self, corpus, names: list[str], base: Optional[list[Utterance]] = None, cache_dir=None,
                 degrade: Optional[dict] = None, degrade_seed: int = 1):
        from artic_sim.speech.spectral import LSF_SPEC

        self.corpus, self.names, self.cache_dir = corpus, list(names), cache_dir
        self.degrade, self.degrade_seed = degrade, int(degrade_seed)
        self._by_spec = {} if base is None or degrade else {LSF_SPEC: base}

    def get(self, spec) -> list[Utterance]:
        from artic_sim.training.data import load_utterances

        if spec not in self._by_spec:
            if self.degrade:
                cfg = {**self.degrade, "copies": 1}
                utts = load_utterances(self.corpus, self.names, spec, cfg, self.degrade_seed, self.cache_dir,
                                       keep_clean=False)
            else:
                utts = load_utterances(self.corpus, self.names, spec, cache_dir=self.cache_dir)
            self._by_spec[spec] = utts
        return self._by_spec[spec]


def _utts_for(model: InversionModel, data) -> list[Utterance]:
    return data.get(model.feature_spec) if isinstance(data, UtteranceSet) else data


def predict_split(model: InversionModel, utts: list[Utterance], use_mlpg: Optional[bool]) -> np.ndarray:
    """Concatenated (M, 12) predictions (cm) over utterances, each predicted whole."""
    return np.concatenate([model.predict_ema_cm(u.features, use_mlpg=use_mlpg, source=u.name) for u in utts])


def _speaker_table(pred: np.ndarray, utts: list[Utterance]) -> dict:
    """speaker -> {utterances, mean_rmse_cm, rmse_over_std (over that speaker's mean
    per-channel std), mean_pearson, mean_pearson_no_li}."""
    starts = np.cumsum([0] + [len(u.ema_cm) for u in utts])
    groups: dict = {}
    for i, u in enumerate(utts):
        groups.setdefault(u.speaker, []).append(i)
    table = {}
    for spk, idx in sorted(groups.items()):
        p = np.concatenate([pred[starts[i]:starts[i + 1]] for i in idx])
        r = np.concatenate([utts[i].ema_cm for i in idx])
        rep = channel_report(p, r)
        sd = float(np.nanstd(r, axis=0).mean())
        rs = [v for j, v in enumerate(rep["pearson"].values()) if j in NO_LI and v is not None]
        table[spk] = {"utterances": len(idx), "frames": int(len(r)), "mean_rmse_cm": rep["mean_rmse_cm"],
                      "ema_std_cm": sd, "rmse_over_std": rep["mean_rmse_cm"] / sd, "mean_pearson": rep["mean_pearson"],
                      "mean_pearson_no_li": float(np.mean(rs)) if rs else None}
    return table


def model_report(model: InversionModel, utts) -> dict:
    """Per-channel RMSE/Pearson with the model's MLPG setting, plus the mean RMSE with and
    without MLPG (both reported, whichever the model uses), and the per-speaker table.
    ``utts``: a list of utterances with this model's features, or an :class:`UtteranceSet`."""
    utts = _utts_for(model, utts)
    ref = np.concatenate([u.ema_cm for u in utts])
    plain = predict_split(model, utts, False)
    rep = channel_report(plain, ref)
    out = {"kind": model.kind, "path": str(model.path), "mlpg_enabled": model.mlpg_enabled,
           "features": model.feature_spec.to_dict(), "without_mlpg": rep}
    smooth = None
    if model.mlpg_variance_cm2 is not None:
        smooth = predict_split(model, utts, True)
        out["with_mlpg"] = channel_report(smooth, ref)
    chosen = out["with_mlpg"] if model.mlpg_enabled else rep
    rs = [v for j, v in enumerate(chosen["pearson"].values()) if j in NO_LI and v is not None]
    out.update(rmse_cm=chosen["rmse_cm"], pearson=chosen["pearson"], mean_rmse_cm=chosen["mean_rmse_cm"],
               mean_pearson=chosen["mean_pearson"], mean_pearson_no_li=float(np.mean(rs)) if rs else None,
               per_speaker=_speaker_table(smooth if model.mlpg_enabled else plain, utts))
    return out


def ema_std_cm(utts: list[Utterance]) -> dict:
    """Per-channel standard deviation (cm) of the measured EMA and its mean over the 12."""
    sd = np.nanstd(np.concatenate([u.ema_cm for u in utts]), axis=0)
    return {"per_channel": dict(zip(EMA_CHANNELS, map(float, sd))), "mean": float(sd.mean())}


def evaluate(models: dict[str, InversionModel], utts) -> dict:
    """A JSON-ready report: one entry per named model, the test EMA's spread, and the
    model's mean RMSE as a fraction of the mean per-channel std. ``utts``: a list of
    utterances (every model reads their features) or an :class:`UtteranceSet`."""
    any_model = next(iter(models.values()))
    first = _utts_for(any_model, utts)
    report = {"utterances": len(first), "frames": int(sum(u.ema_cm.shape[0] for u in first)),
              "ema_std_cm": ema_std_cm(first), "speakers": sorted({u.speaker for u in first}), "models": {}}
    for name, m in models.items():
        r = model_report(m, utts)
        r["rmse_over_std"] = r["mean_rmse_cm"] / report["ema_std_cm"]["mean"]
        report["models"][name] = r
    return report


def plot_fig6(models: dict[str, InversionModel], utts, path, n_frames: int = 400) -> Path:
    """The paper's Fig. 6: T1, T2, UL (x and y) over n_frames of test speech, measured vs
    each model's prediction. Writes a PNG atomically."""

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    first = _utts_for(next(iter(models.values())), utts)
    chosen, total = [], 0
    for u in first:
        chosen.append(len(chosen))
        total += u.ema_cm.shape[0]
        if total >= n_frames:
            break
    ref = np.concatenate([first[i].ema_cm for i in chosen])[:n_frames]
    preds = {name: predict_split(m, [_utts_for(m, utts)[i] for i in chosen], None)[:n_frames]
             for name, m in models.items()}
    chosen = [first[i] for i in chosen]
    t_s = np.arange(ref.shape[0]) * 0.005
    fig, axes = plt.subplots(3, 2, figsize=(11, 7), sharex=True)
    styles = ["-", "--", ":", "-."]
    for row, coil in enumerate(("T1", "T2", "UL")):
        for col, axis in enumerate(("x", "y")):
            ax = axes[row, col]
            ch = EMA_CHANNELS.index(f"{coil}_{axis}")
            ax.plot(t_s, ref[:, ch], "k-", lw=1.6, label="measured")
            for i, (name, p) in enumerate(preds.items()):
                ax.plot(t_s, p[:, ch], styles[i % len(styles)], lw=1.1, label=name)
            ax.set_ylabel(f"{coil}_{axis} (cm)")
            if row == 2:
                ax.set_xlabel("time (s)")
    axes[0, 0].legend(fontsize=8, loc="best")
    fig.suptitle(f"Measured vs predicted trajectories ({ref.shape[0]} frames, {', '.join(u.name for u in chosen)})",
                 fontsize=9)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        with atomic_file(path, suffix=".png") as tmp:
            fig.savefig(tmp, dpi=110)
    finally:
        plt.close(fig)
    return path


def find_baseline(model_dir: Optional[Path], name: str) -> Optional[Path]:
    """A baseline folder bundled beside a model: MODEL/baselines/<name>/ when it exists."""
    from artic_sim.resources import default_model_dir

    root = Path(default_model_dir() if model_dir is None else model_dir)
    cand = root / "baselines" / name
    return cand if (cand / "config.json").is_file() else None


def evaluation_names(model: InversionModel, corpus, split: str, config: Optional[dict] = None,
                     where: Optional[dict] = None) -> list[str]:
    """The utterances of ``split``: by the speakers and exclusions of ``config`` (default: the
    model's own training config when the corpus has any of its speakers, else the corpus's
    own file lists), then only those whose corpus metadata matches every ``where`` item
    (e.g. {"generator": "sentence"})."""
    from artic_sim.training.data import split_names

    cfg = config
    if cfg is None:  # the model's own speaker splits, where this corpus has those speakers
        cfg = model.config.get("training", {}).get("config", {})
        pooled = [u for s in ("train", "validation", "test") for u in corpus.utterances(s)]
        spk = {str(corpus.speaker(u)) for u in pooled}
        if not spk & {str(x) for v in (cfg.get("speakers") or {}).values() for x in v}:
            cfg = {}
    names = split_names(corpus, cfg.get("speakers"), cfg.get("exclude"))[split]
    if where:
        meta = getattr(corpus, "metadata", lambda u: {})
        names = [u for u in names if all(str(meta(u).get(k)) == str(v) for k, v in where.items())]
    return names


def run_evaluation(model_dir, corpus_dir, split: str, out_json, plot_png, ann_dir=None, linear_dir=None,
                   log=None, allow_partial: bool = False, config: Optional[dict] = None,
                   where: Optional[dict] = None, extra_models: Optional[dict] = None,
                   skip_linear: bool = False, degrade: Optional[dict] = None) -> dict:
    """The ``artic evaluate`` work: load the model and its baselines (the linear one is fitted
    on the train split on the model's windows and features when none is given), evaluate on
    the split (chosen by speaker as the model's training config, or ``config``, says;
    ``where`` filters by metadata), write the report JSON and the Fig. 6 PNG (both
    atomically). ``extra_models``: more named model folders scored on the same frames;
    ``degrade``: score on degraded audio (:class:`UtteranceSet`)."""
    import tempfile

    from artic_sim.inversion.predict import write_json_atomic
    from artic_sim.training.data import check_shapes, open_training_corpus
    from artic_sim.training.train import corpus_info, merge_config, prepare, train_on

    model = load_model(model_dir)
    models = {"model": model}
    for name, path in (extra_models or {}).items():
        models[name] = load_model(path)
    ann_path = Path(ann_dir) if ann_dir else find_baseline(model.path, "ann")
    if ann_path is not None:
        models["ann"] = load_model(ann_path)
    lin_path = Path(linear_dir) if linear_dir else find_baseline(model.path, "linear")
    corpus = open_training_corpus(corpus_dir, allow_partial)
    names = evaluation_names(model, corpus, split, config, where)
    if not names:
        from artic_sim.errors import DataError

        raise DataError(f"split {split!r} has no utterances (speakers / filter {where or {}})", corpus_dir)
    data = UtteranceSet(corpus, names, degrade=degrade)
    for m in models.values():
        check_shapes(data.get(m.feature_spec), m.feature_spec.width)
    if lin_path is not None:
        models["linear"] = load_model(lin_path)
    elif not skip_linear:
        window = model.window_frames if model.window_frames > 1 else 22
        base = config if config is not None else model.config.get("training", {}).get("config", {})
        cfg = merge_config({"kind": "linear", "window_frames": window, "seed": int(model.config.get("seed", 0)),
                            "features": model.config.get("features"), "speakers": base.get("speakers"),
                            "exclude": base.get("exclude"), "max_train_utterances": base.get("max_train_utterances")})
        train_utts, valid_utts = prepare(cfg, corpus_dir, allow_partial=allow_partial)
        with tempfile.TemporaryDirectory() as tmp:
            train_on(cfg, train_utts, valid_utts, Path(tmp) / "linear", corpus_info(Path(corpus_dir)), "cpu", log=log)
            models["linear"] = load_model(Path(tmp) / "linear")
            models["linear"].path = None
    report = evaluate(models, data)
    report.update(split=split, corpus=str(corpus_dir), where=where or {}, degrade=degrade or {})
    if "ann" in models and "linear" in models:
        report["dnn_below_ann"] = report["models"]["model"]["mean_rmse_cm"] < report["models"]["ann"]["mean_rmse_cm"]
        report["ann_below_linear"] = report["models"]["ann"]["mean_rmse_cm"] < report["models"]["linear"]["mean_rmse_cm"]
    plot_fig6(models, data, plot_png)
    report["plot"] = str(plot_png)
    write_json_atomic(out_json, report)
    return report


def comparison_markdown(reports: dict) -> str:
    """One row per named ``artic evaluate`` report (its "model" entry): features, network,
    augmentation, pooled RMSE / std and mean r, and the mean over speakers of the per-speaker
    RMSE / std and r."""
    head = ("| experiment | features | network | augmented | RMSE (cm) | RMSE / std | mean r | "
            "per-speaker RMSE / std (mean) | per-speaker r (mean) |\n|---|---|---|---|---|---|---|---|---|\n")
    rows = []
    for name, rep in reports.items():
        m = rep["models"]["model"]
        per = list(m["per_speaker"].values())
        f = m["features"]
        feat = f["kind"] + (" + utt. norm" if f.get("utterance_norm") else "")
        rows.append(f"| {name} | {feat} | {m['kind']} | {'yes' if rep.get('augmented') else 'no'} | "
                    f"{m['mean_rmse_cm']:.4f} | {m['rmse_over_std']:.3f} | {m['mean_pearson']:.3f} | "
                    f"{np.mean([v['rmse_over_std'] for v in per]):.3f} | {np.mean([v['mean_pearson'] for v in per]):.3f} |")
    return head + "\n".join(rows) + "\n"


def main(argv=None) -> int:
    """``python -m artic_sim.training.evaluation compare --out TABLE.md NAME=REPORT.json ...``"""
    import argparse
    import json

    ap = argparse.ArgumentParser(prog="python3 -m artic_sim.training.evaluation")
    ap.add_argument("command", choices=["compare"])
    ap.add_argument("--out", required=True)
    ap.add_argument("reports", nargs="+", metavar="NAME=REPORT.json")
    a = ap.parse_args(argv)
    reports = {}
    for item in a.reports:
        name, path = item.split("=", 1)
        rep = json.loads(Path(path).read_text())
        cfg = json.loads((Path(rep["models"]["model"]["path"]) / "config.json").read_text())
        rep["augmented"] = bool((cfg["training"]["config"].get("augment") or {}).get("copies"))
        reports[name] = rep
    text = comparison_markdown(reports)
    with atomic_file(Path(a.out), suffix=".md") as tmp:
        Path(tmp).write_text(text)
    print(text)
    return 0



__all__ = ["evaluate", "model_report", "plot_fig6", "find_baseline", "predict_split", "load_model", "N_EMA"]


if __name__ == "__main__":
    import sys

    sys.exit(main())
