"""``artic calibrate EMA.npy [EMA2.npy ...] --out C.json``: per-speaker EMA -> model transform."""

from __future__ import annotations

import argparse

HELP = "estimate a speaker's similarity transform EMA (cm) -> model frame (m) from rest frames; JSON"


def add_arguments(parser) -> None:
    parser.add_argument("ema", nargs="+", metavar="EMA", help="(T, 12) cm EMA clips of one speaker (.npy or .ema)")
    parser.add_argument("--out", required=True, metavar="C.json", help="calibration JSON")
    parser.add_argument("--articulator", default=None, metavar="SCENE.xml", help="articulator model MJCF (default: bundled)")
    from artic_sim.articulator.calibrate import REST_FRACTION

    parser.add_argument("--rest-fraction", type=float, default=REST_FRACTION,
                        help="fraction of frames in the densest cluster averaged into the rest posture")
    parser.add_argument("--speaker", default="", help="speaker name stored in the JSON")
    parser.add_argument("--per-coil-offsets", action=argparse.BooleanOptionalAction, default=True,
                        help="map the rest posture exactly onto the model's rest coils (per-coil offsets; "
                             "default on, --no-per-coil-offsets: a pure similarity)")
    parser.add_argument("--group-scales", action=argparse.BooleanOptionalAction, default=True,
                        help="one scale per articulator group (lips and jaw, tongue), with the per-coil offsets "
                             "(default on; --no-group-scales: one scale)")
    parser.add_argument("--workspace", type=int, default=0, metavar="N",
                        help="also sample N model postures and store/print each coil's data range vs the model's")
    parser.add_argument("--force", action="store_true", help="overwrite C.json if it exists")


def run(args) -> int:
    import numpy as np

    from artic_sim.articulator.calibrate import estimate_calibration
    from artic_sim.io.ema import read_ema_cm
    from artic_sim.io.atomic import check_output
    from artic_sim.articulator.model import ArticulatorModel

    out = check_output(args.out, args.force)
    ema = np.concatenate([read_ema_cm(p) for p in args.ema], axis=0)
    model = ArticulatorModel.load(args.articulator)
    workspace = model.reachable_coil_positions_m(args.workspace) if args.workspace > 0 else None
    cal = estimate_calibration(ema, model, rest_fraction=args.rest_fraction, speaker=args.speaker,
                               per_coil_offsets=args.per_coil_offsets, group_scales=args.group_scales,
                               model_workspace_m=workspace)
    cal.save(out)
    print(f"{out}: scale {cal.scale_m_per_cm * 100:.3f} (model m per EMA m), rotation "
          f"{np.degrees(cal.rotation_rad):.2f} deg, rest residual {1000 * cal.rms_rest_residual_m:.2f} mm "
          f"({ema.shape[0]} frames)")
    if workspace is not None:
        from artic_sim.conventions import COILS

        data, reach = cal.coil_range_m["data"], cal.coil_range_m["model"]
        print("coil range (5-95 %), data mapped to the model vs the model's workspace, mm: " + ", ".join(
            f"{c} {1000 * d:.1f}/{1000 * r:.1f}" for c, d, r in zip(COILS, data, reach)))
    return 0
