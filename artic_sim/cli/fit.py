"""``artic fit EMA.npy --out DIR [--calibration C.json]``: muscle activations per frame from EMA."""

from __future__ import annotations

HELP = "fit muscle activations (and postures) of the articulator model to an EMA clip (T, 12) cm"


def add_arguments(parser) -> None:
    parser.add_argument("ema", metavar="EMA.npy", help="EMA clip (T, 12) cm at 200 Hz (.npy, or EST .ema)")
    parser.add_argument("--out", required=True, metavar="DIR", help="output folder")
    parser.add_argument("--calibration", default=None, metavar="C.json",
                        help="EMA-to-model calibration (default: estimated from the clip)")
    parser.add_argument("--articulator", default=None, metavar="SCENE.xml", help="articulator model MJCF (default: bundled)")
    parser.add_argument("--geometry", action="store_true",
                        help="also fit the speaker's anatomical scales (vocal tract, tongue, lips) to the EMA and "
                             "fit the scaled model (artic_sim.articulator.geometry; off by default: docs/physics.md); "
                             "a --calibration made this way brings its scales along")
    parser.add_argument("--solver", default="gn", choices=["gn", "ipopt"],
                        help="gn: reduced Gauss-Newton with IPOPT fallback (default, ~10x faster); "
                             "ipopt: IPOPT on the full NLP (slower, can find better local optima)")
    from artic_sim.fit.problem import TIED_SCALE, W_EFFORT, W_SMOOTH  # (no CasADi: help stays light)

    tied = f"the lips' weight; the tongue and jaw get {TIED_SCALE:g} times it (default %(default)g)"
    parser.add_argument("--w-effort", type=float, default=W_EFFORT,
                        help=f"weight of |a|^2 (mm^2 per unit activation^2): {tied}")
    parser.add_argument("--w-smooth", type=float, default=W_SMOOTH, help=f"weight of |a - a_prev|^2: {tied}")
    parser.add_argument("--unreachable-mm", type=float, default=5.0,
                        help="flag frames whose largest coil error exceeds this (mm)")
    parser.add_argument("--quasi-static", action="store_true",
                        help="balance without the damping and inertia of the previous frames")
    parser.add_argument("--force", action="store_true", help="overwrite existing outputs in DIR")


def run(args) -> int:
    from pathlib import Path

    from artic_sim.errors import OutputError

    out = Path(args.out)
    if (out / "summary.json").exists() and not args.force:
        raise OutputError("already holds a fit (use --force to overwrite)", out)
    if out.exists() and not out.is_dir():
        raise OutputError("exists and is not a folder", out)

    from artic_sim.articulator.calibrate import Calibration
    from artic_sim.io.ema import read_ema_cm
    from artic_sim.fit import fit_ema, save_fit
    from artic_sim.articulator.model import ArticulatorModel

    ema = read_ema_cm(args.ema)
    model = ArticulatorModel.load(args.articulator)
    from artic_sim.articulator.geometry import model_for_calibration

    calibration = Calibration.load(args.calibration) if args.calibration else None
    model, calibration = model_for_calibration(ema, model, calibration, geometry=args.geometry)
    calibration, _, result = fit_ema(
        model,
        ema,
        calibration,
        solver=args.solver,
        w_effort=args.w_effort,
        w_smooth=args.w_smooth,
        unreachable_mm=args.unreachable_mm,
        dynamic=not args.quasi_static,
    )
    summary = save_fit(out, result, {"ema": str(args.ema)})
    if not args.calibration:
        calibration.save(out / "calibration.json")
    worst = max(v["p95_mm"] for v in summary["residual_mm"].values())
    t = summary["time_per_frame_s"]
    print(
        f"{out}: {summary['frames']} frames, {len(result.muscle_names) or result.activations.shape[1]} muscles; "
        f"worst coil p95 residual {worst:.3f} mm; {summary['unreachable_frames']} frames flagged unreachable; "
        f"{t['median'] * 1e3:.2f} ms per frame (median)"
    )
    return 0
