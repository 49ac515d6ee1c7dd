"""The ``sim-animate`` stages, each a function from arrays to arrays, and the run that chains them.

    features (wav) -> inversion -> calibration -> analytic controls -> fit -> simulation
    -> rendering -> report

Every stage is timed (:class:`StageTimer`); :func:`animate` writes all outputs into a
temporary folder next to the destination and moves it into place only at the end, so a
failed or interrupted run leaves no output folder behind.
"""

from __future__ import annotations

import json
import os
import shutil
import sys
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from artic_sim.conventions import COILS, EMA_CHANNELS, FRAME_RATE_HZ, N_EMA, VIDEO_FPS
from artic_sim.data.ema import read_ema_cm
from artic_sim.errors import DataError, OutputError

CONTROLS = ("physics", "analytic", "both")
STAGES = ("features", "setup", "inversion", "calibration", "analytic", "fit", "simulation", "rendering",
          "report")


# --------------------------------------------------------------------------- timing
class StageTimer:
    """Wall-clock seconds per stage, with one tqdm progress bar per stage."""

    def __init__(self, progress: bool = True, stream=None):
        self.seconds: dict[str, float] = {}
        self.progress = progress
        self.stream = sys.stderr if stream is None else stream

    @contextmanager
    def stage(self, name: str, total: Optional[int] = None, unit: str = "it",
              show: bool = True):
        """Time the block; yields a tqdm bar (``update(n)``) of ``total`` steps (1 if None).

        ``show=False``: time it (added to the stage's seconds) without a bar of its own."""
        if self.progress and show:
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
def features_stage(in_path) -> np.ndarray:
    """(T, 41) features from a .wav (analysed) or a .npy (validated); DataError if bad."""
    from artic_sim.inversion import read_input_features

    return read_input_features(in_path)


def load_inversion(model_dir=None):
    """The inversion model (None = the bundled default); ModelError if missing or broken."""
    from artic_sim.inversion import load_model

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
    from artic_sim.calibrate import estimate_calibration

    calibration = estimate_calibration(ema_cm, articulator)
    return calibration, np.asarray(calibration.ema_to_model_m(ema_cm), dtype=np.float64)


def analytic_stage(ema_cm: np.ndarray, articulator, calibration):
    """The paper's Eqs. 4-6: (controls (T, 3) = oos, zt, jaw_rad; posed qpos (T, nq))."""
    from artic_sim import analytic

    geometry = analytic.AnalyticGeometry.from_model(articulator)
    rest = getattr(calibration, "rest_ema_cm", None)
    controls = np.asarray(analytic.analytic_controls(
        ema_cm, geometry, None if rest is None else np.asarray(rest, dtype=np.float64)))
    qpos = np.asarray(analytic.pose_analytic(articulator, controls), dtype=np.float64)
    return controls, qpos


def fit_stage(articulator, targets_m: np.ndarray, initial_qpos: Optional[np.ndarray] = None):
    """Muscle activations fitted to the targets (T, 6, 3) m: a ``FitResult``."""
    from artic_sim.fit import fit_activations

    return fit_activations(articulator, targets_m, initial_qpos=initial_qpos)


def simulation_stage(articulator, activations: np.ndarray,
                     qpos_init: Optional[np.ndarray] = None,
                     act_init: Optional[np.ndarray] = None):
    """The forward MuJoCo run of activations (T, M): a ``SimulationResult``.

    Started at ``qpos_init`` (nq,) with muscle state ``act_init`` (M,) when given (the
    pipeline starts it at the fit's first frame, so there is no start-up transient)."""
    from artic_sim.simulate import simulate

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
                 bar=None, processes: Optional[int] = 1) -> int:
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
        processes: 1 = this process renders every frame; 2 = a forked helper process
            renders every other frame (where no GL context was made in this process yet;
            else 1); None = 2 on 2+ CPUs (``artic_sim.render.VideoFrames``).
    Returns the number of video frames.
    """
    spec = video_spec(list(qpos_rows), out_path, size=size, fps=fps, audio_path=audio_path,
                      png_dir=png_dir, views=views, msaa_samples=msaa_samples,
                      processes=processes)
    from artic_sim.video_job import VideoJob

    return render_video(VideoJob(articulator, spec, fork=False), articulator, qpos_rows,
                        targets_m, bar)


def video_spec(labels: Sequence[str], out_path, *, size, fps, audio_path, png_dir, views,
               msaa_samples, processes):
    """The ``artic_sim.video_job.VideoSpec`` of a run: ``size`` (w, h) of the whole frame
    (None: 480 x 480 per panel) split into one panel per view and label."""
    from artic_sim.video_job import VideoSpec

    pw, ph = panel_layout(size, len(labels), len(views))
    return VideoSpec(None if out_path is None else Path(out_path), tuple(labels), pw, ph,
                     float(fps), None if audio_path is None else Path(audio_path),
                     None if png_dir is None else Path(png_dir), tuple(views),
                     int(msaa_samples), processes)


def render_video(job, articulator, qpos_rows: dict, targets_m: Optional[np.ndarray],
                 bar=None) -> int:
    """The trajectories {label: qpos (T, nq) at 200 Hz} and targets (T, 6, 3) m (or None)
    resampled to the job's frame rate and rendered by ``job`` (a ``VideoJob``); returns the
    number of video frames."""
    from artic_sim.meshes import mj_model_of
    from artic_sim.render import resample_qpos
    from artic_sim.video import resample_frames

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
    from artic_sim.evaluate import lip_opening, obj_lip_score

    n = min(len(reference_cm), len(synthetic_cm))
    hr, hs = lip_opening(reference_cm[:n]), lip_opening(synthetic_cm[:n])
    return obj_lip_score(hr, hs, float(np.percentile(hr, 5)), float(np.percentile(hs, 5)))


def _nice_ticks(lo: float, hi: float, n: int = 4) -> np.ndarray:
    """At most ``n`` + 1 round tick values covering [lo, hi] (fixed ticks: matplotlib's
    locators are the slow part of a small plot)."""
    if not (np.isfinite(lo) and np.isfinite(hi)) or hi <= lo:
        return np.array([lo]) if np.isfinite(lo) else np.zeros(1)
    raw = (hi - lo) / n
    mag = 10.0 ** np.floor(np.log10(raw))
    step = next(m * mag for m in (1, 2, 2.5, 5, 10) if m * mag >= raw)
    return np.arange(np.ceil(lo / step) * step, hi + 1e-9 * step, step)


def _tick_labels(ticks: np.ndarray) -> list:
    """Tick values as strings with the decimals the finest of them needs ("6.5", "7.0",
    "7.5"), as matplotlib's ScalarFormatter writes them, without its per-draw formatting."""
    decimals = 0
    for v in ticks:
        while decimals < 6 and abs(v - round(v, decimals)) > 1e-9 * max(1.0, abs(v)):
            decimals += 1
    return [f"{v:.{decimals}f}".replace("-", "\N{MINUS SIGN}") for v in np.asarray(ticks) + 0.0]


class CoilFigure:
    """coil_trajectories.png in two steps, so most of the drawing work is done while the
    fit runs: the constructor lays out the 12 panels (one per EMA channel) with the
    inverted targets and the measured EMA and draws what does not depend on the y ranges
    (title, time axes, panel backgrounds) once, at the PNG's dpi; :meth:`finish` adds the
    simulated traces, sets the y ranges, restores those pixels and draws over them only
    the traces, the panel frames, the y axes and the legend (the order of a full draw).

    times_s (T,), ema_pred_cm (T, 12), reference_cm (T', 12) or None."""

    DPI = 80  # PNG resolution, dots per inch (880 x 880 pixels)

    def __init__(self, times_s: np.ndarray, ema_pred_cm: np.ndarray,
                 reference_cm: Optional[np.ndarray] = None):
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        self.times_s = np.asarray(times_s, dtype=np.float64)
        self.t_end_s = (float(self.times_s[-1]) + 1.0 / FRAME_RATE_HZ
                        if len(self.times_s) else 1.0)
        self.fig = fig = Figure(figsize=(11, 11), dpi=self.DPI)
        # 12 independent axes given the same time range and ticks (not sharex: matplotlib
        # then measures all 12 panels' tick labels to place each axis label, every draw)
        self.axes = fig.subplots(6, 2, squeeze=False)
        fig.subplots_adjust(left=0.08, right=0.98, bottom=0.05, top=0.95, hspace=0.15,
                            wspace=0.18)
        x_ticks = _nice_ticks(0.0, self.t_end_s, 5)
        x_labels = _tick_labels(x_ticks)
        self.traces: list = []
        for c, ax in enumerate(self.axes.ravel()):
            ax.set_autoscale_on(False)
            traces = [np.asarray(ema_pred_cm[:, c])]
            ax.plot(self.times_s, ema_pred_cm[:, c], color="k", lw=1.2,
                    label="inverted (target)")
            if reference_cm is not None:
                n = min(len(reference_cm), len(self.times_s))
                ax.plot(self.times_s[:n], reference_cm[:n, c], color="tab:green", lw=1.0,
                        ls="--", label="measured")
                traces.append(np.asarray(reference_cm[:n, c]))
            self.traces.append(traces)
            ax.set_ylabel(f"{EMA_CHANNELS[c]} (cm)", fontsize=8)
            ax.set_xlim(0.0, self.t_end_s)
            bottom = c >= len(EMA_CHANNELS) - 2
            ax.set_xticks(x_ticks, labels=x_labels if bottom else [])
            ax.tick_params(labelsize=7, labelbottom=bottom)
            ax.yaxis.get_major_ticks(4)  # the y ticks' artists made now, labelled in finish
            if bottom:
                ax.set_xlabel("time (s)")
        fig.suptitle("coil trajectories (EMA space)")
        self.canvas = FigureCanvasAgg(fig)
        late = [a for ax in self.axes.ravel()
                for a in (*ax.lines, *ax.spines.values(), ax.yaxis)]
        for artist in late:
            artist.set_visible(False)
        self.canvas.draw()
        self.background = self.canvas.copy_from_bbox(fig.bbox)
        for artist in late:
            artist.set_visible(True)

    def _set_ranges(self, traces_per_axis: list) -> None:
        """y range of each panel: its traces' range padded by 5 %, with round ticks."""
        for ax, traces in zip(self.axes.ravel(), traces_per_axis):
            allv = np.concatenate(traces)
            allv = allv[np.isfinite(allv)]
            lo, hi = (float(allv.min()), float(allv.max())) if len(allv) else (0.0, 1.0)
            pad = 0.05 * (hi - lo) if hi > lo else 0.05
            ax.set_ylim(lo - pad, hi + pad)
            ticks = _nice_ticks(lo - pad, hi + pad, 3)
            ax.set_yticks(ticks, labels=_tick_labels(ticks))

    def finish(self, folder, ema_sim_cm: dict) -> Path:
        """Add {name: EMA (T, 12) cm} (red, blue), set the ranges, write the PNG."""
        all_traces = []
        for c, ax in enumerate(self.axes.ravel()):
            traces = list(self.traces[c])
            for (name, ema), colour in zip(ema_sim_cm.items(), ("tab:red", "tab:blue")):
                ax.plot(self.times_s, ema[:, c], color=colour, lw=1.0, label=name)
                traces.append(np.asarray(ema[:, c]))
            all_traces.append(traces)
        self._set_ranges(all_traces)
        legend = self.axes[0, 0].legend(fontsize=7, loc="best")
        self.canvas.restore_region(self.background)
        for ax in self.axes.ravel():  # the order of Axes.draw: lines, spines, axes
            for artist in (*ax.lines, *ax.spines.values(), ax.yaxis):
                ax.draw_artist(artist)
        self.axes[0, 0].draw_artist(legend)
        return _save_pixels(np.asarray(self.canvas.buffer_rgba()), self.DPI,
                            Path(folder) / "coil_trajectories.png")


class ActivationsFigure:
    """activations.png in two steps: the layout (axes, muscle names, colour bar) first,
    the activations (T, M) in [0, 1] as a heat map, muscles x time, in :meth:`finish`.

    The constructor also draws everything but the heat map once (at the PNG's dpi) and keeps
    those pixels, so :meth:`finish` only restores them and draws the image and the frame
    around it (the spines, which overlap it): the same pixels as a full draw at a fraction of its cost."""

    DPI = 80  # PNG resolution, dots per inch (880 pixels wide)

    def __init__(self, times_s: np.ndarray, muscle_names: Sequence[str]):
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        times_s = np.asarray(times_s, dtype=np.float64)
        t_end = float(times_s[-1]) + 1.0 / FRAME_RATE_HZ if len(times_s) else 1.0
        self.shape = (len(muscle_names), len(times_s))
        self.fig = fig = Figure(figsize=(11, 0.22 * len(muscle_names) + 1.5), dpi=self.DPI)
        self.ax = ax = fig.subplots()
        self.image = ax.imshow(np.zeros(self.shape), aspect="auto", origin="lower",
                               extent=(0, t_end, -0.5, len(muscle_names) - 0.5),
                               vmin=0.0, vmax=1.0, cmap="magma", interpolation="nearest")
        ax.set_yticks(range(len(muscle_names)), labels=list(muscle_names), fontsize=7)
        ax.set_xticks(_nice_ticks(0.0, t_end, 5))
        ax.set_xlabel("time (s)")
        cbar = fig.colorbar(self.image, ax=ax, label="activation")
        cbar.set_ticks([0.0, 0.25, 0.5, 0.75, 1.0])
        ax.set_title("muscle activations")
        fig.subplots_adjust(left=0.2, right=0.98, bottom=0.12, top=0.92)
        self.canvas = FigureCanvasAgg(fig)
        self._overlay = [self.image, *ax.spines.values()]  # drawn in finish, in this order
        for artist in self._overlay:
            artist.set_visible(False)
        self.canvas.draw()
        self.background = self.canvas.copy_from_bbox(fig.bbox)
        for artist in self._overlay:
            artist.set_visible(True)

    def finish(self, folder, activations: np.ndarray) -> Path:
        a = np.asarray(activations, dtype=np.float64).T
        if a.shape != self.shape:
            raise DataError(f"activations have shape {a.T.shape}, the figure was laid out "
                            f"for {self.shape[::-1]}")
        self.image.set_data(a)
        self.canvas.restore_region(self.background)
        for artist in self._overlay:  # the frame over the image's edge, as in a full draw
            self.ax.draw_artist(artist)
        return _save_pixels(np.asarray(self.canvas.buffer_rgba()), self.DPI,
                            Path(folder) / "activations.png")


def _save_pixels(rgba: np.ndarray, dpi: float, path: Path) -> Path:
    """PNG of an (H, W, 4) uint8 canvas buffer, written atomically. The figures are
    opaque, so it is stored as RGB (a third faster to encode than savefig's RGBA)."""
    from PIL import Image

    from artic_sim.video import _tmp_name

    tmp = _tmp_name(path)
    try:
        rgb = rgba[..., :3] if np.all(rgba[..., 3] == 255) else rgba
        Image.fromarray(np.ascontiguousarray(rgb)).save(tmp, format="png", compress_level=1,
                                                        dpi=(dpi, dpi))
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def plot_activations(folder, times_s: np.ndarray, activations: np.ndarray,
                     muscle_names: Sequence[str]) -> Path:
    """activations.png: the heat map of activations (T, M) in [0, 1], muscles x time."""
    return ActivationsFigure(times_s, muscle_names).finish(folder, activations)


def save_plots(folder, times_s: np.ndarray, ema_pred_cm: np.ndarray,
               ema_sim_cm: dict, activations: Optional[np.ndarray],
               muscle_names: Sequence[str], reference_cm: Optional[np.ndarray] = None) -> list:
    """coil_trajectories.png (12 channels: predicted, simulated, measured) and
    activations.png (heat map, muscles x time). Returns the paths written.

    Drawn with matplotlib's object API on the Agg canvas (pyplot is never imported) and
    with fixed ticks (:class:`CoilFigure`, :func:`plot_activations`)."""
    written = [CoilFigure(times_s, ema_pred_cm, reference_cm).finish(folder, ema_sim_cm)]
    if activations is not None:
        written.append(plot_activations(folder, times_s, activations, muscle_names))
    return written


class _PlotJobs:
    """The plotting worker's state: runs the messages of :class:`BackgroundPlots` in order
    (after a first error it skips the rest; ``BackgroundPlots.join()`` raises it)."""

    def __init__(self):
        self.paths: list = []
        self.error: Optional[BaseException] = None
        self.seconds = 0.0
        self._coils: Optional[CoilFigure] = None
        self._acts: Optional[ActivationsFigure] = None

    def warm_up(self) -> None:
        """Import matplotlib's figure and Agg canvas (the half second a cold process pays)
        and lay out text once, while the main process inverts and fits."""
        t0 = time.perf_counter()
        try:
            from matplotlib.backends.backend_agg import FigureCanvasAgg
            from matplotlib.figure import Figure

            fig = Figure(figsize=(1, 1), dpi=20)
            fig.text(0.5, 0.5, "0.5 s")
            FigureCanvasAgg(fig).draw()
        except Exception:
            pass  # the real jobs will report any matplotlib problem
        self.seconds += time.perf_counter() - t0

    def run(self, message: tuple) -> None:
        if self.error is not None:
            return
        t0 = time.perf_counter()
        kind, args, kwargs = message
        try:
            if kind == "coils_begin":
                self._coils = CoilFigure(*args, **kwargs)
            elif kind == "coils_finish":
                self.paths.append(self._coils.finish(*args, **kwargs))
                self._coils = None
            elif kind == "activations_begin":
                self._acts = ActivationsFigure(*args, **kwargs)
            elif kind == "activations":
                folder, times_s, activations, names = args
                if self._acts is not None and self._acts.shape == (len(names), len(times_s)):
                    self.paths.append(self._acts.finish(folder, activations))
                else:
                    self.paths.append(plot_activations(*args, **kwargs))
                self._acts = None
            elif kind == "all":
                self.paths.extend(save_plots(*args, **kwargs))
            else:
                raise ValueError(f"unknown plot job {kind!r}")
        except BaseException as exc:  # handed to join()
            self.error = exc
        finally:
            self.seconds += time.perf_counter() - t0


class BackgroundPlots:
    """The two plots drawn by a forked worker process (a thread where ``fork`` is
    missing), started before the inversion so that matplotlib's import and the figures'
    layout overlap the fit on the second core; a process, because a drawing thread would
    hold the GIL the fit and the rendering loop need.

    ``BackgroundPlots(folder)`` starts the worker; then, as the data arrive,
    ``coils_begin(times_s, ema_pred_cm, reference_cm)`` (after the inversion),
    ``activations(times_s, activations, muscle_names)`` (after the fit) and
    ``coils_finish(ema_sim_cm)`` (after the simulation). ``BackgroundPlots(folder, *args)``
    with :func:`save_plots`' arguments queues both plots at once. ``join()`` waits for the
    worker and re-raises its exception (an OutputError if it died without one);
    ``cancel()`` stops it without drawing more (on a failed run). ``seconds`` is the wall
    time the worker spent (it overlaps the other stages, so it is not a stage of its own).
    ``helper``: the worker forks a helper that draws the activations figure beside it
    (see :func:`_plot_worker`); False where the cores are busy anyway (video runs)."""

    _shared: Optional["BackgroundPlots"] = None  # the kept worker (see shared())

    def __init__(self, folder=None, *args, persistent: bool = False, helper: bool = True,
                 **kwargs):
        import multiprocessing as mp

        self._new_run(folder)
        self._proc = self._thread = None
        self.persistent = False
        if "fork" in mp.get_all_start_methods():
            ctx = mp.get_context("fork")
            jobs_recv, self._jobs = ctx.Pipe(duplex=False)
            _widen_pipe(self._jobs)
            self._result, result_send = ctx.Pipe(duplex=False)
            self.persistent = bool(persistent)
            self._proc = ctx.Process(target=_plot_worker,
                                     args=(jobs_recv, result_send,
                                           (self._jobs, self._result), self.persistent,
                                           helper),
                                     name="artic-plots", daemon=True)
            self._proc.start()
            jobs_recv.close()
            result_send.close()
        else:
            import queue
            import threading

            self._queue: "queue.Queue" = queue.Queue()
            self._state = _PlotJobs()

            def work():
                while True:
                    message = self._queue.get()
                    if message is None:
                        return
                    self._state.run(message)

            self._thread = threading.Thread(target=work, name="artic-plots", daemon=True)
            self._thread.start()
        if args or kwargs:
            self._send("all", (self.folder, *args), kwargs)

    def _new_run(self, folder) -> None:
        self.seconds = 0.0
        self.paths: list = []
        self.folder = None if folder is None else Path(folder)  # where the PNGs go
        self._sent = 0  # jobs sent this run
        self._error: Optional[BaseException] = None

    @classmethod
    def shared(cls, folder=None) -> "BackgroundPlots":
        """The worker kept between runs in this process (started on first use): a
        server or a batch of utterances pays matplotlib's import once, not per run.
        Where fork is missing, a new (thread) worker per run."""
        kept = cls._shared
        if kept is not None and kept._proc is not None and kept._proc.is_alive():
            kept._new_run(folder)
            return kept
        new = cls(folder, persistent=True)
        cls._shared = new if new.persistent else None
        return new

    def _drop(self) -> None:
        """The worker is gone or unusable: close our ends, forget it."""
        for conn in (self._jobs, self._result):
            try:
                conn.close()
            except OSError:
                pass
        if self._proc is not None:
            if self._proc.is_alive():
                self._proc.terminate()
            self._proc.join()
            self._proc = None
        if BackgroundPlots._shared is self:
            BackgroundPlots._shared = None

    def _send(self, kind: str, args: tuple, kwargs: Optional[dict] = None) -> None:
        message = (kind, args, kwargs or {})
        self._sent += 1
        if self._proc is not None:
            try:
                self._jobs.send(message)
            except (BrokenPipeError, OSError):
                pass  # the worker died: join() reports it
        elif self._thread is not None:
            self._queue.put(message)

    def coils_begin(self, times_s, ema_pred_cm, reference_cm=None) -> None:
        self._send("coils_begin", (times_s, ema_pred_cm, reference_cm))

    def coils_finish(self, ema_sim_cm: dict) -> None:
        self._send("coils_finish", (self.folder, ema_sim_cm))

    def activations_begin(self, times_s, muscle_names) -> None:
        self._send("activations_begin", (times_s, list(muscle_names)))

    def activations(self, times_s, activations, muscle_names) -> None:
        self._send("activations", (self.folder, times_s, activations, list(muscle_names)))

    def join(self) -> list:
        """Wait for the queued plots; their paths, or the worker's exception raised."""
        if self._proc is not None:
            try:
                self._jobs.send(None)  # no more jobs: report
                if not self.persistent:
                    self._jobs.close()
                status, value, self.seconds = self._result.recv()
            except (EOFError, BrokenPipeError, OSError):
                status, value = "error", OutputError(
                    "the plotting process ended without a result", self.folder or "plots")
                self.persistent = False
            if not self.persistent:
                self._proc.join()
                self._result.close()
                self._proc = None
            if status == "ok":
                self.paths = [Path(p) for p in value]
            else:
                self._error = value
        elif self._thread is not None:
            self._queue.put(None)
            self._thread.join()
            self._thread = None
            self.seconds, self.paths = self._state.seconds, self._state.paths
            self._error = self._state.error
        if self._error is not None:
            raise self._error
        return self.paths

    def cancel(self) -> None:
        """Stop the worker after the job it is on (nothing more is drawn) and wait for it,
        so a failed run can remove the folder it writes into. A kept worker
        (:meth:`shared`) drops this run's jobs, acknowledges, and stays."""
        if self._proc is not None and self.persistent:
            try:
                self._jobs.send("cancel")
                while self._result.recv()[0] != "cancelled":
                    pass
                return
            except (EOFError, BrokenPipeError, OSError):
                self._drop()
                return
        if self._proc is not None:
            try:
                self._jobs.close()  # EOF: the worker stops
            except OSError:
                pass
            if self._sent == 0:  # still importing matplotlib, nothing written: our own child
                self._proc.terminate()
            self._proc.join()
            self._result.close()
            self._proc = None
        elif self._thread is not None:
            while True:  # drop what is still queued
                try:
                    self._queue.get_nowait()
                except Exception:
                    break
            self._queue.put(None)
            self._thread.join()
            self._thread = None


def _plot_result(state: _PlotJobs) -> tuple:
    """(("ok", paths) or ("error", exception), seconds) of one run's jobs."""
    if state.error is None:
        return ("ok", [str(p) for p in state.paths], state.seconds)
    exc = state.error
    try:
        import pickle

        pickle.loads(pickle.dumps(exc))
        return ("error", exc, state.seconds)
    except Exception:
        return ("error", OutputError(f"plotting failed: {exc}"), state.seconds)


PLOT_PIPE_BYTES = 1 << 20  # bytes: room for a run's plot jobs (~0.1 MB for 2 s of speech)


def _widen_pipe(conn, size_bytes: int = PLOT_PIPE_BYTES) -> None:
    """Grow the kernel buffer of a multiprocessing pipe (Linux F_SETPIPE_SZ; default 64 KiB)
    so that sending the plot jobs never blocks the main process while the worker is still
    importing matplotlib or drawing (2 s of speech: ~23 KB + 55 KB + 42 KB of arrays).
    Elsewhere, or above the system's limit, the pipe stays as it is."""
    try:
        import fcntl

        fcntl.fcntl(conn.fileno(), getattr(fcntl, "F_SETPIPE_SZ", 1031), size_bytes)
    except (ImportError, OSError, ValueError):
        pass


_HELPER_JOBS = ("activations_begin", "activations")  # drawn by the worker's helper process


def _plot_worker(jobs, send, parent_ends: tuple = (), persistent: bool = False,
                 helper: bool = True) -> None:
    """The forked plotting process: warm up, run the jobs until None (then send ("ok",
    paths) or ("error", exception), and the seconds spent) or EOF (cancelled: send nothing).
    ``persistent``: after None, wait for the next run's jobs; "cancel" drops the current
    run's and is acknowledged with ("cancelled", None, 0.0).
    ``parent_ends``: the main process's ends of the two pipes, inherited by the fork and
    closed here (else the jobs pipe would never reach EOF).

    Once matplotlib is imported the worker forks a helper (:class:`_PlotHelper`) that draws
    the activations figure while the worker draws the coil figure: the two figures' work
    then runs on both cores once the main process is done, instead of one after the other
    (``helper=False``: the worker draws both)."""
    import signal

    for conn in parent_ends:
        conn.close()
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the main process's to handle
    state = _PlotJobs()
    state.warm_up()
    helper = _PlotHelper.start(closing=(jobs, send)) if helper else None
    try:
        _serve_plot_jobs(jobs, send, state, persistent, helper)
    finally:
        if helper is not None:
            helper.stop()
    send.close()


def _serve_plot_jobs(jobs, send, state: "_PlotJobs", persistent: bool,
                     helper: Optional["_PlotHelper"]) -> None:
    """The message loop of :func:`_plot_worker` (and, without a helper, of the helper).
    With a helper, every message already in the pipe is read before a local job runs, so
    the helper's jobs reach it at once instead of after the coil figure's work."""
    pending: list = []
    while True:
        try:
            # read on until a control message (None, "cancel"): after None comes EOF
            while helper is not None and (not pending or (
                    pending[-1] is not None and pending[-1] != "cancel" and jobs.poll())):
                message = jobs.recv()
                if message is not None and message != "cancel" and message[0] in _HELPER_JOBS:
                    helper.send(message)
                else:
                    pending.append(message)
            message = pending.pop(0) if pending else jobs.recv()
        except (EOFError, OSError):
            return  # cancelled (or the main process is gone)
        if message == "cancel":
            if helper is not None:
                helper.cancel()
            state = _PlotJobs()
            send.send(("cancelled", None, 0.0))
        elif message is None:
            result = _plot_result(state)
            if helper is not None:
                result = _merge_plot_results(helper.result(), result)
            send.send(result)
            if not persistent:
                return
            state = _PlotJobs()
        else:
            state.run(message)


def _merge_plot_results(first: tuple, second: tuple) -> tuple:
    """One result of two processes' (status, value, seconds): the first error, else both
    path lists; seconds: the longer of the two (they draw at the same time)."""
    seconds = max(first[2], second[2])
    for status, value, _ in (second, first):
        if status != "ok":
            return (status, value, seconds)
    return ("ok", list(first[1]) + list(second[1]), seconds)


class _PlotHelper:
    """A process forked by the plot worker (matplotlib already imported: the fork costs
    milliseconds) that serves the activations jobs with the same loop, kept until
    :meth:`stop`. ``start`` returns None where it cannot fork (the worker then draws both)."""

    def __init__(self, pid: int, jobs, results):
        self.pid, self._jobs, self._results = pid, jobs, results
        self._alive = True

    @classmethod
    def start(cls, closing: tuple = ()) -> Optional["_PlotHelper"]:
        import multiprocessing as mp

        if not hasattr(os, "fork"):
            return None
        jobs_recv, jobs_send = mp.Pipe(duplex=False)
        _widen_pipe(jobs_send)
        results_recv, results_send = mp.Pipe(duplex=False)
        try:
            pid = os.fork()
        except OSError:
            for conn in (jobs_recv, jobs_send, results_recv, results_send):
                conn.close()
            return None
        if pid == 0:  # the helper: never returns into the worker's code
            code = 0
            try:
                for conn in (*closing, jobs_send, results_recv):
                    conn.close()
                _serve_plot_jobs(jobs_recv, results_send, _PlotJobs(), True, None)
            except BaseException:
                code = 1
            finally:
                os._exit(code)
        jobs_recv.close()
        results_send.close()
        return cls(pid, jobs_send, results_recv)

    def send(self, message) -> None:
        if self._alive:
            try:
                self._jobs.send(message)
            except (BrokenPipeError, OSError):
                self._alive = False  # result() reports it

    def result(self) -> tuple:
        """This run's (status, value, seconds) from the helper."""
        try:
            self._jobs.send(None)
            return self._results.recv()
        except (EOFError, BrokenPipeError, OSError):
            self._alive = False
            return ("error", OutputError("the activations plotting process ended without a "
                                         "result", "activations.png"), 0.0)

    def cancel(self) -> None:
        """Drop the helper's jobs of this run (after the one it is on); it stays."""
        try:
            self._jobs.send("cancel")
            while self._results.recv()[0] != "cancelled":
                pass
        except (EOFError, BrokenPipeError, OSError):
            self._alive = False

    def stop(self) -> None:
        """EOF to the helper; wait for it to finish the job it is on and exit."""
        for conn in (self._jobs, self._results):
            try:
                conn.close()
            except OSError:
                pass
        try:
            os.waitpid(self.pid, 0)
        except ChildProcessError:
            pass


# --------------------------------------------------------------------------- the run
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
    plots: bool = True  # coil_trajectories.png and activations.png (drawn in parallel)
    # keep the plot worker for the next run in this process (BackgroundPlots.shared): a
    # server or a batch pays matplotlib's import once
    keep_plot_worker: bool = False
    msaa_samples: int = 4
    render_processes: int = 1  # 2: a forked helper renders every other video frame
    views: tuple = ("midsagittal", "three_quarter")
    force: bool = False
    progress: bool = True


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


def _make_tmp_dir(out_dir: Path) -> Path:
    tmp = out_dir.parent / f".{out_dir.name}.tmp-{os.getpid()}"
    if tmp.exists():
        shutil.rmtree(tmp)
    try:
        tmp.mkdir()
    except OSError as exc:
        raise OutputError(f"cannot create the output folder: {exc.strerror or exc}",
                          out_dir) from None
    return tmp


def _save_npy(path: Path, arr) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "wb") as fh:
        np.save(fh, np.asarray(arr))
    os.replace(tmp, path)


def _coils_to_ema(calibration, coils_m: np.ndarray) -> np.ndarray:
    return np.asarray(calibration.model_to_ema_cm(coils_m), dtype=np.float64)


def _coil_positions_of_qpos(articulator, qpos: np.ndarray) -> np.ndarray:
    return np.asarray(articulator.coil_positions_at_m(qpos), dtype=np.float64)


def animate(in_path, out_dir, options: Optional[AnimateOptions] = None) -> AnimateResult:
    """Run every stage on ``in_path`` (a (T, 41) .npy or a .wav) and write ``out_dir``.

    Inputs are all checked before any work (and before anything is written); outputs go to
    a temporary folder that replaces ``out_dir`` at the end. The plot worker is started
    first (it only imports matplotlib until the data arrive), so that its start-up overlaps
    the checks, the loading, the inversion and the fit; a failed run stops it.
    """
    opt = options or AnimateOptions()
    plots = None
    if opt.plots:
        # the helper process only where cores fall idle at the end: a video run's rendering
        # (llvmpipe threads, ffmpeg) already fills them and loses more to a third process
        plots = (BackgroundPlots.shared() if opt.keep_plot_worker
                 else BackgroundPlots(None, helper=not (opt.video or opt.png_frames)))
    try:
        return _animate(in_path, out_dir, opt, plots)
    except BaseException:
        if plots is not None:
            plots.cancel()
        raise


def _animate(in_path, out_dir, opt: AnimateOptions, plots: Optional["BackgroundPlots"]
             ) -> AnimateResult:
    from artic_sim.model import ArticulatorModel

    if opt.controls not in CONTROLS:
        raise DataError(f"--controls must be one of {', '.join(CONTROLS)}, got {opt.controls!r}")
    if not (0 < opt.fps <= 240):
        raise DataError(f"--fps must be in (0, 240], got {opt.fps}")
    from artic_sim.render import VIEWS

    bad_views = [v for v in opt.views if v not in VIEWS] or ([] if opt.views else ["(none)"])
    if bad_views:
        raise DataError(f"unknown view {bad_views[0]!r}; choose from {', '.join(VIEWS)}")
    in_path, out_dir = Path(in_path), Path(out_dir)
    timer = StageTimer(progress=opt.progress)
    wall0 = time.perf_counter()

    # ---- check everything first: nothing is written when an input is bad
    _check_output_dir(out_dir, opt.force)
    with timer.stage("features"):
        features = features_stage(in_path)
    audio = opt.audio_path
    if audio is None and in_path.suffix.lower() == ".wav":
        audio = in_path
    if audio is not None and opt.video:
        from artic_sim.io.audio import read_audio

        read_audio(audio)  # DataError naming the file if it is not audio
    reference = None if opt.reference_path is None else read_ema_cm(opt.reference_path)
    with timer.stage("setup"):
        inversion_model = load_inversion(opt.model_dir)
        articulator = ArticulatorModel.load(opt.articulator_path)

    created = _make_parents(out_dir)
    try:
        tmp = _make_tmp_dir(out_dir)
    except BaseException:
        _remove_empty(created)
        raise
    job = None
    try:
        if opt.video or opt.png_frames:
            # forked now: pyrender's import, the scene, the GL context, the shaders and the
            # encoder are made ready while this process inverts, fits and simulates
            from artic_sim.video_job import VideoJob

            labels = [k for k in ("physics", "analytic")
                      if opt.controls in (k, "both")]
            job = VideoJob(articulator, video_spec(
                labels, tmp / "animation.mp4" if opt.video else None, size=opt.size,
                fps=opt.fps, audio_path=audio, png_dir=tmp / "frames" if opt.png_frames else None,
                views=opt.views, msaa_samples=opt.msaa_samples, processes=opt.render_processes))
        if plots is not None:
            plots.folder = tmp
        times_s = np.arange(len(features)) / FRAME_RATE_HZ
        with timer.stage("inversion"):
            ema_pred = inversion_stage(inversion_model, features)
        if plots is not None:
            plots.coils_begin(times_s, ema_pred, reference)
            if opt.controls in ("physics", "both"):
                plots.activations_begin(times_s, articulator.muscle_names)
        with timer.stage("calibration"):
            calibration, targets_m = calibration_stage(ema_pred, articulator)
        with timer.stage("analytic"):
            controls_an, qpos_an = analytic_stage(ema_pred, articulator, calibration)
        fit = sim = None
        if opt.controls in ("physics", "both"):
            with timer.stage("fit"):
                fit = fit_stage(articulator, targets_m, initial_qpos=qpos_an)
            if plots is not None:
                plots.activations(times_s, fit.activations, articulator.muscle_names)
            with timer.stage("simulation"):
                # the controls whose activation dynamics reproduce the fitted activations
                # (FitResult.controls; the activations themselves for a fit without them)
                controls = fit.activations if fit.controls is None else fit.controls
                sim = simulation_stage(articulator, controls, qpos_init=fit.qpos[0],
                                       act_init=fit.activations[0])
        rows = {}
        if sim is not None:
            rows["physics"] = sim.qpos
        if opt.controls in ("analytic", "both"):
            rows["analytic"] = qpos_an
        with timer.stage("report", show=False):  # its first part: what the plots need
            coils_an = _coil_positions_of_qpos(articulator, qpos_an)
            ema_sim = _simulated_ema(calibration, sim, coils_an, opt.controls)
            if plots is not None:  # drawn in parallel while the video is rendered and encoded
                plots.coils_finish(ema_sim)
        n_video = 0
        if opt.video or opt.png_frames:
            with timer.stage("rendering", total=1, unit="frame") as bar:
                n_video = render_video(job, articulator, rows, targets_m, bar)

        with timer.stage("report"):
            report = _write_outputs(tmp, features, ema_pred, targets_m, calibration,
                                    controls_an, qpos_an, coils_an, ema_sim, fit, sim,
                                    articulator, reference, opt, n_video, in_path, audio)
            background = {}
            if plots is not None:
                plots.join()
                background["plots"] = plots.seconds
            if job is not None and job.setup_s is not None:
                background["video setup"] = job.setup_s
            if background:
                report["background_s"] = background
            report["outputs"] = _output_names(tmp)
        _finish_report(tmp, report, timer)
        _move_into_place(tmp, out_dir, opt.force)
    except BaseException:
        for worker in (plots, job):  # both write into tmp: let them stop before removing it
            if worker is not None:
                try:
                    worker.cancel()
                except BaseException:
                    pass
        shutil.rmtree(tmp, ignore_errors=True)
        _remove_empty(created)
        raise
    report["wall_s"] = time.perf_counter() - wall0
    outputs = sorted(str(out_dir / p) for p in report["outputs"])
    return AnimateResult(out_dir, report, outputs)


def _simulated_ema(calibration, sim, coils_an: np.ndarray, controls: str) -> dict:
    """{"physics" / "analytic": EMA (T, 12) cm of the simulated / analytic coils}."""
    ema_sim = {}
    if sim is not None:
        ema_sim["physics"] = _coils_to_ema(calibration, sim.coil_positions_m)
    if controls in ("analytic", "both"):
        ema_sim["analytic"] = _coils_to_ema(calibration, coils_an)
    return ema_sim


def _output_names(tmp: Path) -> list:
    """The files and folders of the run (report.json included), sorted."""
    names = {p.name for p in tmp.iterdir() if not p.name.startswith(".")}
    return sorted(names | {"report.json"})


def _write_outputs(tmp, features, ema_pred, targets_m, calibration, controls_an, qpos_an,
                   coils_an, ema_sim, fit, sim, articulator, reference, opt, n_video, in_path,
                   audio) -> dict:
    """Write the arrays (ema_pred.npy, activations.npy, trajectories.npz, calibration.json)
    and return the report (without stage timings; the plots are drawn elsewhere)."""
    n = len(features)
    times_s = np.arange(n) / FRAME_RATE_HZ
    _save_npy(tmp / "ema_pred.npy", ema_pred.astype(np.float32))
    arrays = {"times_s": times_s, "targets_m": targets_m, "analytic_controls": controls_an,
              "qpos_analytic": qpos_an, "coil_positions_analytic_m": coils_an,
              "coil_names": np.array(COILS), "joint_names": np.array(articulator.joint_names)}
    if sim is not None:
        _save_npy(tmp / "activations.npy", np.asarray(fit.activations, dtype=np.float32))
        arrays.update({"qpos_physics": sim.qpos, "coil_positions_physics_m": sim.coil_positions_m,
                       "qpos_fit": fit.qpos, "fit_residual_mm": fit.residual_mm,
                       "fit_unreachable": fit.unreachable,
                       "muscle_activation": sim.muscle_activation,
                       "muscle_names": np.array(articulator.muscle_names)})
    tmp_npz = tmp / ".trajectories.tmp.npz"
    np.savez(tmp_npz, **arrays)
    os.replace(tmp_npz, tmp / "trajectories.npz")
    if hasattr(calibration, "save"):
        calibration.save(tmp / "calibration.json")

    def coil_stats(err_mm):
        return {c: {"mean_mm": float(np.mean(err_mm[:, i])), "max_mm": float(np.max(err_mm[:, i]))}
                for i, c in enumerate(COILS)}

    def midsagittal_mm(a_m, b_m):
        d = (np.asarray(a_m) - np.asarray(b_m))[..., [0, 2]]
        return 1000.0 * np.linalg.norm(d, axis=-1)

    report = {
        "input": str(in_path),
        "audio": None if audio is None else str(audio),
        "frames": n,
        "frame_rate_hz": FRAME_RATE_HZ,
        "duration_s": n / FRAME_RATE_HZ,
        "controls": opt.controls,
        "video": {"path": "animation.mp4" if opt.video else None, "frames": n_video,
                  "fps": opt.fps, "audio": audio is not None and opt.video},
        "analytic": {"coil_error_mm": coil_stats(midsagittal_mm(coils_an, targets_m))},
    }
    if fit is not None:
        report["fit"] = {
            "residual_mm": coil_stats(np.asarray(fit.residual_mm)),
            "unreachable_frames": int(np.sum(fit.unreachable)),
            "mean_time_per_frame_s": float(np.mean(fit.time_per_frame_s)),
        }
        report["simulation"] = {
            "coil_error_mm": coil_stats(midsagittal_mm(sim.coil_positions_m, targets_m)),
            "max_contact_penetration_m": float(sim.max_contact_penetration_m),
        }
    if reference is not None:
        from artic_sim.evaluate import rmse_cm

        m = min(len(reference), n)
        report["reference"] = {"path": str(opt.reference_path), "frames_compared": m,
                               "inversion_rmse_cm": rmse_cm(ema_pred[:m], reference[:m]),
                               "obj": {k: lip_score(reference[:m], e[:m])
                                       for k, e in ema_sim.items()},
                               "rmse_cm": {k: rmse_cm(e[:m], reference[:m])
                                           for k, e in ema_sim.items()}}
    return report


def _finish_report(tmp: Path, report: dict, timer: StageTimer) -> dict:
    """Add the stage timings and the real-time factor; write report.json (atomically)."""
    report["stage_s"] = dict(timer.seconds)
    compute_s = timer.total_s
    report["compute_s"] = compute_s
    report["real_time_factor"] = report["duration_s"] / compute_s if compute_s > 0 else None
    tmp_json = tmp / ".report.tmp.json"
    tmp_json.write_text(json.dumps(report, indent=2))
    os.replace(tmp_json, tmp / "report.json")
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
