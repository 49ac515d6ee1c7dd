"""Speaker adaptation of an inversion model from a few minutes of a new speaker's audio + EMA
(``artic adapt``).

Two methods, alone or together (``method``: affine, finetune, both):

- **affine**: an output affine map (``artic_sim.inversion.affine``), ridge-regularised towards
  the identity, fitted on the model's predictions against the measured EMA. Its form
  (bias only, per channel, full 12 x 12) and its ridge are chosen by cross-validation over
  the adaptation utterances (folds of whole utterances), so one minute picks a cautious map
  and five minutes may afford a full one. Stored in the model folder's config; numpy
  inference applies it.
- **finetune**: a short back-propagation run from the model's own weights
  (``artic_sim.training.train.finetune``: Adam, small learning rate, early stopping on the
  adaptation utterances held out for validation), keeping the model's normalisation.
  With ``both`` the affine map is fitted afterwards on the fine-tuned predictions.

The adaptation data are the first ``minutes`` of the speaker's utterances in id order
(:func:`take_minutes`), so 1, 2 and 5 minutes are nested and the curve is deterministic.
"""

from __future__ import annotations

import copy
import json
import shutil
import tempfile
import time
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from artic_sim.conventions import N_EMA
from artic_sim.errors import DataError
from artic_sim.inversion.affine import CONFIG_KEY, MODES, apply_affine, fit_affine

RIDGES = (0.01, 0.1, 1.0, 10.0)
METHODS = ("affine", "finetune", "both")
FINETUNE = {"epochs": 20, "learning_rate": 3e-4, "patience": 4, "max_seconds": 300.0, "lr_decay": 1.0}


def take_minutes(recordings: Sequence, minutes: Optional[float]) -> tuple[list, list]:
    """(the first recordings, in order, until ``minutes`` of audio are reached; the rest).
    None takes all of them."""
    if minutes is None:
        return list(recordings), []
    chosen, total = [], 0.0
    for i, rec in enumerate(recordings):
        if total >= minutes * 60.0:
            return chosen, list(recordings[i:])
        chosen.append(rec)
        total += rec.duration_s
    return chosen, []


def model_features(model, rec) -> np.ndarray:
    """The acoustic features ``model`` reads (its ``feature_spec``; LSF when it has none) of a
    Recording, computed once per kind and kept on the recording."""
    spec = getattr(model, "feature_spec", None)
    if spec is None or spec.kind == "lsf":
        return rec.acoustic_features()
    from artic_sim.speech.spectral import compute_features

    cache = rec.__dict__.setdefault("_features_by_spec", {})
    key = (spec.kind, spec.n_bands, spec.n_ceps)
    if key not in cache:
        cache[key] = compute_features(rec.samples, rec.rate_hz, spec, source=rec.id)
    return cache[key]


def without_affine(model):
    """``model`` with any output affine map switched off (predictions of the network itself)."""
    if getattr(model, "output_affine", None) is not None:
        model.output_affine = None
    return model


def predict_pairs(model, recordings: Sequence, affine: Optional[dict] = None) -> list[tuple[np.ndarray, np.ndarray]]:
    """[(prediction (T, 12) cm, measured (T, 12) cm)] per recording, truncated to the common
    length; ``affine`` applied to the predictions when given."""
    out = []
    for rec in recordings:
        pred = apply_affine(model.predict_ema_cm(model_features(model, rec), source=rec.id), affine)
        n = min(len(pred), len(rec.ema_cm))
        out.append((np.asarray(pred[:n], dtype=np.float64), np.asarray(rec.ema_cm[:n], dtype=np.float64)))
    return out


def score(pairs: Sequence[tuple[np.ndarray, np.ndarray]]) -> dict:
    """Mean per-channel RMSE (cm), mean Pearson r, and RMSE / mean per-channel std of the
    measured EMA (``artic_sim.evaluation.metrics.channel_report``; NaN frames skipped)."""
    from artic_sim.evaluation.metrics import channel_report

    pred = np.concatenate([p for p, _ in pairs])
    meas = np.concatenate([m for _, m in pairs])
    rep = channel_report(pred, meas)
    sd = float(np.mean(np.nanstd(meas, axis=0)))
    return {"mean_rmse_cm": rep["mean_rmse_cm"], "mean_pearson": rep["mean_pearson"],
            "rmse_over_std": rep["mean_rmse_cm"] / sd, "ema_std_cm": sd, "frames": int(len(meas)),
            "pearson": rep["pearson"], "rmse_cm": rep["rmse_cm"]}


def _cv_rmse(pairs, mode: str, ridge: float, folds: int) -> float:
    """Pooled held-out mean per-channel RMSE of a (mode, ridge) map, folds of utterances."""
    errs = []
    for k in range(folds):
        fit = [pairs[i] for i in range(len(pairs)) if i % folds != k]
        held = [pairs[i] for i in range(len(pairs)) if i % folds == k]
        aff = None if mode == "none" else fit_affine(np.concatenate([p for p, _ in fit]),
                                                     np.concatenate([m for _, m in fit]), mode, ridge)
        errs += [(apply_affine(p, aff) - m) for p, m in held]
    e = np.concatenate(errs)
    return float(np.mean(np.sqrt(np.nanmean(e ** 2, axis=0))))


def choose_affine(pairs: Sequence[tuple[np.ndarray, np.ndarray]], modes: Sequence[str] = MODES,
                  ridges: Sequence[float] = RIDGES, folds: int = 5) -> tuple[Optional[dict], list]:
    """The map (or None: no map) with the lowest cross-validated RMSE, refitted on all pairs;
    and the table of candidates [(mode, ridge, cv RMSE cm)]. Fewer than 2 utterances: a
    per-channel map with ridge 1 (nothing to cross-validate on)."""
    pairs = list(pairs)
    p_all = np.concatenate([p for p, _ in pairs])
    m_all = np.concatenate([m for _, m in pairs])
    if len(pairs) < 2:
        return fit_affine(p_all, m_all, "diagonal", 1.0), []
    folds = min(folds, len(pairs))
    cands = [("none", 0.0)] + [(m, r) for m in modes for r in ((0.0,) if m == "bias" else ridges)]
    table = [(m, r, _cv_rmse(pairs, m, r, folds)) for m, r in cands]
    mode, ridge, _ = min(table, key=lambda row: row[2])
    return (None if mode == "none" else fit_affine(p_all, m_all, mode, ridge)), table


def finetune_model(model, train_recs: Sequence, valid_recs: Sequence, out_dir: Path, *, seed: int = 0,
                   settings: Optional[dict] = None, log=None) -> dict:
    """Fine-tune ``model`` (an ``InversionModel``) on recordings; write the new weights and a
    config (the model's, with ``adaptation.finetune`` history) to ``out_dir``. Returns the
    config. The model's input and output normalisation are kept (the network's inputs mean
    the same as before)."""
    import torch

    from artic_sim.training import networks
    from artic_sim.training.data import Utterance, frame_set
    from artic_sim.training.train import Checkpoint, finetune, merge_config

    def utts(recs):
        out = []
        for r in recs:
            f = model_features(model, r)
            n = min(len(f), len(r.ema_cm))
            out.append(Utterance(r.id, np.asarray(f[:n], np.float32), np.asarray(r.ema_cm[:n], np.float32)))
        return out

    if not train_recs or not valid_recs:
        raise DataError("fine-tuning needs at least two adaptation utterances (one held out for validation)")
    from artic_sim.inversion.numpy_networks import base_kind

    # an ensemble fine-tunes as one network of its members' kind (the same batches)
    cfg = merge_config({"kind": base_kind(model.config["architecture"]), "seed": int(seed)})
    cfg["finetune"].update(FINETUNE, optimizer="adam", **(settings or {}))
    w = model.window_frames
    spec = getattr(model, "feature_spec", None)
    extra = {} if spec is None else {"spec": spec}  # the per-utterance normalisation the model reads
    train_fs = frame_set(utts(train_recs), model.input_norm, model.output_norm, w, **extra)
    valid_fs = frame_set(utts(valid_recs), model.input_norm, model.output_norm, w, **extra)
    torch.manual_seed(int(seed))
    net = networks.torch_network(model)
    with tempfile.TemporaryDirectory() as tmp:
        result = finetune(cfg, net, train_fs, valid_fs, model.output_norm, torch.device("cpu"), Checkpoint(Path(tmp)), log)
    config = copy.deepcopy(model.config)
    config.setdefault("adaptation", {})["finetune"] = {
        "settings": {k: cfg["finetune"][k] for k in ("epochs", "learning_rate", "patience", "max_seconds",
                                                       "batch_size", "optimizer")},
        "best_epoch": result["best_epoch"], "best_validation_rmse_cm": result["best_validation_rmse_cm"],
        "train_utterances": len(train_recs), "validation_utterances": len(valid_recs)}
    config.pop(CONFIG_KEY, None)
    networks.save_model(out_dir, net, config)
    return config


def _copy_model(src: Path, dst: Path) -> None:
    dst.mkdir(parents=True, exist_ok=True)
    for name in ("model.safetensors", "config.json"):
        shutil.copy2(src / name, dst / name)


def adapt_model(network_dir: Optional[Path], recordings: Sequence, out_dir: Path, *, method: str = "affine",
                speaker: str = "", seed: int = 0, finetune_settings: Optional[dict] = None, log=None) -> dict:
    """Adapt the model in ``network_dir`` (None: the bundled one) to ``recordings`` of one
    speaker and write the adapted model folder ``out_dir`` (written in a temporary folder
    beside it and moved into place). Returns the adapted config."""
    from artic_sim.inversion.predict import CONFIG_NAME, load_model, write_json_atomic
    from artic_sim.io.atomic import atomic_dir

    if method not in METHODS:
        raise DataError(f"unknown adaptation method {method!r} (one of {', '.join(METHODS)})")
    recordings = list(recordings)
    if not recordings:
        raise DataError("no adaptation utterances")
    base = load_model(network_dir)
    t0 = time.time()
    with atomic_dir(out_dir) as tmp:
        tmp = Path(tmp)
        if method in ("finetune", "both"):
            n_valid = max(1, len(recordings) // 5)
            finetune_model(base, recordings[:-n_valid], recordings[-n_valid:], tmp, seed=seed,
                           settings=finetune_settings, log=log)
        else:
            _copy_model(Path(base.path), tmp)
        model = without_affine(load_model(tmp))
        config = json.loads((tmp / CONFIG_NAME).read_text())
        record = config.setdefault("adaptation", {})
        record.update(base_model=str(base.path), method=method, speaker=speaker,
                      minutes=sum(r.duration_s for r in recordings) / 60.0,
                      utterances=[r.id for r in recordings])
        config.pop(CONFIG_KEY, None)
        if method in ("affine", "both"):
            affine, table = choose_affine(predict_pairs(model, recordings))
            record["affine_selection"] = [{"mode": m, "ridge": r, "cv_rmse_cm": e} for m, r, e in table]
            if affine is not None:
                affine["fitted_on"] = {"speaker": speaker, "minutes": record["minutes"],
                                       "utterances": len(recordings)}
                config[CONFIG_KEY] = affine
        record["seconds"] = time.time() - t0
        write_json_atomic(tmp / CONFIG_NAME, config)
    return config


def adapted_predictions(model_dir: Path, recordings: Sequence) -> list:
    """Prediction pairs of an adapted model folder, its output affine map applied (what
    inference gives once ``predict.load_model`` applies ``output_affine``)."""
    from artic_sim.inversion.predict import load_model

    model = load_model(model_dir)
    if hasattr(model, "output_affine"):  # predict_ema_cm applies the config's map itself
        return predict_pairs(model, recordings)
    return predict_pairs(model, recordings, model.config.get(CONFIG_KEY))


def adaptation_curve(network_dir: Optional[Path], recordings: Sequence, minutes: Sequence[float],
                     test_minutes: float, work_dir: Path, methods: Sequence[str] = ("affine",),
                     speaker: str = "", seed: int = 0, log=None) -> dict:
    """RMSE / std and mean r on a fixed test set (the speaker's last ``test_minutes``) of the
    base model and of each method adapted on the first m minutes of the rest, m in
    ``minutes``. Adapted models are written under ``work_dir``. JSON-ready."""
    from artic_sim.inversion.predict import load_model

    recordings = list(recordings)
    test, total = [], 0.0
    while recordings and total < test_minutes * 60.0:
        test.insert(0, recordings.pop())
        total += test[0].duration_s
    if not recordings:
        raise DataError(f"not enough speech: {test_minutes} test minutes leave nothing to adapt on")
    base = load_model(network_dir)  # scored as it is (its own map, if any, applied)
    rows = [{"method": "none", "minutes": 0.0, **score(predict_pairs(base, test))}]
    available = sum(r.duration_s for r in recordings) / 60.0
    for m in minutes:
        if m > available + 1e-9:
            if log:
                log(f"skipping {m} min: only {available:.2f} min of adaptation speech")
            continue
        chosen, _ = take_minutes(recordings, m)
        for method in methods:
            out = Path(work_dir) / f"{method}_{m:g}min"
            if out.exists():
                shutil.rmtree(out)
            t0 = time.time()
            tuned = Path(work_dir) / f"finetune_{m:g}min"
            if method == "both" and "finetune" in methods and (tuned / "config.json").is_file():
                # the same fine-tune as the "finetune" row, then the affine map on its output
                cfg = adapt_model(tuned, chosen, out, method="affine", speaker=speaker, seed=seed, log=log)
                cfg["adaptation"]["method"] = "both"
            else:
                cfg = adapt_model(network_dir, chosen, out, method=method, speaker=speaker, seed=seed, log=log)
            row = {"method": method, "minutes": sum(r.duration_s for r in chosen) / 60.0,
                   "requested_minutes": m, "utterances": len(chosen), "seconds": time.time() - t0,
                   "affine_mode": (cfg.get(CONFIG_KEY) or {}).get("mode"),
                   "affine_ridge": (cfg.get(CONFIG_KEY) or {}).get("ridge"),
                   **score(adapted_predictions(out, test))}
            rows.append(row)
            if log:
                log(f"{method} {m:g} min: RMSE/std {row['rmse_over_std']:.3f}, mean r {row['mean_pearson']:.3f}")
    return {"speaker": speaker, "test_utterances": [r.id for r in test], "test_minutes": total / 60.0,
            "base_model": str(base.path), "rows": rows, "n_channels": N_EMA}
