"""``artic compare EMA.npy --out DIR``: the analytic (Eqs. 4-6) path vs the physics path."""

from __future__ import annotations

HELP = "compare the analytic (Eqs. 4-6) and physics (fit + MuJoCo) paths on an EMA clip: JSON + plot"


def add_arguments(parser) -> None:
    parser.add_argument("ema", metavar="EMA.npy", help="EMA clip (T, 12) cm at 200 Hz (.npy, or EST .ema)")
    parser.add_argument("--out", required=True, metavar="DIR", help="output folder (comparison.json, comparison.png)")
    parser.add_argument("--calibration", default=None, metavar="C.json",
                        help="EMA-to-model calibration (default: estimated from the clip)")
    parser.add_argument("--articulator", default=None, metavar="SCENE.xml", help="articulator model MJCF (default: bundled)")
    parser.add_argument("--geometry", action="store_true",
                        help="also fit the speaker's anatomical scales (vocal tract, tongue, lips) to the EMA and "
                             "fit the scaled model (artic_sim.articulator.geometry; off by default: docs/physics.md); "
                             "a --calibration made this way brings its scales along")
    parser.add_argument("--solver", default="gn", choices=["gn", "ipopt"], help="fit solver (see artic fit --help)")
    parser.add_argument("--force", action="store_true", help="overwrite an existing comparison in DIR")


def run(args) -> int:
    from pathlib import Path

    from artic_sim.errors import OutputError

    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise OutputError("exists and is not a folder", out)
    if (out / "comparison.json").exists() and not args.force:
        raise OutputError("already holds a comparison (use --force to overwrite)", out)

    from artic_sim.articulator.calibrate import Calibration
    from artic_sim.evaluation.compare import compare_paths, plot_comparison, save_report
    from artic_sim.io.ema import read_ema_cm
    from artic_sim.articulator.model import ArticulatorModel

    ema = read_ema_cm(args.ema)
    model = ArticulatorModel.load(args.articulator)
    from artic_sim.articulator.geometry import model_for_calibration

    calibration = Calibration.load(args.calibration) if args.calibration else None
    model, calibration = model_for_calibration(ema, model, calibration, geometry=args.geometry)
    report, arrays = compare_paths(model, ema, calibration, solver=args.solver)
    report["ema"] = str(args.ema)
    out.mkdir(parents=True, exist_ok=True)
    plot_comparison(out / "comparison.png", arrays, report)
    save_report(out / "comparison.json", report)
    for name, p in report["paths"].items():
        rmse = " ".join(f"{c} {v:.2f}" for c, v in p["coil_rmse_mm"].items())
        print(f"{name:>8}: coil RMSE mm [{rmse}], Obj {p['obj_lip_score']:.2f}, "
              f"jerk {p['rms_jerk_m_s3']:.1f} m/s^3, max penetration {p['max_penetration_mm']:.2f} mm")
    print(f"physics better on {len(report['physics_better_on_coils'])}/6 coils; "
          f"Obj at least analytic: {report['physics_obj_at_least_analytic']}; wrote {out}")
    return 0
