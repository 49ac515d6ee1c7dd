"""Per-coil evaluation of the analytic and physics paths over a list of EMA clips.

Runs what ``artic compare`` runs (artic_sim.evaluation.compare.compare_paths: analytic
Eqs. 4-6 posed kinematically, physics = activation fit + MuJoCo simulation) on every clip
and prints, per path, each coil's RMSE (mm; the mean over clips and the RMSE pooled over
all frames; in model mm as ``artic compare``, and in the speaker's own EMA mm, the path's
coils mapped back through the calibration: the measure that compares calibrations of
different scale), the frames with a coil more than ``--far-mm`` off (model mm) (the fit's residual and the
simulated coils), the deepest contact penetration and the Obj lip score.

Inputs: EMA files (.npy (T, 12) cm or EST .ema) and/or ``--corpus ROOT --speakers a,b``
(a multi-speaker corpus, utterances.tsv; ``--raw`` reads ema_raw/, the speakers' own coils,
instead of ema/, the coils mapped to JD3's frame). The calibration is estimated per clip
(as ``artic compare``), or per speaker over all its clips with ``--per-speaker``;
``--geometry`` also fits the speaker's anatomical scales
(artic_sim.articulator.geometry) and fits and simulates the scaled model.

    python3 benchmarks/eval_coils.py artic_sim/assets/examples/example_ema.npy
    python3 benchmarks/eval_coils.py --corpus corpora/multi2 --speakers m30,m08,f35 --raw \
        --fileset corpora/multi2/filesets/testfiles.txt --json out.json
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from artic_sim.conventions import COILS  # noqa: E402

PATHS = ("analytic", "physics")


def corpus_clips(root, speakers, raw: bool, only=None) -> list[tuple[str, Path]]:
    """(speaker, EMA path) of every utterance of ``speakers`` in a multi-speaker corpus
    (only those in ``only``, a set of utterance ids, when given: a corpus still being
    extended gives the same clips)."""
    folder = Path(root) / ("ema_raw" if raw else "ema")
    clips = []
    for utt, speaker in _utterance_speakers(Path(root)):
        path = folder / f"{utt}.ema"
        if only is not None and utt not in only:
            continue
        if speaker in speakers and path.is_file():
            clips.append((speaker, path))
    return clips


def _utterance_speakers(root: Path) -> list[tuple[str, str]]:
    """(utt, speaker) from utterances.tsv, or from vtl/<utt>.npz while the corpus is still
    being made (utterances.tsv is written at the end)."""
    from artic_sim.corpora.vtl_multi_files import UTTERANCES_TSV, read_utterances

    if (root / UTTERANCES_TSV).is_file():
        return [(row["utt"], row["speaker"]) for row in read_utterances(root)]
    pairs = []
    for f in sorted((root / "vtl").glob("vtl*.npz")):
        with np.load(f, allow_pickle=False) as z:
            pairs.append((f.stem, str(z["speaker"])))
    return pairs


def evaluate_clip(model, ema_cm, calibration, far_mm: float, fit_model=None) -> dict:
    """One clip: the compare report plus the frames whose simulated coils are ``far_mm`` off
    and the per-frame squared errors (for pooling). ``fit_model``: the model the physics path
    fits and simulates (default ``model``)."""
    from artic_sim.evaluation.compare import compare_paths

    report, arrays = compare_paths(fit_model or model, ema_cm, calibration)
    targets = arrays["targets_m"]
    out = {"frames": report["frames"], "paths": {}}
    ema_xy = np.asarray(ema_cm, float).reshape(-1, len(COILS), 2)
    for name in PATHS:
        err_mm = np.linalg.norm((arrays[f"{name}_m"] - targets)[..., [0, 2]], axis=-1) * 1000.0
        path_xy = calibration.model_to_ema_cm(arrays[f"{name}_m"]).reshape(-1, len(COILS), 2)
        err_ema_mm = np.linalg.norm(path_xy - ema_xy, axis=-1) * 10.0
        p = report["paths"][name]
        out["paths"][name] = {
            "coil_rmse_mm": p["coil_rmse_mm"],
            "coil_rmse_ema_mm": dict(zip(COILS, np.sqrt(np.mean(err_ema_mm**2, axis=0)).tolist())),
            "sq_sum_mm2": (err_mm**2).sum(axis=0).tolist(),
            "far_frames": int(np.sum(err_mm.max(axis=1) > far_mm)),
            "max_penetration_mm": p["max_penetration_mm"],
            "obj_lip_score": p["obj_lip_score"],
        }
    out["paths"]["physics"]["fit_unreachable_frames"] = report["paths"]["physics"]["unreachable_frames"]
    return out


def summarise(results: list[dict]) -> dict:
    """Mean-over-clips and pooled per-coil RMSE, frame counts, worst penetration, per path."""
    n_frames = sum(r["frames"] for r in results)
    summary = {"clips": len(results), "frames": n_frames, "paths": {}}
    for name in PATHS:
        rows = [r["paths"][name] for r in results]
        mean = np.mean([[row["coil_rmse_mm"][c] for c in COILS] for row in rows], axis=0)
        pooled = np.sqrt(np.sum([row["sq_sum_mm2"] for row in rows], axis=0) / n_frames)
        mean_ema = np.mean([[row["coil_rmse_ema_mm"][c] for c in COILS] for row in rows], axis=0)
        summary["paths"][name] = {
            "coil_rmse_mm_mean_over_clips": dict(zip(COILS, mean.tolist())),
            "coil_rmse_ema_mm_mean_over_clips": dict(zip(COILS, mean_ema.tolist())),
            "mean_coil_rmse_ema_mm": float(mean_ema.mean()),
            "coil_rmse_mm_pooled": dict(zip(COILS, pooled.tolist())),
            "mean_coil_rmse_mm": float(mean.mean()),
            "far_frames": int(sum(row["far_frames"] for row in rows)),
            "max_penetration_mm": float(max(row["max_penetration_mm"] for row in rows)),
            "obj_lip_score_mean": float(np.mean([row["obj_lip_score"] for row in rows])),
        }
    summary["paths"]["physics"]["fit_unreachable_frames"] = int(
        sum(r["paths"]["physics"]["fit_unreachable_frames"] for r in results)
    )
    return summary


def table(summary: dict, far_mm: float) -> str:
    """The summary as a plain-text table."""
    head = f"{'path':9s} " + " ".join(f"{c:>5s}" for c in COILS) + "  mean  far>{:g}mm  pen_mm   Obj".format(far_mm)
    lines = [f"{summary['clips']} clips, {summary['frames']} frames; coil RMSE in model mm (as artic compare; mean over clips)", head]
    for name in PATHS:
        p = summary["paths"][name]
        r = p["coil_rmse_mm_mean_over_clips"]
        lines.append(
            f"{name:9s} " + " ".join(f"{r[c]:5.2f}" for c in COILS)
            + f" {p['mean_coil_rmse_mm']:5.2f} {p['far_frames']:9d} {p['max_penetration_mm']:7.2f} {p['obj_lip_score_mean']:5.2f}"
        )
    lines.append("in the speaker's own EMA mm (path coils mapped back through the calibration):")
    for name in PATHS:
        r = summary["paths"][name]["coil_rmse_ema_mm_mean_over_clips"]
        lines.append(f"{name:9s} " + " ".join(f"{r[c]:5.2f}" for c in COILS) + f" {summary['paths'][name]['mean_coil_rmse_ema_mm']:5.2f}")
    pooled = summary["paths"]["physics"]["coil_rmse_mm_pooled"]
    lines.append("physics pooled over frames: " + " ".join(f"{c} {pooled[c]:.2f}" for c in COILS))
    lines.append(f"physics fit unreachable frames (fit residual > 5 mm): {summary['paths']['physics']['fit_unreachable_frames']}")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("ema", nargs="*", help="EMA clips (.npy (T, 12) cm or EST .ema)")
    ap.add_argument("--corpus", help="multi-speaker corpus root (utterances.tsv)")
    ap.add_argument("--speakers", default="", help="comma-separated speakers of --corpus")
    ap.add_argument("--fileset", help="only the utterances listed in this file (one id a line), e.g. ROOT/filesets/testfiles.txt")
    ap.add_argument("--raw", action="store_true", help="the speakers' own coils (ema_raw/), not JD3's frame")
    ap.add_argument("--per-speaker", action="store_true", help="one calibration per speaker (all its clips)")
    ap.add_argument("--geometry", action="store_true", help="also fit the speaker's anatomical scales")
    ap.add_argument("--articulator", help="articulator MJCF scene (default: the bundled one)")
    ap.add_argument("--far-mm", type=float, default=5.0)
    ap.add_argument("--json", help="write the per-clip results and the summary here")
    args = ap.parse_args(argv)

    from artic_sim.articulator.calibrate import estimate_calibration
    from artic_sim.articulator.model import ArticulatorModel
    from artic_sim.io.ema import read_ema_cm

    clips = [("", Path(p)) for p in args.ema]
    if args.corpus:
        only = None
        if args.fileset:
            only = {line.strip() for line in Path(args.fileset).read_text().splitlines() if line.strip()}
        clips += corpus_clips(args.corpus, [s for s in args.speakers.split(",") if s], args.raw, only)
    if not clips:
        ap.error("no EMA clips")
    model = ArticulatorModel.load(args.articulator)
    emas = [read_ema_cm(p) for _, p in clips]
    speaker_cal = {}
    results = []
    t0 = time.perf_counter()
    for (speaker, path), ema in zip(clips, emas):
        key = speaker if args.per_speaker else str(path)
        if key not in speaker_cal:
            data = np.concatenate([e for (s, p), e in zip(clips, emas) if (s if args.per_speaker else str(p)) == key])
            speaker_cal[key] = _calibrate(model, data, args.geometry, estimate_calibration)
        cal, fit_model = speaker_cal[key]
        res = evaluate_clip(model, ema, cal, args.far_mm, fit_model)
        res.update(clip=str(path), speaker=speaker)
        results.append(res)
        phys = res["paths"]["physics"]["coil_rmse_mm"]
        print(f"{path.name} {speaker}: physics " + " ".join(f"{c} {phys[c]:.2f}" for c in COILS), file=sys.stderr)
    summary = summarise(results)
    summary["seconds"] = time.perf_counter() - t0
    summary["options"] = {k: v for k, v in vars(args).items() if k != "ema"}
    print(table(summary, args.far_mm))
    if args.json:
        from artic_sim.io.atomic import write_json

        write_json(args.json, {"summary": summary, "clips": results})
    return 0


def _calibrate(model, ema_cm, geometry: bool, estimate_calibration):
    """(calibration, model to fit) of one speaker's EMA."""
    if not geometry:
        return estimate_calibration(ema_cm, model), None
    from artic_sim.articulator.geometry import calibrate_geometry

    scaled, cal, _ = calibrate_geometry(ema_cm, model)
    return cal, scaled


if __name__ == "__main__":
    sys.exit(main())
