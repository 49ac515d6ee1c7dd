"""Fit plus simulation on a 60-s input, one core: CPU time and the multiple of real time.

What a run pays after the inversion, on a minute of EMA: the calibration, the fitter
(construction from the on-disk cache of its compiled frame terms), the activation fit, the
controls and the MuJoCo simulation; CPU time (``process_time``, one thread: the shared
machine's load inflates wall time, which is shown beside it). Target: >= 5x real time.

The same is measured in the same run on a baseline articulator model (default: the model of
git revision ``--baseline-rev``, exported from this checkout's history into a temporary
folder; or ``--baseline-articulator SCENE.xml``), so the ratio between the two is measured
under the same load. The input: ``--ema FILE``, else the canonical-frame coils (``ema/``) of
the test utterances of ``--corpus`` concatenated up to ``--seconds``, else the bundled clip
repeated.

    python3 benchmarks/bench_fit_60s.py [--seconds 60] [--baseline-rev REV] [--json out.json]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # one core

import argparse  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

FRAME_RATE_HZ = 200.0
REPO = Path(__file__).resolve().parents[1]
MODEL_DIR = "models_xml/articulators"
BASELINE_REV = "67f1e94"  # the last commit with model 0.2.0


def input_ema(args) -> tuple[str, np.ndarray]:
    """(description, EMA (T, 12) cm) of at least ``args.seconds`` s (cut to it)."""
    from artic_sim.io.ema import read_ema_cm

    n = int(round(args.seconds * FRAME_RATE_HZ))
    if args.ema:
        ema = read_ema_cm(args.ema)
        what = args.ema
    else:
        root = Path(args.corpus)
        files = root / "filesets" / "testfiles.txt"
        if files.is_file():
            clips, total = [], 0
            for utt in files.read_text().split():
                path = root / "ema" / f"{utt}.ema"
                if path.is_file() and total < n:
                    clips.append(read_ema_cm(path))
                    total += len(clips[-1])
            ema = np.concatenate(clips)
            what = f"{len(clips)} test utterances of {root} (canonical frame, concatenated)"
        else:
            from artic_sim.resources import examples_dir

            clip = read_ema_cm(examples_dir() / "example_ema.npy")
            ema = np.concatenate([clip] * int(np.ceil(n / len(clip))))
            what = "the bundled clip, repeated"
    if len(ema) < n:
        ema = np.concatenate([ema] * int(np.ceil(n / len(ema))))
    return what, ema[:n]


def export_model(rev: str, folder: Path) -> Path:
    """The articulator model of git revision ``rev`` written into ``folder``; its scene path."""
    names = subprocess.run(["git", "-C", str(REPO), "ls-tree", "--name-only", f"{rev}:{MODEL_DIR}"],
                           capture_output=True, text=True, check=True).stdout.split()
    for name in names:
        if name.endswith(".xml"):
            blob = subprocess.run(["git", "-C", str(REPO), "show", f"{rev}:{MODEL_DIR}/{name}"],
                                  capture_output=True, check=True).stdout
            (folder / name).write_bytes(blob)
    return folder / "scene.xml"


def measure(scene, ema) -> dict:
    """CPU and wall seconds of each stage of fit + simulation of ``ema`` on the model ``scene``."""
    from artic_sim.articulator.calibrate import estimate_calibration
    from artic_sim.articulator.model import ArticulatorModel
    from artic_sim.evaluation.compare import muscle_controls
    from artic_sim.fit import fit_ema
    from artic_sim.fit.api import cached_fitter
    from artic_sim.physics.simulate import simulate

    model = ArticulatorModel.load(scene)
    cached_fitter(model)  # compile (or load) the frame terms once, outside the timing
    from artic_sim.fit import api

    api._FITTERS.clear()  # the timed run constructs its fitter from the on-disk cache
    out = {}
    c0, w0 = time.process_time(), time.perf_counter()
    cal = estimate_calibration(ema, model)
    c1, w1 = time.process_time(), time.perf_counter()
    cached_fitter(model)
    c2, w2 = time.process_time(), time.perf_counter()
    _, _, fit = fit_ema(model, ema, cal)
    controls = fit.controls if fit.controls is not None else muscle_controls(model.mj_model, fit.activations)
    c3, w3 = time.process_time(), time.perf_counter()
    sim = simulate(model, controls, qpos_init=fit.qpos[0], act_init=fit.activations[0])
    c4, w4 = time.process_time(), time.perf_counter()
    out["cpu_s"] = {"calibration": c1 - c0, "fitter": c2 - c1, "fit": c3 - c2, "simulation": c4 - c3, "total": c4 - c0}
    out["wall_s_total"] = w4 - w0
    out["speech_s"] = len(ema) / FRAME_RATE_HZ
    out["x_real_time"] = out["speech_s"] / out["cpu_s"]["total"]
    out["fit_ms_per_frame"] = 1000.0 * (c3 - c2) / len(ema)
    out["muscles"], out["joints"] = int(model.mj_model.nu), int(model.mj_model.nq)
    out["fit_residual_mean_mm"] = float(np.mean(fit.residual_mm))
    out["max_penetration_mm"] = 1000.0 * float(sim.max_contact_penetration_m)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--ema", help="EMA clip (.npy (T, 12) cm or EST .ema); default: see the docstring")
    ap.add_argument("--corpus", default=str(REPO / "corpora" / "multi2"))
    ap.add_argument("--articulator", help="articulator scene (default: the bundled model)")
    ap.add_argument("--baseline-rev", default=BASELINE_REV, help="git revision of the baseline model")
    ap.add_argument("--baseline-articulator", help="baseline scene instead of --baseline-rev")
    ap.add_argument("--json")
    args = ap.parse_args(argv)

    what, ema = input_ema(args)
    print(f"input: {what}; {len(ema)} frames = {len(ema) / FRAME_RATE_HZ:.1f} s; one core, CPU time")
    with tempfile.TemporaryDirectory() as tmp:
        base_scene = args.baseline_articulator or export_model(args.baseline_rev, Path(tmp))
        runs = {"baseline": measure(base_scene, ema), "current": measure(args.articulator, ema)}
    head = f"{'model':9s} {'muscles':>7s} {'calib s':>8s} {'fitter s':>8s} {'fit s':>7s} {'sim s':>7s} {'total s':>8s} {'wall s':>7s} {'x real time':>11s} {'ms/frame':>8s} {'res mm':>7s}"
    print(head)
    for name, r in runs.items():
        c = r["cpu_s"]
        print(f"{name:9s} {r['muscles']:7d} {c['calibration']:8.3f} {c['fitter']:8.3f} {c['fit']:7.2f} {c['simulation']:7.2f}"
              f" {c['total']:8.2f} {r['wall_s_total']:7.2f} {r['x_real_time']:11.2f} {r['fit_ms_per_frame']:8.3f} {r['fit_residual_mean_mm']:7.2f}")
    ratio = runs["current"]["cpu_s"]["total"] / runs["baseline"]["cpu_s"]["total"]
    print(f"current / baseline CPU time: {ratio:.2f} (baseline: {args.baseline_articulator or 'git ' + args.baseline_rev})")
    print(f"target >= 5x real time: {'met' if runs['current']['x_real_time'] >= 5.0 else 'NOT met'}")
    if args.json:
        from artic_sim.io.atomic import write_json

        write_json(args.json, {"input": what, "runs": runs, "current_over_baseline_cpu": ratio})
    return 0


if __name__ == "__main__":
    sys.exit(main())
