"""Bundle the default inversion model: pick the best candidate on the validation split,
evaluate it with the other candidates and the baselines on the test split, and write

    OUT/config.json, OUT/model.safetensors     the chosen model (artic invert's default)
    OUT/alternatives/<kind>/                   the other candidates (artic invert --arch KIND)
    OUT/baselines/{ann,linear}/                the ANN and linear baselines (artic evaluate)
    OUT/test_report.json, OUT/fig6_test.png    the test evaluation
    OUT/MODEL_CARD.md                          corpus, commands, seeds, test RMSE, timings

    python3 -m artic_sim.training.bundle --candidates exp/default/dnn exp/default/bigru \
        --ann exp/default/ann --linear exp/default/linear --corpus corpora/vtl500 \
        --out artic_sim/assets/default_model [--partial] [--commands recipes/vtl/02_train.sh]

The folder is assembled beside OUT and moved into place at the end.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
from pathlib import Path

from artic_sim.conventions import EMA_CHANNELS
from artic_sim.errors import ArticError, ModelError


def validation_rmse(config: dict) -> float:
    """The validation RMSE (cm) a model reaches with its own MLPG setting."""
    m = config["mlpg"]["validation_rmse_cm"]
    return m["with"] if config["mlpg"]["enabled"] else m["without"]


WEIGHTS_DTYPES = ("float16", "float32")


def _copy_model(src: Path, dst: Path, weights_dtype: str = "float16") -> None:
    """Copy a model folder, its weights stored as weights_dtype (float16 halves the bundle;
    ``artic_sim.inversion.predict.load_model`` reads any float dtype and computes in float32)."""
    import numpy as np
    from safetensors.numpy import load_file, save_file

    if weights_dtype not in WEIGHTS_DTYPES:
        raise ArticError(f"weights dtype {weights_dtype!r} is not one of {', '.join(WEIGHTS_DTYPES)}")
    dst.mkdir(parents=True, exist_ok=True)
    shutil.copy2(src / "config.json", dst / "config.json")
    state = load_file(str(src / "model.safetensors"))
    save_file({k: np.ascontiguousarray(v.astype(weights_dtype)) for k, v in state.items()},
              str(dst / "model.safetensors"))


def rounding_effect_cm(full, stored, utts) -> float:
    """Largest |prediction difference| (cm) over the utterances between a model's training
    (float32) weights and its stored ones, each with its MLPG setting."""
    import numpy as np

    return float(max(np.max(np.abs(full.predict_ema_cm(u.features) - stored.predict_ema_cm(u.features)))
                     for u in utts))


def _table(report: dict, names: list[str]) -> str:
    head = "| channel | " + " | ".join(names) + " |\n|---|" + "---|" * len(names) + "\n"
    rows = []
    for ch in EMA_CHANNELS:
        rows.append(f"| {ch} | " + " | ".join(f"{report['models'][n]['rmse_cm'][ch]:.3f}" for n in names) + " |")
    rows.append("| **mean (Eq. 7)** | " + " | ".join(f"**{report['models'][n]['mean_rmse_cm']:.4f}**" for n in names) + " |")
    rows.append("| mean Pearson r | " + " | ".join(f"{report['models'][n]['mean_pearson']:.3f}" for n in names) + " |")
    rows.append("| RMSE / mean std | " + " | ".join(f"{report['models'][n]['rmse_over_std']:.3f}" for n in names) + " |")
    return head + "\n".join(rows) + "\n"


def model_card(chosen: str, configs: dict, report: dict, corpus: dict, commands: str, partial: bool,
               weights_dtype: str = "float32", rounding_cm: dict | None = None) -> str:
    c = configs[chosen]
    counts = {k: len(v) for k, v in c["corpus"].get("utterances_used", {}).items()}
    names = list(report["models"])
    lines = [
        "# Default inversion model (artic_sim/assets/default_model)",
        "",
        f"The bundled model is the **{c['architecture']['kind']}** "
        f"({json.dumps({k: v for k, v in c['architecture'].items() if k not in ('n_features', 'n_outputs')})}), "
        "chosen as the best of the candidates on the validation split "
        f"(validation RMSE with its MLPG setting: "
        + ", ".join(f"{n} {validation_rmse(configs[n]):.4f} cm" for n in configs if n in ('dnn', 'bigru')) + ").",
        "The other candidate is one flag away: `artic invert IN --out EMA.npy --arch "
        + " | --arch ".join(n for n in configs if n in ("dnn", "bigru") and n != chosen) + "`.",
        "",
        "## Corpus",
        "",
        "VocalTractLab 2.4 (speaker JD3) corpus made by the project's own command:",
        "",
        f"    artic corpus vtl --out corpora/vtl500 --utterances 500 --seed {corpus.get('seed', '?')} --jobs 2",
        "",
        f"seed {corpus.get('seed', '?')}; splits by utterance index (index mod 20: 0-17 train, 18 validation, 19 test).",
    ]
    if partial:
        lines += ["",
                  f"**The corpus was still being generated when the model was trained**: training used the "
                  f"{counts.get('train', '?')} training and {counts.get('validation', '?')} validation utterances "
                  f"complete at the time (`--partial`), and the test figures below are on the "
                  f"{report['utterances']} test utterances complete at evaluation time ({report['frames']} frames). "
                  "The exact utterance ids are in each config.json (`corpus.utterances_used`)."]
    else:
        lines += ["", f"Training used {counts.get('train', '?')} training and {counts.get('validation', '?')} "
                      f"validation utterances; the test split has {report['utterances']} utterances ({report['frames']} frames)."]
    lines += ["", "## Training commands", "", "```", commands.strip(), "```", "",
              "Budgets (reduced from the paper's for a shared 2-core CPU; every setting is in the model's config.json, "
              "`training.config`):", ""]
    for n, cfg in configs.items():
        t = cfg["training"]
        f = t["config"].get("finetune", {})
        p = t["config"].get("pretrain", {})
        total = t.get("seconds_total", t["seconds"])
        desc = (f"- **{n}** ({cfg['architecture']['kind']}): {total / 60:.1f} min on {t['device']}"
                + ("" if t.get("pretraining_timed", True) else " (fine-tuning only: its pre-training was not timed)"))
        if cfg["architecture"]["kind"] == "dnn":
            desc += (f"; DBN pre-training GRBM lr {p['grbm_learning_rate']} x {p['grbm_epochs']} epochs, RBMs lr "
                     f"{p['rbm_learning_rate']} x {p['rbm_epochs']} epochs on "
                     + (f"<= {p['max_frames']} random training frames" if p.get("max_frames") else "all training frames"))
        if cfg["architecture"]["kind"] != "linear":
            desc += (f"; fine-tuning {f.get('optimizer')} lr {f.get('learning_rate')} (x{f.get('lr_decay')}/epoch), "
                     f"batch {f.get('batch_size')}, best epoch {t.get('best_epoch')} of {len(t.get('history', []))} run "
                     f"(limit {f.get('epochs')} epochs" + (f" / {f['max_seconds']} s" if f.get("max_seconds") else "")
                     + f", patience {f.get('patience')}), "
                     f"frame stride {t['config'].get('frame_stride', 1)}")
        desc += f"; {t['train_frames']} training frames; seed {cfg['seed']}."
        lines.append(desc)
    sd = report["ema_std_cm"]
    lines += ["", "## Test split results", "",
              f"RMSE per channel (cm) on the test split, each model with its own MLPG setting "
              f"(MLPG is on only where it lowered the validation RMSE). Mean per-channel std of the test EMA: "
              f"{sd['mean']:.4f} cm.", "", _table(report, names)]
    lines += ["Mean RMSE (cm) with and without MLPG:", "", "| model | MLPG used | without MLPG | with MLPG |", "|---|---|---|---|"]
    for n in names:
        r = report["models"][n]
        w = r.get("with_mlpg", {}).get("mean_rmse_cm")
        lines.append(f"| {n} | {'yes' if r['mlpg_enabled'] else 'no'} | {r['without_mlpg']['mean_rmse_cm']:.4f} | "
                     f"{'-' if w is None else f'{w:.4f}'} |")
    m = report["models"]
    checks = []
    if "dnn" in m and "ann" in m and "linear" in m:
        checks.append(f"- DNN below ANN: {'yes' if m['dnn']['mean_rmse_cm'] < m['ann']['mean_rmse_cm'] else 'NO'} "
                      f"({m['dnn']['mean_rmse_cm']:.4f} vs {m['ann']['mean_rmse_cm']:.4f} cm)")
        checks.append(f"- ANN below linear: {'yes' if m['ann']['mean_rmse_cm'] < m['linear']['mean_rmse_cm'] else 'NO'} "
                      f"({m['ann']['mean_rmse_cm']:.4f} vs {m['linear']['mean_rmse_cm']:.4f} cm)")
    checks.append(f"- shipped model RMSE / mean std <= 0.2: {'yes' if m[chosen]['rmse_over_std'] <= 0.2 else 'NO'} "
                  f"({m[chosen]['rmse_over_std']:.3f})")
    lines += ["", "Targets:", ""] + checks
    if weights_dtype != "float32":
        lines += ["", f"Weights are stored as {weights_dtype} (rounded from the float32 training weights; inference "
                      "computes in float32) and every figure above is of the stored weights. Largest prediction change "
                      "on the test split from the rounding: "
                  + ", ".join(f"{k} {v * 10:.4f} mm" for k, v in (rounding_cm or {}).items()) + "."]
    lines += ["", "`fig6_test.png`: T1, T2, UL over the first 400 test frames, measured vs every model (the paper's Fig. 6).",
              "`test_report.json`: the full report (`artic evaluate` format).", ""]
    return "\n".join(lines)


def _corpus_meta(root: Path) -> dict:
    """corpus.json, or (a corpus still being written) the seed of its first raw record."""
    if (root / "corpus.json").is_file():
        return json.loads((root / "corpus.json").read_text())
    try:
        from artic_sim.corpora.vtl_corpus import read_raw

        first = sorted((root / "vtl").glob("*.npz"))[0]
        return {"seed": int(read_raw(first)["seed"])}
    except (IndexError, KeyError, OSError, ArticError, ValueError):
        return {}


def bundle(candidates: list[Path], ann: Path, linear: Path, corpus_dir: Path, out: Path, commands: str,
           partial: bool = False, weights_dtype: str = "float16") -> dict:
    from artic_sim.inversion.predict import load_model, write_json_atomic
    from artic_sim.training.data import check_shapes, load_split, open_training_corpus
    from artic_sim.training.evaluation import evaluate, plot_fig6

    models, configs, paths = {}, {}, {}
    for p in list(candidates) + [ann, linear]:
        m = load_model(p)
        name = m.kind
        if name in models:
            raise ModelError(f"two models of kind {name}", p)
        models[name], configs[name], paths[name] = m, m.config, Path(p)
    cands = list(models)[: len(candidates)]  # the candidates' kinds, in the order given
    chosen = min(cands, key=lambda k: validation_rmse(configs[k]))
    corpus = open_training_corpus(corpus_dir, partial)
    test = load_split(corpus, "test")
    check_shapes(test)
    order = [chosen] + [k for k in cands if k != chosen] + ["ann", "linear"]
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    try:
        where = {chosen: tmp, **{k: tmp / "alternatives" / k for k in cands if k != chosen},
                 "ann": tmp / "baselines" / "ann", "linear": tmp / "baselines" / "linear"}
        for k in order:
            _copy_model(paths[k], where[k], weights_dtype)
        stored = {k: load_model(where[k]) for k in order}
        rounding = {k: rounding_effect_cm(models[k], stored[k], test) for k in order}
        report = evaluate(stored, test)
        report.update(split="test", corpus=str(corpus_dir), chosen=chosen, weights_dtype=weights_dtype,
                      rounding_effect_cm=rounding)
        plot_fig6(stored, test, tmp / "fig6_test.png")
        write_json_atomic(tmp / "test_report.json", report)
        meta = _corpus_meta(Path(corpus_dir))
        (tmp / "MODEL_CARD.md").write_text(model_card(chosen, {k: configs[k] for k in order}, report, meta, commands,
                                                      partial, weights_dtype, rounding))
        for d in [tmp] + [p for p in tmp.rglob("*") if p.is_dir()]:
            os.chmod(d, 0o755)
        for f in (p for p in tmp.rglob("*") if p.is_file()):
            os.chmod(f, 0o644)
        if out.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{out.name}.old.", dir=out.parent))
            os.replace(out, old / "x")
            os.replace(tmp, out)
            shutil.rmtree(old)
        else:
            os.replace(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return report


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python3 -m artic_sim.training.bundle", description=__doc__.split("\n\n")[0])
    ap.add_argument("--candidates", nargs="+", required=True, help="model folders to choose from on validation")
    ap.add_argument("--ann", required=True)
    ap.add_argument("--linear", required=True)
    ap.add_argument("--corpus", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--partial", action="store_true")
    ap.add_argument("--commands", default=None, help="a file with the training commands, quoted in the card")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--weights-dtype", default="float16", choices=WEIGHTS_DTYPES,
                    help="storage dtype of the bundled weights (default float16: half the size; figures are of the stored weights)")
    a = ap.parse_args(argv)
    import torch

    torch.set_num_threads(a.threads)
    commands = Path(a.commands).read_text() if a.commands else ""
    try:
        rep = bundle([Path(c) for c in a.candidates], Path(a.ann), Path(a.linear), Path(a.corpus), Path(a.out),
                     commands, a.partial, a.weights_dtype)
    except ArticError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    for n, r in rep["models"].items():
        print(f"{n:>7}: test mean RMSE {r['mean_rmse_cm']:.4f} cm, RMSE/std {r['rmse_over_std']:.3f}")
    print(f"chosen: {rep['chosen']} -> {a.out}")
    return 0




# ----------------------------------------------------------------------------- multi-speaker default


def _speaker_rows(corpus_dir: Path) -> list[dict]:
    """speakers.tsv of a multi-speaker corpus as dicts ([] without one)."""
    p = Path(corpus_dir) / "speakers.tsv"
    if not p.is_file():
        return []
    lines = [line.split("\t") for line in p.read_text().splitlines() if line.strip()]
    return [dict(zip(lines[0], row)) for row in lines[1:]]


def _aug_text(aug: dict | None) -> str:
    if not aug or not aug.get("copies"):
        return "none (clean corpus audio only)"
    from artic_sim.training import augment

    cfg = augment.merge({k: v for k, v in aug.items() if k not in ("copies", "probability")})
    parts = [f"{aug['copies']} augmented copies per training utterance, each epoch an utterance read augmented "
             f"with probability {aug.get('probability', 0)}; per copy:"]
    for name, c in cfg.items():
        if float(c["p"]) > 0:
            extra = ", ".join(f"{k} {v}" for k, v in c.items() if k != "p")
            parts.append(f"{name} (p {c['p']}{'; ' + extra if extra else ''})")
    return " ".join(parts[:1]) + " " + "; ".join(parts[1:]) + "."


def _speaker_table(per: dict) -> str:
    lines = ["| speaker | utterances | RMSE (cm) | RMSE / std | mean r | mean r (no LI) |", "|---|---|---|---|---|---|"]
    for spk, v in per.items():
        lines.append(f"| {spk} | {v['utterances']} | {v['mean_rmse_cm']:.4f} | {v['rmse_over_std']:.3f} | "
                     f"{v['mean_pearson']:.3f} | {v['mean_pearson_no_li']:.3f} |")
    return "\n".join(lines) + "\n"


def _arch_text(arch: dict) -> str:
    """The architecture as JSON; an ensemble's members once each, with how many are alike."""
    from artic_sim.inversion.numpy_networks import ENSEMBLE_KIND

    if arch["kind"] != ENSEMBLE_KIND:
        return json.dumps({k: v for k, v in arch.items() if k not in ("n_outputs",)})
    kinds: list = []
    for m in arch["members"]:
        text = _arch_text(m)
        if kinds and kinds[-1][0] == text:
            kinds[-1][1] += 1
        else:
            kinds.append([text, 1])
    return f"the mean of {len(arch['members'])} members: " + "; ".join(f"{n} x {t}" for t, n in kinds)


def _ensemble_text(cfg: dict) -> list[str]:
    """The card's lines on an ensemble's members (none for a single network)."""
    ens = cfg.get("ensemble")
    if not ens:
        return []
    def member(m: dict) -> str:
        start = (f"started from `{m['init_from']}` (seed {m.get('init_seed')}), " if m.get("init_from") else "")
        score = (f", validation RMSE {m['validation_rmse_cm']:.4f} cm" if m.get("validation_rmse_cm") is not None else "")
        return f"`{Path(m['path']).name}` ({start}seed {m.get('seed')}, best epoch {m.get('best_epoch')}{score})"

    return [f"An ensemble (`artic ensemble`): the mean of its members' outputs, trained with the same recipe and "
            f"data from different initial weights: {', '.join(member(m) for m in ens['members'])}. Its own validation RMSE "
            f"{cfg['metrics']['validation']['mean_rmse_cm']:.4f} cm; MLPG "
            f"{'on' if cfg['mlpg']['enabled'] else 'off'} (chosen on the ensemble's validation residuals). "
            "The training lines below are its first member's; the time is all members' own runs (not those of the models they started from).", ""]


def multi_model_card(report: dict, chosen_cfg: dict, corpus_dir: Path, commands: str, extra: dict,
                     comparison: str, sizes: dict, weights_dtype: str, extra_counts: dict | None = None) -> str:
    from artic_sim.speech.spectral import FeatureSpec

    t = chosen_cfg["training"]
    tc = t["config"]
    arch = chosen_cfg["architecture"]
    spec = FeatureSpec.from_dict(chosen_cfg.get("features"))
    speakers = _speaker_rows(corpus_dir)
    meta = _corpus_meta(Path(corpus_dir))
    m = report["models"]["default"]
    lines = ["# Default inversion model (artic_sim/assets/default_model)", "",
             f"**{arch['kind']}** ({_arch_text(arch)}) on "
             f"**{spec.describe()}**, trained on the multi-speaker VocalTractLab corpus with splits by speaker; "
             "chosen on the validation speakers among the candidates of the comparison below "
             "(test speakers and the held-out generator were never used for a choice).",
             "Inference is numpy only; a wav is analysed as `config.json`'s `features` block says, a features "
             f".npy must have {spec.width} columns. Weights stored as {weights_dtype}; sizes: "
             + ", ".join(f"{k} {v / 1e6:.2f} MB" for k, v in sizes.items()) + ".", "",
             "## Corpus", "",
             f"`{meta.get('command', 'artic corpus vtl ...')}`" if meta.get("command") else "",
             f"seed {meta.get('seed', '?')}; utterances per split and script generator (as trained, validated and "
             f"tested): {json.dumps(extra_counts)}; speaking rate 0.7-1.4x (log-uniform, the corpus's rate range).",
             "Targets: every speaker's coils mapped to JD3's frame (`ema/`, the corpus's canonical map).", ""]
    for info in (chosen_cfg.get("corpus") or {}).get("extra_train_corpora", []):
        command = f"; its command: `{info['command']}`" if info.get("command") else ""
        lines += [f"Also in training only (`extra_train_corpora`): every utterance of `{info.get('path')}` "
                  f"(seed {info.get('seed', '?')}, {json.dumps(info.get('counts', {}))}{command}).", ""]
    if speakers:
        lines += ["| speaker | split | sex | age (months) | F0 (Hz) | voice |", "|---|---|---|---|---|---|"]
        lines += [f"| {s['name']} | {s['split']} | {s.get('sex', '')} | {s.get('age_months', '') or 'adult (JD3)'} | "
                  f"{s.get('f0_hz', '')} | {s.get('voice', '')} |" for s in speakers]
        lines.append("")
    lines += [f"Training speakers: {', '.join(t.get('train_speakers', []))} ({t['train_utterances']} utterances, "
              f"{t['train_frames']} frames); validation speakers: {', '.join(t.get('validation_speakers', []))} "
              f"({t['validation_utterances']} utterances)." + (f" Left out of training: {json.dumps(tc.get('exclude'))}."
                                                              if tc.get("exclude") else ""),
              "", "## Augmentation", "", _aug_text(tc.get("augment")), "",
              "## Training", "", *_ensemble_text(chosen_cfg), "```", commands.strip(), "```", "",
              f"Adam lr {tc['finetune']['learning_rate']} (x{tc['finetune']['lr_decay']}/epoch), batch "
              f"{tc['finetune']['batch_size']} chunks of <= {tc['finetune']['chunk_frames']} frames, best epoch "
              f"{t.get('best_epoch')} of {len(t.get('history', []))} run, {t.get('seconds_total', t['seconds']) / 60:.1f} min "
              f"on {t['device']}; seed {chosen_cfg['seed']}"
              + (f"; started from `{tc['init_from']}` (`init_from`: its weights and normalisation)" if tc.get("init_from")
                 else "") + ".", ""]
    if comparison:
        lines += ["## Feature / model comparison on the validation speakers", "", comparison.strip(), ""]
    lines += ["## Test speakers (never seen in training or for any choice)", "",
              f"Each model with its own MLPG setting; RMSE / std is over that speaker's mean per-channel std. "
              f"All test speakers pooled: default RMSE {m['mean_rmse_cm']:.4f} cm, RMSE / std {m['rmse_over_std']:.3f}, "
              f"mean r {m['mean_pearson']:.3f}.", "", "Default model per speaker:", "", _speaker_table(m["per_speaker"]),
              "Every bundled model on the same frames (pooled test speakers):", "",
              "| model | features | RMSE (cm) | RMSE / std | mean r |", "|---|---|---|---|---|"]
    for n, r in report["models"].items():
        lines.append(f"| {n} ({r['kind']}) | {r['features']['kind']} | {r['mean_rmse_cm']:.4f} | "
                     f"{r['rmse_over_std']:.3f} | {r['mean_pearson']:.3f} |")
    for title, rep in extra.items():
        lines += ["", f"## {title}", "", f"{rep['utterances']} utterances, corpus `{rep['corpus']}`, filter "
                  f"{json.dumps(rep.get('where', {}))}:", "", "| model | RMSE (cm) | RMSE / std | mean r |", "|---|---|---|---|"]
        for n, r in rep["models"].items():
            lines.append(f"| {n} | {r['mean_rmse_cm']:.4f} | {r['rmse_over_std']:.3f} | {r['mean_pearson']:.3f} |")
    lines += ["", "Targets (issue 11): unseen synthetic speakers RMSE / std <= 0.30 and mean r >= 0.85: "
              + ("yes" if m["rmse_over_std"] <= 0.30 and m["mean_pearson"] >= 0.85 else "NO")
              + f" ({m['rmse_over_std']:.3f}, {m['mean_pearson']:.3f}).", "",
              "`alternatives/dnn` is the paper's DBN-DNN reproduction and `baselines/` the ANN, the linear regression "
              "and the BiGRU on LSFs (`bigru_jd3`), all trained on the single-speaker JD3 corpus; any other "
              "`alternatives/` folder is an earlier multi-speaker default (each folder's config.json says how it was "
              "trained).", "",
              "`test_report.json`: the full report (`artic evaluate` format); `fig6_test.png`: T1, T2, UL over the first "
              "400 test frames.", ""]
    return "\n".join(x for x in lines if x is not None)


def bundle_default(chosen: Path, keep_from: Path, corpus_dir: Path, out: Path, commands: str,
                   extra_reports: dict | None = None, comparison: str = "", weights_dtype: str = "float16",
                   alternatives: dict | None = None, partial: bool = False,
                   previous_as: str | None = None, drop: tuple = ()) -> dict:
    """The multi-speaker default: ``chosen`` becomes OUT's model; from the bundle ``keep_from``
    (the previous default folder) every model of its ``alternatives/`` and ``baselines/``
    stays, and its default moves to ``alternatives/<previous_as>`` (given) or
    ``baselines/<kind>_jd3`` (a JD3-only default); ``alternatives`` (kind -> folder) adds more. Everything is evaluated on the chosen model's test speakers;
    ``extra_reports`` (title -> artic evaluate report) are quoted in the card; ``drop`` names
    earlier models not to carry on (a superseded alternative, to keep the folder small)."""
    from artic_sim.inversion.predict import load_model, write_json_atomic
    from artic_sim.training.data import open_training_corpus
    from artic_sim.training.evaluation import UtteranceSet, evaluate, evaluation_names, plot_fig6

    keep_from = Path(keep_from)
    prev = load_model(keep_from)
    where = {"default": (Path(chosen), "")}
    for sub in ("alternatives", "baselines"):  # every model the previous bundle carried stays
        for d in sorted((keep_from / sub).glob("*/config.json")):
            where[d.parent.name] = (d.parent, f"{sub}/{d.parent.name}")
    name = previous_as or f"{prev.kind}_jd3"
    where[name] = (keep_from, f"{'alternatives' if previous_as else 'baselines'}/{name}")
    if prev.kind == "dnn":
        where.pop("dnn", None)
    for kind, p in (alternatives or {}).items():
        where[kind] = (Path(p), f"alternatives/{kind}")
    for name in drop:
        if name == "default" or where.pop(name, None) is None:
            raise ArticError(f"--drop {name}: not a model of {keep_from}")
    out = Path(out)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    try:
        for name, (src, rel) in where.items():
            _copy_model(src, tmp / rel if rel else tmp, weights_dtype)
        stored = {name: load_model(tmp / rel if rel else tmp) for name, (_, rel) in where.items()}
        corpus = open_training_corpus(corpus_dir, partial)
        data = UtteranceSet(corpus, evaluation_names(stored["default"], corpus, "test"))
        report = evaluate(stored, data)
        report.update(split="test", corpus=str(corpus_dir), weights_dtype=weights_dtype, extra=extra_reports or {})
        plot_fig6(stored, data, tmp / "fig6_test.png")
        write_json_atomic(tmp / "test_report.json", report)
        used = stored["default"].config.get("corpus", {}).get("utterances_used", {})
        used["test"] = data.names
        counts = {split: {} for split in used}
        for split, names in used.items():
            for u in names:
                if "/" in u:  # an extra training corpus's utterance: counted under that corpus
                    g = u.split("/")[0]
                else:
                    g = str(corpus.metadata(u).get("generator", "?")) if hasattr(corpus, "metadata") else "?"
                counts[split][g] = counts[split].get(g, 0) + 1
        sizes = {"default weights": (tmp / WEIGHTS).stat().st_size,
                 "whole folder": sum(f.stat().st_size for f in tmp.rglob("*") if f.is_file())}
        (tmp / "MODEL_CARD.md").write_text(multi_model_card(report, stored["default"].config, Path(corpus_dir), commands,
                                                            extra_reports or {}, comparison, sizes, weights_dtype,
                                                            counts))
        for d in [tmp] + [p for p in tmp.rglob("*") if p.is_dir()]:
            os.chmod(d, 0o755)
        for f in (p for p in tmp.rglob("*") if p.is_file()):
            os.chmod(f, 0o644)
        old = Path(tempfile.mkdtemp(prefix=f".{out.name}.old.", dir=out.parent))
        if out.exists():
            os.replace(out, old / "x")
        os.replace(tmp, out)
        shutil.rmtree(old)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return report


WEIGHTS = "model.safetensors"


def main_default(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python3 -m artic_sim.training.bundle default",
                                 description="bundle a multi-speaker model as the default (bundle_default)")
    ap.add_argument("--chosen", required=True)
    ap.add_argument("--keep-from", required=True, help="the previous default folder (its DNN and baselines stay)")
    ap.add_argument("--corpus", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--commands", default=None)
    ap.add_argument("--comparison", default=None, help="a markdown table file (validation comparison)")
    ap.add_argument("--extra", action="append", default=[], metavar="TITLE=REPORT.json")
    ap.add_argument("--alternative", action="append", default=[], metavar="KIND=DIR")
    ap.add_argument("--previous-as", default=None, metavar="NAME",
                    help="keep the previous default as alternatives/NAME (default: baselines/<kind>_jd3)")
    ap.add_argument("--drop", action="append", default=[], metavar="NAME",
                    help="an earlier model of --keep-from not to carry on (repeatable)")
    ap.add_argument("--weights-dtype", default="float16", choices=WEIGHTS_DTYPES)
    ap.add_argument("--partial", action="store_true", help="a corpus without corpus.json (its complete utterances)")
    a = ap.parse_args(argv)
    extra = {t: json.loads(Path(p).read_text()) for t, p in (e.split("=", 1) for e in a.extra)}
    alts = dict(e.split("=", 1) for e in a.alternative)
    try:
        rep = bundle_default(Path(a.chosen), Path(a.keep_from), Path(a.corpus), Path(a.out),
                             Path(a.commands).read_text() if a.commands else "", extra,
                             Path(a.comparison).read_text() if a.comparison else "", a.weights_dtype, alts, a.partial,
                             a.previous_as, tuple(a.drop))
    except ArticError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    for n, r in rep["models"].items():
        print(f"{n:>10}: test RMSE {r['mean_rmse_cm']:.4f} cm, RMSE/std {r['rmse_over_std']:.3f}, mean r {r['mean_pearson']:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main_default(sys.argv[2:]) if sys.argv[1:2] == ["default"] else main())
