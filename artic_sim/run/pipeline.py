"""The ``sim-animate`` stages, each a function from arrays to arrays, and the run that chains them.

    features (wav) -> inversion -> calibration -> analytic controls -> fit -> simulation
    -> rendering -> report

Every stage is timed (:class:`StageTimer`); :func:`animate` writes all outputs into a
temporary folder next to the destination and moves it into place only at the end, so a
failed or interrupted run leaves no output folder behind.
"""

from __future__ import annotations

import os
import shutil
import sys
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from artic_sim.conventions import FRAME_RATE_HZ, N_EMA, VIDEO_FPS, VIEWS
from artic_sim.io.ema import read_ema_cm
from artic_sim.errors import DataError, OutputError

CONTROLS = ("physics", "analytic", "both")
STAGES = ("features", "setup", "inversion", "calibration", "analytic", "fit", "simulation",
          "export", "rendering", "report")


# --------------------------------------------------------------------------- timing
class StageTimer:
    """Wall-clock seconds per stage, with one tqdm progress bar per stage."""

    def __init__(self, progress: bool = True, stream=None):
        self.seconds: dict[str, float] = {}
        self.progress_bars = progress
        self.stream = sys.stderr if stream is None else stream

    @contextmanager
    def stage(self, name: str, total: Optional[int] = None, unit: str = "it",
              show: bool = True):
        """Time the block; yields a tqdm bar (``update(n)``) of ``total`` steps (1 if None).

        ``show=False``: time it (added to the stage's seconds) without a bar of its own."""
        if self.progress_bars and show:
            from tqdm import tqdm

            bar = tqdm(total=1 if total is None else total, desc=f"{name:>11}", unit=unit,
                       file=self.stream, leave=True,
                       bar_format="{desc}: {percentage:3.0f}%|{bar:24}| {n_fmt}/{total_fmt} "
                                  "[{elapsed}]")
        else:  # no bar: tqdm is not even imported (--quiet)
            bar = _NoBar()
        t0 = time.perf_counter()
        try:
            yield bar
            if total is None:
                bar.update(1)
        finally:
            self.seconds[name] = self.seconds.get(name, 0.0) + time.perf_counter() - t0
            bar.close()

    @contextmanager
    def progress(self, name: str, total: int, unit: str = "it"):
        """A progress bar of ``total`` steps for work timed by other stages (none: --quiet)."""
        if not self.progress_bars:
            yield _NoBar()
            return
        from tqdm import tqdm

        bar = tqdm(total=total, desc=f"{name:>11}", unit=unit, file=self.stream, leave=True,
                   bar_format="{desc}: {percentage:3.0f}%|{bar:24}| {n_fmt}/{total_fmt} "
                              "[{elapsed}]")
        try:
            yield bar
        finally:
            bar.close()

    @property
    def total_s(self) -> float:
        return float(sum(self.seconds.values()))


class _NoBar:
    """The part of a tqdm bar the stages use, doing nothing."""

    def update(self, n: int = 1) -> None:
        pass

    def reset(self, total: Optional[int] = None) -> None:
        pass

    def close(self) -> None:
        pass


# --------------------------------------------------------------------------- stages
def features_stage(in_path, model_dir=None) -> np.ndarray:
    """Features for the inversion network ``model_dir`` (None: the bundled default) from
    audio (analysed as the network's config says) or a .npy (validated); DataError if bad."""
    from artic_sim.inversion.predict import read_input_features

    return read_input_features(in_path, model_dir)


def load_inversion(model_dir=None):
    """The inversion model (None = the bundled default); ModelError if missing or broken."""
    from artic_sim.inversion.predict import load_model

    return load_model(model_dir)


def inversion_stage(inversion_model, features: np.ndarray) -> np.ndarray:
    """Predicted EMA (T, 12) cm from features (T, 41)."""
    ema = np.asarray(inversion_model.predict_ema_cm(features), dtype=np.float32)
    if ema.shape != (len(features), N_EMA) or not np.all(np.isfinite(ema)):
        raise DataError(f"the inversion returned {ema.shape} or non-finite values for "
                        f"{len(features)} frames")
    return ema


def calibration_stage(ema_cm: np.ndarray, articulator):
    """(Calibration, coil targets (T, 6, 3) m in the model frame) for predicted EMA (T, 12)."""
    from artic_sim.articulator.calibrate import estimate_calibration

    calibration = estimate_calibration(ema_cm, articulator)
    return calibration, np.asarray(calibration.ema_to_model_m(ema_cm), dtype=np.float64)


def analytic_stage(ema_cm: np.ndarray, articulator, calibration):
    """The paper's Eqs. 4-6: (controls (T, 3) = oos, zt, jaw_rad; posed qpos (T, nq))."""
    from artic_sim.articulator import analytic

    geometry = analytic.AnalyticGeometry.from_model(articulator)
    rest = getattr(calibration, "rest_ema_cm", None)
    controls = np.asarray(analytic.analytic_controls(
        ema_cm, geometry, None if rest is None else np.asarray(rest, dtype=np.float64)))
    qpos = np.asarray(analytic.pose_analytic(articulator, controls), dtype=np.float64)
    return controls, qpos


def fit_stage(articulator, targets_m: np.ndarray, initial_qpos: Optional[np.ndarray] = None,
              on_frame=None, carry=None):
    """Muscle activations fitted to the targets (T, 6, 3) m: a ``FitResult``
    (``on_frame(k, activations, qpos)`` after each frame: see ``fit_activations``); with
    ``carry`` (an ``artic_sim.run.chunked_fit.BlockFit``), the next block of a long input,
    warm-started from the block before: a ``FitBlock``."""
    if carry is not None:
        return carry.fit(targets_m, initial_qpos, on_frame)
    from artic_sim.fit import fit_activations

    return fit_activations(articulator, targets_m, initial_qpos=initial_qpos, on_frame=on_frame)


def simulation_stage(articulator, activations: np.ndarray,
                     qpos_init: Optional[np.ndarray] = None,
                     act_init: Optional[np.ndarray] = None):
    """The forward MuJoCo run of activations (T, M): a ``SimulationResult``.

    Started at ``qpos_init`` (nq,) with muscle state ``act_init`` (M,) when given (the
    pipeline starts it at the fit's first frame, so there is no start-up transient)."""
    from artic_sim.physics.simulate import simulate

    return simulate(articulator, activations, frame_rate_hz=FRAME_RATE_HZ,
                    qpos_init=qpos_init, act_init=act_init)


def parse_size(text: str) -> tuple[int, int]:
    """'640x480' -> (640, 480); DataError for anything else."""
    try:
        w, h = (int(v) for v in str(text).lower().split("x"))
    except ValueError:
        raise DataError(f"size must look like 640x480, got {text!r}") from None
    if w < 32 or h < 32 or w > 8192 or h > 8192:
        raise DataError(f"size {w}x{h} is out of range (32 .. 8192 pixels a side)")
    return w, h


def panel_layout(size: Optional[tuple[int, int]], n_rows: int, n_views: int
                 ) -> tuple[int, int]:
    """Panel (view) size (w, h) in pixels for a frame of ``size`` (None: 480 x 480 panels)."""
    if size is None:
        return 480, 480
    w, h = size
    pw, ph = w // n_views, h // n_rows
    pw -= pw % 2
    ph -= ph % 2
    if pw < 16 or ph < 16:
        raise DataError(f"size {w}x{h} is too small for {n_rows} x {n_views} panels")
    return pw, ph


def render_stage(articulator, qpos_rows: dict, out_path, *, fps: float = VIDEO_FPS,
                 size: Optional[tuple[int, int]] = None, audio_path=None,
                 targets_m: Optional[np.ndarray] = None, png_dir=None,
                 views: Sequence[str] = ("midsagittal", "three_quarter"), msaa_samples: int = 4,
                 bar=None, processes: Optional[int] = 1, workers: Optional[str] = None) -> int:
    """Render trajectories to an MP4 (and optionally PNG frames).

    Args:
        qpos_rows: {label: qpos (T, nq) at 200 Hz}; one row of views per label (e.g.
            physics above analytic), each panel labelled.
        out_path: the .mp4 to write (None: no video, PNGs only).
        fps, size: frame rate and whole-frame size (w, h) (None: 480 x 480 per panel).
        audio_path: speech to mux in, or None.
        targets_m: coil targets (T, 6, 3) m drawn as green markers, or None.
        png_dir: write every frame as PNG there too, or None.
        msaa_samples: anti-aliasing samples (0 = off: about 3x faster on a CPU rasteriser).
        bar: a tqdm bar to advance per video frame.
        processes: 1 = one renderer draws every frame; 2 = a helper worker with a
            renderer of its own draws every other frame; None = 2 on 2+ CPUs
            (``artic_sim.render.frames.VideoFrames``).
        workers: the helper's kind ("fork", "thread"; None: ``artic_sim.run.workers``).
    Returns the number of video frames.
    """
    spec = video_spec(list(qpos_rows), out_path, size=size, fps=fps, audio_path=audio_path,
                      png_dir=png_dir, views=views, msaa_samples=msaa_samples,
                      processes=processes, helper_kind=workers)
    from artic_sim.run.video_job import VideoJob

    return render_video(VideoJob(articulator, spec, kind="serial"), articulator, qpos_rows,
                        targets_m, bar)


def video_spec(labels: Sequence[str], out_path, *, size, fps, audio_path, png_dir, views,
               msaa_samples, processes, helper_kind=None):
    """The ``artic_sim.run.video_job.VideoSpec`` of a run: ``size`` (w, h) of the whole frame
    (None: 480 x 480 per panel) split into one panel per view and label."""
    from artic_sim.run.video_job import VideoSpec

    pw, ph = panel_layout(size, len(labels), len(views))
    return VideoSpec(None if out_path is None else Path(out_path), tuple(labels), pw, ph,
                     float(fps), None if audio_path is None else Path(audio_path),
                     None if png_dir is None else Path(png_dir), tuple(views),
                     int(msaa_samples), processes, helper_kind)


def render_video(job, articulator, qpos_rows: dict, targets_m: Optional[np.ndarray],
                 bar=None) -> int:
    """The trajectories {label: qpos (T, nq) at 200 Hz} and targets (T, 6, 3) m (or None)
    resampled to the job's frame rate and rendered by ``job`` (a ``VideoJob``); returns the
    number of video frames."""
    from artic_sim.render.meshes import mj_model_of
    from artic_sim.render.frames import resample_qpos
    from artic_sim.render.video import resample_frames

    mj_model = mj_model_of(articulator)
    fps = job.spec.fps
    rows = {k: resample_qpos(mj_model, q, FRAME_RATE_HZ, fps) for k, q in qpos_rows.items()}
    targets = None if targets_m is None else resample_frames(targets_m, FRAME_RATE_HZ, fps)
    return job.render(rows, targets, bar)


def lip_score(reference_cm: np.ndarray, synthetic_cm: np.ndarray) -> float:
    """Obj (Eqs. 8-9) of synthetic against measured EMA (both (T, 12) cm, same T).

    The openings at natural closure, h_r0 and h_s0, are taken as each utterance's 5th
    percentile of the lip opening (its most closed frames).
    """
    from artic_sim.evaluation.metrics import lip_opening, obj_lip_score

    n = min(len(reference_cm), len(synthetic_cm))
    hr, hs = lip_opening(reference_cm[:n]), lip_opening(synthetic_cm[:n])
    return obj_lip_score(hr, hs, float(np.percentile(hr, 5)), float(np.percentile(hs, 5)))


PLOT_NAMES = ("coil_trajectories.svg", "activations.svg")


def save_plots(folder, times_s: np.ndarray, ema_pred_cm: np.ndarray,
               ema_sim_cm: dict, activations: Optional[np.ndarray],
               muscle_names: Sequence[str], reference_cm: Optional[np.ndarray] = None) -> list:
    """coil_trajectories.svg (12 channels, cm: inverted, measured, simulated) and
    activations.svg (heat map, muscles x time) in ``folder``; returns the paths written.
    Vector figures written directly (``artic_sim.evaluation.plots``): a few milliseconds, no plotting
    library to import."""
    from artic_sim.evaluation import plots

    folder = Path(folder)
    written = [plots.write_svg(folder / PLOT_NAMES[0], plots.coil_trajectories_svg(
        times_s, ema_pred_cm, ema_sim_cm, reference_cm))]
    if activations is not None:
        written.append(plots.write_svg(folder / PLOT_NAMES[1], plots.activations_svg(
            times_s, activations, muscle_names)))
    return written


@dataclass
class AnimateOptions:
    """What ``sim-animate`` does. Sizes in pixels, rates in Hz / frames per second."""

    controls: str = "physics"
    model_dir: Optional[Path] = None  # inversion model folder (None: bundled default)
    articulator_path: Optional[Path] = None  # MJCF scene (None: models_xml/articulators)
    audio_path: Optional[Path] = None
    reference_path: Optional[Path] = None
    fps: float = VIDEO_FPS
    size: Optional[tuple[int, int]] = None
    video: bool = True
    png_frames: bool = False
    plots: bool = True  # coil_trajectories.svg and activations.svg
    gltf: bool = False  # animation.glb and viewer.html (artic_sim.render.viewer_page)
    msaa_samples: int = 4
    # 1, 2 (a helper worker renders every other video frame) or None: 2 on 2+ CPUs
    render_processes: Optional[int] = None
    # "serial", "thread" or "fork" for every background worker (the video's set-up and
    # rendering, its helper, the simulation beside the fit); None: the measured defaults,
    # artic_sim.run.workers.DEFAULT_KINDS; "serial": none (the simulation after the fit)
    workers: Optional[str] = None
    views: tuple = ("midsagittal", "three_quarter")
    force: bool = False
    progress: bool = True
    # frames per block (artic_sim.run.blocks); None or 0: the whole input as one block
    block_frames: Optional[int] = 6000


@dataclass
class AnimateResult:
    out_dir: Path
    report: dict
    outputs: list = field(default_factory=list)


def _check_output_dir(out_dir: Path, force: bool) -> None:
    """OutputError unless ``out_dir`` can be written (absent, or present with --force)."""
    if out_dir.exists() and not force:
        raise OutputError("output folder already exists (use --force to replace it)", out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise OutputError("output path exists and is not a folder", out_dir)
    parent = out_dir.parent
    for p in (parent, *parent.parents):
        if p.exists():
            if not p.is_dir():
                raise OutputError("cannot create the output folder: a file is in the way", p)
            if not os.access(p, os.W_OK | os.X_OK):
                raise OutputError("output folder is not writable", out_dir)
            break


def _make_parents(out_dir: Path) -> list:
    """Create the missing folders above ``out_dir``; returns them (deepest first)."""
    missing = []
    for p in (out_dir.parent, *out_dir.parent.parents):
        if p.exists():
            break
        missing.append(p)
    try:
        out_dir.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"cannot create the output folder: {exc.strerror or exc}",
                          out_dir) from None
    return missing


def _remove_empty(folders: list) -> None:
    for p in folders:  # deepest first
        try:
            p.rmdir()
        except OSError:
            pass


def _tmp_dir_of(out_dir: Path) -> Path:
    return out_dir.parent / f".{out_dir.name}.tmp-{os.getpid()}"


def _make_tmp_dir(out_dir: Path) -> Path:
    tmp = _tmp_dir_of(out_dir)
    if tmp.exists():
        shutil.rmtree(tmp)
    try:
        tmp.mkdir()
    except OSError as exc:
        raise OutputError(f"cannot create the output folder: {exc.strerror or exc}",
                          out_dir) from None
    return tmp


def _coils_to_ema(calibration, coils_m: np.ndarray) -> np.ndarray:
    return np.asarray(calibration.model_to_ema_cm(coils_m), dtype=np.float64)


def _coil_positions_of_qpos(articulator, qpos: np.ndarray) -> np.ndarray:
    return np.asarray(articulator.coil_positions_at_m(qpos), dtype=np.float64)


def animate(in_path, out_dir, options: Optional[AnimateOptions] = None) -> AnimateResult:
    """Run every stage on ``in_path`` (a (T, D) features .npy or audio) and write ``out_dir``.

    The input goes through the stages a block of ``options.block_frames`` frames at a time
    (``artic_sim.run.blocks``): memory does not grow with its length. The output checks come
    before any work; outputs go to a temporary folder that replaces ``out_dir`` at the end.
    With video, the video's set-up runs in a background worker started before the features
    (``artic_sim.run.video_job``); the simulation follows the fit in a worker
    (``artic_sim.run.simulation_beside_fit``); a failed run stops them and leaves nothing.
    """
    opt = options or AnimateOptions()
    _check_options(opt)
    in_path, out_dir = Path(in_path), Path(out_dir)
    timer = StageTimer(progress=opt.progress)
    wall0 = time.perf_counter()
    _check_output_dir(out_dir, opt.force)
    audio = _audio_of(in_path, opt)
    reference = None if opt.reference_path is None else read_ema_cm(opt.reference_path)
    with timer.stage("setup"):
        from artic_sim.articulator.model import ArticulatorModel

        inversion_model = load_inversion(opt.model_dir)
        articulator = ArticulatorModel.load(opt.articulator_path)
    created = _make_parents(out_dir)
    run = None
    try:  # from the temporary folder's creation on, any exit (error, Ctrl-C, SIGTERM) removes it
        tmp = _make_tmp_dir(out_dir)
        from artic_sim.run.block_run import BlockRun

        run = BlockRun(in_path, tmp, opt, inversion_model, articulator, audio, reference, timer)
        report = run.execute()
        _finish_report(tmp, report, timer)
        _move_into_place(tmp, out_dir, opt.force)
    except BaseException:
        if run is not None:
            run.cancel()  # the workers stop before tmp goes (the video job writes into it)
        shutil.rmtree(_tmp_dir_of(out_dir), ignore_errors=True)
        _remove_empty(created)
        raise
    report["wall_s"] = time.perf_counter() - wall0
    outputs = sorted(str(out_dir / p) for p in report["outputs"])
    return AnimateResult(out_dir, report, outputs)


def _check_options(opt: AnimateOptions) -> None:
    if opt.controls not in CONTROLS:
        raise DataError(f"--controls must be one of {', '.join(CONTROLS)}, got {opt.controls!r}")
    if not (0 < opt.fps <= 240):
        raise DataError(f"--fps must be in (0, 240], got {opt.fps}")
    bad_views = [v for v in opt.views if v not in VIEWS] or ([] if opt.views else ["(none)"])
    if bad_views:
        raise DataError(f"unknown view {bad_views[0]!r}; choose from {', '.join(VIEWS)}")
    if opt.block_frames is not None and opt.block_frames < 0:
        raise DataError(f"the block size must be positive (0: the whole input), got "
                        f"{opt.block_frames} frames")


def _audio_of(in_path: Path, opt: AnimateOptions) -> Optional[Path]:
    """The speech muxed into the video: --audio, else an audio input itself (any format
    read_audio reads); a separate --audio is checked now (the input is as it is decoded)."""
    audio = opt.audio_path
    if audio is None:
        return in_path if in_path.suffix.lower() != ".npy" else None
    if opt.video or opt.gltf:
        from artic_sim.io.audio import read_audio

        read_audio(audio)  # DataError naming the file if it is not audio
    return audio


def _output_names(tmp: Path) -> list:
    """The files and folders of the run (report.json included), sorted."""
    names = {p.name for p in tmp.iterdir() if not p.name.startswith(".")}
    return sorted(names | {"report.json"})


def _finish_report(tmp: Path, report: dict, timer: StageTimer) -> dict:
    """Add the stage timings and the real-time factor; write report.json (atomically)."""
    report["stage_s"] = dict(timer.seconds)
    compute_s = timer.total_s
    report["compute_s"] = compute_s
    report["real_time_factor"] = report["duration_s"] / compute_s if compute_s > 0 else None
    from artic_sim.io.atomic import write_json

    write_json(tmp / "report.json", report, indent=2)
    return report


def _move_into_place(tmp: Path, out_dir: Path, force: bool) -> None:
    old = None
    if out_dir.exists():
        if not force:
            raise OutputError("output folder already exists (use --force to replace it)",
                              out_dir)
        old = out_dir.parent / f".{out_dir.name}.old-{os.getpid()}"
        os.replace(out_dir, old)
    try:
        os.replace(tmp, out_dir)
    except OSError as exc:
        if old is not None:
            os.replace(old, out_dir)
        raise OutputError(f"cannot move the results into place: {exc.strerror or exc}",
                          out_dir) from None
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def summary_text(result: AnimateResult) -> str:
    """A few lines for the terminal: stage durations, real-time factor, output paths."""
    r = result.report
    lines = [f"{r['duration_s']:.2f} s of speech ({r['frames']} frames at 200 Hz), "
             f"controls: {r['controls']}"]
    for name in STAGES:
        if name in r["stage_s"]:
            lines.append(f"  {name:<12}{r['stage_s'][name]:8.2f} s")
    rtf = r.get("real_time_factor")
    lines.append(f"  {'total':<12}{r['compute_s']:8.2f} s   "
                 f"({rtf:.2f} x real time)" if rtf else "")
    if "fit" in r:
        worst = max(v["mean_mm"] for v in r["fit"]["residual_mm"].values())
        lines.append(f"fit residual: worst coil mean {worst:.2f} mm, "
                     f"{r['fit']['unreachable_frames']} unreachable frames")
    if "reference" in r:
        lines.append("Obj (Eqs. 8-9): " + ", ".join(
            f"{k} {v:.2f}" for k, v in r["reference"]["obj"].items()))
    lines.append(f"outputs in {result.out_dir}:")
    lines += [f"  {p}" for p in result.outputs]
    return "\n".join(lines)
