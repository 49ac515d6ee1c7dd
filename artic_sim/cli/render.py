"""``artic render``: a video (or one PNG) of a sim-animate run, a qpos file or the rest posture."""

from __future__ import annotations

HELP = ("render a sim-animate run, a (T, nq) qpos .npy or the home posture to MP4 / PNG, or "
        "export it as glTF (.glb) or a viewer page (.html)")


def add_arguments(parser) -> None:
    parser.add_argument("source", metavar="SOURCE",
                        help="a sim-animate output folder, a (T, nq) qpos .npy at 200 Hz, "
                             "or 'home' (the rest posture)")
    parser.add_argument("--out", metavar="FILE", required=True,
                        help="output .mp4, or .png with --frame (or for 'home'); .glb: the "
                             "meshes and their motion as glTF 2.0; .html: a self-contained "
                             "page playing them with the speech")
    parser.add_argument("--controls", choices=("physics", "analytic", "both"),
                        default="physics", help="which trajectory of a run folder to draw")
    parser.add_argument("--views", default="midsagittal,three_quarter",
                        help="comma-separated views: midsagittal, three_quarter, front, side")
    parser.add_argument("--frame", type=int, metavar="K",
                        help="write only frame K (200 Hz index) as a PNG")
    parser.add_argument("--fps", type=float, default=30.0, help="video frame rate (default 30)")
    parser.add_argument("--size", metavar="WxH",
                        help="frame size (default: 480 x 480 per view and row)")
    parser.add_argument("--audio", metavar="WAV", help="speech to mux into the video "
                        "(default for a sim-animate folder: the run's audio, when it is there)")
    parser.add_argument("--png-frames", metavar="DIR", help="also write every frame as PNG")
    parser.add_argument("--antialias", type=int, default=4, choices=(0, 2, 4, 8),
                        metavar="SAMPLES", help="multisample anti-aliasing (default 4, 0 = off)")
    parser.add_argument("--articulator", metavar="XML",
                        help="MJCF scene (default: models_xml/articulators/scene.xml)")
    parser.add_argument("--force", action="store_true", help="replace an existing output")


def _qpos_rows(args, articulator):
    from pathlib import Path

    import numpy as np

    from artic_sim.errors import DataError
    from artic_sim.io.arrays import check_frames, load_npy

    src = Path(args.source)
    targets = None
    if args.source == "home":
        return {"home": articulator.home_qpos[None, :]}, None
    if src.is_dir():
        path = src / "trajectories.npz"
        if not path.is_file():
            raise DataError("no trajectories.npz: not a sim-animate output folder", src)
        z = np.load(path, allow_pickle=False)
        wanted = ["physics", "analytic"] if args.controls == "both" else [args.controls]
        rows = {}
        for name in wanted:
            if f"qpos_{name}" not in z.files:
                raise DataError(f"has no qpos_{name} trajectory (run sim-animate with "
                                f"--controls {name} or both)", path)
            rows[name] = np.asarray(z[f"qpos_{name}"], dtype=np.float64)
        if "targets_m" in z.files:
            targets = np.asarray(z["targets_m"], dtype=np.float64)
        return rows, targets
    if src.suffix.lower() == ".npy":
        q = check_frames(load_npy(src, "qpos"), articulator.nq, "qpos frames", src)
        return {"qpos": q}, None
    raise DataError("expected a sim-animate folder, a qpos .npy or 'home'", src)


def _run_audio(source):
    """The speech a sim-animate folder was made from (its report.json's "audio"), or None
    (not a run folder, no audio, or the file is no longer there: a note says so)."""
    import json
    import sys
    from pathlib import Path

    report = Path(source) / "report.json"
    if not report.is_file():
        return None
    try:
        audio = json.loads(report.read_text()).get("audio")
    except (OSError, ValueError, AttributeError):
        return None
    if not audio:
        return None
    if not Path(audio).is_file():
        print(f"note: the run's audio {audio} is not there; the video has no sound",
              file=sys.stderr)
        return None
    return Path(audio)


def _export(args, out, articulator, rows, audio, targets) -> int:
    """``out`` = a .glb of the trajectories (and coil targets), or a .html page playing them
    with ``audio``."""
    from pathlib import Path

    from artic_sim.render.gltf import write_animation_glb
    from artic_sim.render.viewer_page import write_viewer

    if out.suffix.lower() == ".glb":
        s = write_animation_glb(out, articulator, rows, fps=args.fps, targets_m=targets)
    else:
        from artic_sim.render.gltf import animation_gltf, glb_bytes

        doc, binary, s = animation_gltf(articulator, rows, fps=args.fps, targets_m=targets)
        write_viewer(out, glb_bytes(doc, binary), audio, Path(args.source).name)
    print(f"wrote {out}: {s.frames} frames at {args.fps:g} fps ({s.duration_s:.2f} s), "
          f"{', '.join(s.animations)}")
    return 0


def _still(args, out, articulator, rows, targets, views, size, audio) -> int:
    """Frame ``--frame`` K (200 Hz) of the rows, laid out as the video's frames
    (``artic_sim.render.layout``), written as one PNG."""
    from artic_sim.errors import DataError
    from artic_sim.render.frames import make_layout
    from artic_sim.render.layout import Panels
    from artic_sim.render.video import write_png
    from artic_sim.run.pipeline import panel_layout

    if out.suffix.lower() != ".png":
        raise DataError("a single frame is written as .png", out)
    k = 0 if args.frame is None else args.frame
    n = len(next(iter(rows.values())))
    if not 0 <= k < n:
        raise DataError(f"frame {k} is outside 0 .. {n - 1}", args.source)
    pw, ph = panel_layout(size, len(rows), len(views))
    layout = make_layout(pw * len(views), ph * len(rows), views, list(rows), audio)
    strip = None
    if layout.strip is not None:
        from artic_sim.render.strip import speech_strip

        strip = speech_strip(audio, n / 200.0, layout.strip.w, layout.strip.h).at(k / 200.0)
    panels = Panels(articulator, layout, msaa_samples=args.antialias)
    try:
        frame = panels.draw([q[k] for q in rows.values()],
                            None if targets is None else targets[k], strip)
    finally:
        panels.close()
    write_png(out, frame)
    print(f"wrote {out}")
    return 0


def run(args) -> int:
    from artic_sim.errors import DataError
    from artic_sim.io.atomic import check_output
    from artic_sim.articulator.model import ArticulatorModel
    from artic_sim.run.pipeline import parse_size, render_stage

    out = check_output(args.out, args.force)
    views = tuple(v.strip() for v in args.views.split(",") if v.strip())
    size = None if args.size is None else parse_size(args.size)
    articulator = ArticulatorModel.load(args.articulator)
    rows, targets = _qpos_rows(args, articulator)
    audio = args.audio if args.audio is not None else _run_audio(args.source)
    if args.frame is not None or args.source == "home":
        return _still(args, out, articulator, rows, targets, views, size, audio)
    if out.suffix.lower() in (".glb", ".html"):
        return _export(args, out, articulator, rows, audio, targets)
    if out.suffix.lower() != ".mp4":
        raise DataError("the video is written as .mp4 (or exported as .glb or .html)", out)
    n_video = render_stage(articulator, rows, out, fps=args.fps, size=size,
                           audio_path=audio, targets_m=targets, png_dir=args.png_frames,
                           views=views, msaa_samples=args.antialias)
    n = len(next(iter(rows.values())))
    print(f"wrote {out}: {n_video} frames at {args.fps:g} fps ({n / 200.0:.2f} s)")
    return 0
