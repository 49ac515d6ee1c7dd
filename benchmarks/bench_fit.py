"""Fit time per frame (median, p95) and simulation speed as a multiple of real time.

On the bundled EMA clip (artic_sim/assets/examples/example_ema.npy; a model-made clip
when it is absent), on one core:

1. the activation fit with each solver: "gn" (reduced Gauss-Newton, the default), "ipopt"
   and "sqp" (sqpmethod + qrqp), with their residuals, so the choice is at equal residual;
   the baseline is IPOPT on the full NLP;
2. the MuJoCo simulation of the fitted activations (artic_sim.simulate);
3. fit + simulation as a multiple of real time (target: >= 5x, i.e. 200 frames of speech
   in <= 0.2 s), in CPU time (process_time: the shared machine's load inflates wall time);
   "gn-2"/"gn-1" cap the Gauss-Newton iterations per frame at 2/1.

    python3 benchmarks/bench_fit.py [--frames N] [--baseline-frames N]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # one core

import argparse  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402


def _clip(model, n_frames):
    from artic_sim.compare import model_made_ema
    from artic_sim.resources import examples_dir

    path = examples_dir() / "example_ema.npy"
    if path.exists():
        from artic_sim.data.ema import read_ema_cm

        ema = read_ema_cm(path)
        return f"bundled {path.name}", ema[:n_frames] if n_frames else ema, None
    ema, cal = model_made_ema(model, n_frames=n_frames or 400, seed=0)
    return "model-made (no bundled clip)", ema, cal


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=0, help="frames of the clip to use (0: all; model-made: 400)")
    parser.add_argument("--baseline-frames", type=int, default=100, help="frames for the slower IPOPT/SQP runs")
    args = parser.parse_args()

    from artic_sim.calibrate import estimate_calibration
    from artic_sim.compare import coil_rmse_mm
    from artic_sim.fit import ActivationFitter, initial_postures
    from artic_sim.model import ArticulatorModel
    from artic_sim.simulate import simulate

    model = ArticulatorModel.load()
    name, ema, cal = _clip(model, args.frames)
    if cal is None:
        cal = estimate_calibration(ema, model)
    targets = cal.ema_to_model_m(ema)
    start = initial_postures(model, ema, cal.rest_ema_cm)
    n = ema.shape[0]
    print(f"clip: {name}, {n} frames ({n / 200:.2f} s of speech); {model.n_muscles} muscles, nq {model.nq}; one core")

    results = {}
    variants = {"gn": ("gn", None), "gn-2": ("gn", 2), "gn-1": ("gn", 1), "ipopt": ("ipopt", None), "sqp": ("sqp", None)}
    for label, (solver, budget) in variants.items():
        frames = n if solver == "gn" else min(n, args.baseline_frames)
        t0 = time.perf_counter()
        fitter = ActivationFitter(model.mj_model, model.coil_site_ids, solver=solver, gn_budget=budget)
        fitter.fit(targets[:2], initial_qpos=start[:2] if start is not None else None)  # build/compile/warm up
        build_s = time.perf_counter() - t0
        t0, c0 = time.perf_counter(), time.process_time()
        res = fitter.fit(targets[:frames], initial_qpos=None if start is None else start[:frames])
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        tpf = res.time_per_frame_s
        results[label] = (res, cpu / frames)
        extra = f", {fitter.n_fallbacks} IPOPT fallbacks" if solver == "gn" else ""
        print(
            f"fit {label:>5} ({frames} frames): wall median {np.median(tpf) * 1e3:7.2f} ms/frame, "
            f"p95 {np.percentile(tpf, 95) * 1e3:7.2f} ms; CPU mean {cpu / frames * 1e3:7.2f} ms/frame; "
            f"residual mean {res.residual_mm.mean():.4f} mm, max {res.residual_mm.max():.4f} mm; "
            f"iterations median {np.median(res.iterations):.0f}; success {res.success.mean():.2f}{extra}; "
            f"build {build_s:.1f} s"
        )
    gn, gn_tpf = results["gn"]
    k = min(n, args.baseline_frames)
    for label in ("gn-2", "gn-1", "ipopt", "sqp"):
        res, tpf = results[label]
        diff = res.residual_mm[:k] - gn.residual_mm[:k]
        print(f"  gn vs {label}: {tpf / gn_tpf:.2f}x the CPU time per frame; residual difference "
              f"mean {diff.mean():+.4f} mm, max |.| {np.abs(diff).max():.4f} mm (first {k} frames)")

    close = [lb for lb in ("gn", "gn-2", "gn-1") if results[lb][0].residual_mm.mean() <= gn.residual_mm.mean() + 0.01]
    fast_label = min(close, key=lambda lb: results[lb][1])  # least CPU per frame within 0.01 mm
    fast, fast_tpf = results[fast_label]
    controls = fast.controls
    t0, c0 = time.perf_counter(), time.process_time()
    sim = simulate(model, controls, qpos_init=fast.qpos[0], act_init=fast.activations[0])
    sim_s = time.process_time() - c0
    speech_s = n / 200.0
    fit_s = fast_tpf * n
    print(f"least CPU time within 0.01 mm of the converged mean residual: {fast_label}")
    rmse = coil_rmse_mm(sim.coil_positions_m, targets)
    print(f"simulation: {sim_s:.3f} s CPU for {speech_s:.2f} s of speech = {speech_s / sim_s:.1f}x real time "
          f"({sim.substeps} steps per frame); simulated coil RMSE mm: "
          + " ".join(f"{v:.2f}" for v in rmse))
    total = fit_s + sim_s
    print(f"fit ({fast_label}) + simulation: {total:.3f} s CPU for {speech_s:.2f} s of speech = {speech_s / total:.2f}x real time "
          f"(target >= 5x; baseline IPOPT fit + simulation: {speech_s / (results['ipopt'][1] * n + sim_s):.2f}x)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
