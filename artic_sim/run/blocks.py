"""The passes of a ``sim-animate`` run over its input a block of frames at a time.

Memory stays bounded whatever the input's length: nothing of O(frames) is held except,
with video, the trajectories at the video's frame rate (about 10 KB per second of speech)
and, with ``--gltf`` or ``--reference``, what those need at the end.

1. :func:`features_pass`: the recording decoded to 16 kHz on disk (``artic_sim.speech.chunked``;
   a features ``.npy`` input is checked a block at a time and read in place); per-utterance
   statistics where the network normalises by them.
2. :func:`inversion_pass`: each block's features and EMA, with the network's context on
   each side (``artic_sim.inversion.chunked``), computed by two workers taking the blocks
   in turn (the blocks are independent), appended to ``ema_pred.npy`` in order.
3. :func:`calibration_of`: the calibration from the frames it reads (``rest_frame_cm`` thins
   a long input to 4000 frames itself; the coil-range diagnostics from at most
   ``RANGE_FRAMES`` evenly spaced frames).
4. The block loop (``artic_sim.run.pipeline``): targets, analytic pose, fit (its state carried:
   ``artic_sim.run.chunked_fit``), simulation (its MuJoCo state carried:
   ``SimulationBesideFit.take``), per-frame arrays appended by :class:`BlockOutputs`,
   video-rate trajectories by :class:`VideoRows`.

Every file is written inside the run's temporary folder, moved into place only when the
run succeeds.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import numpy as np

from artic_sim.conventions import COILS, FRAME_RATE_HZ, N_EMA
from artic_sim.errors import DataError
from artic_sim.io.incremental import NpyAppender, npy_shape, npz_from_files, read_rows

BLOCK_FRAMES = 6000  # 30 s at 200 Hz: the default block
RANGE_FRAMES = 120_000  # frames (10 min) behind the calibration's coil-range diagnostics
PLOT_FRAMES = 24_000  # frames drawn in the plots (a longer input: evenly spaced frames)


@dataclass
class FeatureSource:
    """The raw features of the input, T = ``n_frames``: read from ``path`` (.npy (T, D)), or
    analysed from the decoded recording ``speech`` on demand (the frames asked for only);
    ``statistics`` (mean, std) for a network with ``utterance_norm``, else None."""

    n_frames: int
    path: Optional[Path] = None
    speech: object = None  # artic_sim.speech.chunked.Speech16k
    spec: object = None
    statistics: Optional[tuple] = None

    def read(self, start: int, stop: int) -> np.ndarray:
        stop = min(int(stop), self.n_frames)
        if self.speech is None:
            return read_rows(self.path, start, stop).astype(np.float32, copy=False)
        from artic_sim.speech.chunked import power_spectra
        from artic_sim.speech.spectral import features_from_power, validate_kind_features

        f = features_from_power(power_spectra(self.speech, start, stop), self.spec)
        try:
            return validate_kind_features(f, self.spec, self.speech.source)
        except DataError as exc:
            raise DataError(_offset_frames(exc.problem, start), exc.path) from None

    def blocks(self, block_frames: int):
        for a in range(0, self.n_frames, block_frames):
            yield self.read(a, a + block_frames)

    def remove(self, tmp: Path) -> None:
        """Delete what the source wrote into the run's folder ``tmp``."""
        for p in (self.path, None if self.speech is None else self.speech.path):
            if p is not None and p.parent == tmp:
                p.unlink(missing_ok=True)


def features_pass(in_path: Path, model, tmp: Path, block_frames: Optional[int]) -> FeatureSource:
    """The input's features (see the module); DataError naming the file if it is bad.
    ``block_frames`` None: the whole input in one block. A recording is decoded here and
    analysed block by block where the inversion reads it (:func:`inversion_pass`), unless
    the network normalises by the whole input's statistics (then analysed here, into a file)."""
    spec = model.feature_spec
    if not in_path.is_file():
        raise DataError("input file not found", in_path)
    if in_path.suffix.lower() == ".npy":
        source = _checked_npy_features(in_path, spec, block_frames)
    else:
        from artic_sim.speech.chunked import decode_speech

        speech = decode_speech(in_path, tmp)
        source = FeatureSource(speech.n_frames, speech=speech, spec=spec)
        if spec.utterance_norm:  # read twice below: analysed once, into a file
            path = tmp / ".features.npy"
            with NpyAppender(path, speech.n_frames, (spec.width,), np.float32) as out:
                for f in source.blocks(block_frames or speech.n_frames):
                    out.append(f)
            source.remove(tmp)
            source = FeatureSource(speech.n_frames, path=path)
    if spec.utterance_norm:
        from artic_sim.inversion.chunked import utterance_statistics

        block = block_frames or source.n_frames
        source.statistics = utterance_statistics(source.blocks(block),
                                                 lambda: source.blocks(block))
    return source


def _checked_npy_features(path: Path, spec, block_frames: Optional[int]) -> FeatureSource:
    """A features .npy checked a block at a time (as ``validate_kind_features`` checks it
    whole); one that cannot be read in blocks is loaded and checked whole."""
    from artic_sim.speech.spectral import validate_kind_features

    try:
        shape, dtype = npy_shape(path)
        blockwise = len(shape) == 2 and dtype.kind in "fiu" and shape[0] > 0
    except (OSError, ValueError):
        blockwise = False
    if not blockwise:  # let the whole-array checks say what is wrong with it
        from artic_sim.io.arrays import load_npy

        validate_kind_features(load_npy(path, "features"), spec, path)
        raise DataError("features must be a (T, D) numeric array", path)  # pragma: no cover
    source = FeatureSource(int(shape[0]), path=path)
    block_frames = block_frames or source.n_frames
    for a in range(0, source.n_frames, block_frames):
        block = read_rows(path, a, a + block_frames)
        try:
            validate_kind_features(block, spec, path)
        except DataError as exc:
            raise DataError(_offset_frames(exc.problem, a), path) from None
    return source


def _offset_frames(problem: str, offset: int) -> str:
    """A block's "frame k" in a message as the input's frame number."""
    import re

    return re.sub(r"frame (\d+)", lambda m: f"frame {int(m.group(1)) + offset}", problem)


class _BlockInversion:
    """A worker's side of :func:`inversion_pass`: one block's features (with the network's
    context) and EMA, and the seconds spent."""

    def __init__(self, model, source: FeatureSource, n_frames: int):
        self.model, self.source, self.n_frames = model, source, n_frames
        self.busy_s = 0.0

    def block(self, a: int, b: int) -> np.ndarray:
        import time

        from artic_sim.inversion.chunked import predict_ema_blocks

        t0 = time.perf_counter()
        try:
            (_, ema), = predict_ema_blocks(self.model, self.source.read, self.n_frames, b - a,
                                           self.source.statistics, start=a, stop=b)
        finally:
            self.busy_s += time.perf_counter() - t0
        if ema.shape != (b - a, N_EMA) or not np.all(np.isfinite(ema)):
            raise DataError(f"the inversion returned {ema.shape} or non-finite values "
                            f"for the frames from {a}")
        return ema

    def busy(self) -> float:
        return self.busy_s


def inversion_workers(kind: Optional[str]) -> int:
    """How many workers share the blocks' features and inversion: 2 on 2+ CPUs."""
    import os

    return 2 if (os.cpu_count() or 1) > 1 and kind != "serial" else 1


def inversion_pass(model, source: FeatureSource, tmp: Path, block_frames: int,
                   kind: Optional[str] = None) -> tuple[Path, Optional[float]]:
    """(``tmp``/ema_pred.npy (T, 12) float32 cm, the workers' busy seconds or None when
    this thread did it all): the blocks' features and EMA, computed by
    :func:`inversion_workers` workers of ``kind`` (``artic_sim.run.workers``; None: the
    default, a fork) taking the blocks in turn."""
    import sys

    from artic_sim.run.workers import Worker, kind_for

    gl = "artic_sim.render.renderer" in sys.modules and sys.modules[
        "artic_sim.render.renderer"].gl_context_made()
    kind = kind_for("inversion", kind, fork_safe=not gl)
    n = source.n_frames
    starts = list(range(0, n, block_frames))
    if len(starts) == 1:
        kind = "serial"  # one block: nothing to share
    workers = [Worker(kind, _BlockInversion, model, source, n, name="artic-invert")
               for _ in range(inversion_workers(kind))]
    path = tmp / "ema_pred.npy"
    try:
        with NpyAppender(path, n, (N_EMA,), np.float32) as out:
            futures = [workers[i % len(workers)].submit("block", a, min(a + block_frames, n))
                       for i, a in enumerate(starts)]
            for future in futures:
                out.append(_result(future))
        busy = sum(_result(w.submit("busy")) for w in workers)
    finally:
        for w in workers:
            w.close()
    return path, None if kind == "serial" else busy


def _result(future):
    """A worker's result; its error as raised (an ArticError) or as one line."""
    from artic_sim.errors import ArticError

    try:
        return future.result()
    except ArticError:
        raise
    except Exception as exc:  # the worker itself failed (e.g. its process died)
        from artic_sim.run.workers import one_line

        raise DataError(f"the inversion worker failed: {one_line(exc)}") from None


def take_rows(path: Path, index: np.ndarray, block_frames: int = BLOCK_FRAMES) -> np.ndarray:
    """Rows ``index`` (sorted) of a .npy, read a block at a time."""
    n = npy_shape(path)[0][0]
    parts = []
    for a in range(0, n, block_frames):
        sel = index[(index >= a) & (index < a + block_frames)]
        if len(sel):
            parts.append(read_rows(path, a, a + block_frames)[sel - a])
    return np.concatenate(parts)


def calibration_of(ema_path: Path, articulator):
    """``estimate_calibration`` of the predicted EMA (see the module, 3)."""
    from artic_sim.articulator.calibrate import _coil_range_m, estimate_calibration, rest_frame_cm

    n = npy_shape(ema_path)[0][0]
    thin = 4000  # rest_frame_cm's own thinning (its default max_frames)
    if n <= RANGE_FRAMES:
        return estimate_calibration(read_rows(ema_path, 0, n), articulator)
    assert rest_frame_cm.__defaults__[-1] == thin
    # the frames rest_frame_cm would thin the whole input to: the same rest posture
    cal = estimate_calibration(take_rows(ema_path, np.linspace(0, n - 1, thin).astype(int)),
                               articulator)
    spread = take_rows(ema_path, np.unique(np.linspace(0, n - 1, RANGE_FRAMES).astype(int)))
    cal.coil_range_m = {"data": _coil_range_m(cal.ema_to_model_m(spread))}
    return cal


class RunningStats:
    """Per-coil mean and max of errors (k, 6) mm appended block by block."""

    def __init__(self):
        self.total, self.peak, self.n = np.zeros(len(COILS)), np.full(len(COILS), -np.inf), 0

    def add(self, err_mm: np.ndarray) -> None:
        self.total += err_mm.sum(axis=0)
        self.peak = np.maximum(self.peak, err_mm.max(axis=0))
        self.n += len(err_mm)

    def report(self) -> dict:
        return {c: {"mean_mm": float(self.total[i] / self.n), "max_mm": float(self.peak[i])}
                for i, c in enumerate(COILS)}


def midsagittal_mm(a_m, b_m) -> np.ndarray:
    """|a - b| in the (x, z) plane, mm, per coil: (k, 6)."""
    d = (np.asarray(a_m) - np.asarray(b_m))[..., [0, 2]]
    return 1000.0 * np.linalg.norm(d, axis=-1)


class BlockOutputs:
    """The run's per-frame arrays, appended a block at a time: ``activations.npy`` (T, M)
    float32 and the members of ``trajectories.npz`` (each its own hidden .npy until
    :meth:`finish` packs them), with the report's running statistics."""

    ANALYTIC = ("targets_m", "analytic_controls", "qpos_analytic", "coil_positions_analytic_m")
    PHYSICS = ("qpos_physics", "coil_positions_physics_m", "qpos_fit", "fit_residual_mm",
               "fit_unreachable", "muscle_activation")

    def __init__(self, tmp: Path, n_frames: int, articulator, physics: bool, ema_labels):
        nq, m = articulator.mj_model.nq, articulator.mj_model.nu
        shapes = {"times_s": (), "targets_m": (6, 3), "analytic_controls": (3,),
                  "qpos_analytic": (nq,), "coil_positions_analytic_m": (6, 3),
                  "qpos_physics": (nq,), "coil_positions_physics_m": (6, 3), "qpos_fit": (nq,),
                  "fit_residual_mm": (6,), "fit_unreachable": (), "muscle_activation": (m,)}
        names = ("times_s",) + self.ANALYTIC + (self.PHYSICS if physics else ())
        self.tmp, self.n_frames, self.physics = tmp, int(n_frames), physics
        self.members = {k: tmp / f".member_{k}.npy" for k in names}
        self.files = {k: NpyAppender(p, n_frames, shapes[k],
                                     bool if k == "fit_unreachable" else np.float64)
                      for k, p in self.members.items()}
        # the simulated EMA {label: (T, 12) cm} for the plots and the reference's scores
        self.hidden = {k: tmp / f".ema_{k}.npy" for k in ema_labels}
        if physics:
            self.files["activations"] = NpyAppender(tmp / "activations.npy", n_frames, (m,),
                                                    np.float32)
        for k, p in self.hidden.items():
            self.files["ema_" + k] = NpyAppender(p, n_frames, (N_EMA,), np.float64)
        self.analytic_error, self.fit_error, self.sim_error = (RunningStats(), RunningStats(),
                                                               RunningStats())
        self.unreachable, self.fit_time_s, self.deepest_m = 0, 0.0, 0.0
        self.joint_names = tuple(articulator.joint_names)
        self.muscle_names = tuple(articulator.muscle_names)

    def add(self, start: int, arrays: dict, ema_sim: dict) -> None:
        """Block ``start`` .. : {name: (k, ...)} of the members present, plus "activations"
        and "fit_time_s" with physics; ``ema_sim`` {"physics"/"analytic": (k, 12) cm}."""
        k = len(arrays["targets_m"])
        self.files["times_s"].append(np.arange(start, start + k) / FRAME_RATE_HZ)
        for name, value in arrays.items():
            if name in self.files:
                self.files[name].append(value)
        for name, ema in ema_sim.items():
            self.files["ema_" + name].append(ema)
        targets = arrays["targets_m"]
        self.analytic_error.add(midsagittal_mm(arrays["coil_positions_analytic_m"], targets))
        if self.physics:
            self.fit_error.add(arrays["fit_residual_mm"])
            self.sim_error.add(midsagittal_mm(arrays["coil_positions_physics_m"], targets))
            self.unreachable += int(np.sum(arrays["fit_unreachable"]))
            self.fit_time_s += float(np.sum(arrays["fit_time_s"]))

    def close(self) -> None:
        for f in self.files.values():
            f.close()

    def abort(self) -> None:
        for f in self.files.values():
            f.abort()

    def finish(self) -> None:
        """trajectories.npz from the members (then removed) and the name arrays."""
        extra = {"coil_names": np.array(COILS), "joint_names": np.array(self.joint_names)}
        if self.physics:
            extra["muscle_names"] = np.array(self.muscle_names)
        order = ["times_s", "targets_m", "analytic_controls", "qpos_analytic",
                 "coil_positions_analytic_m", "coil_names", "joint_names", *(
                     self.PHYSICS[:4] + ("fit_unreachable", "muscle_activation", "muscle_names")
                     if self.physics else ())]
        members = {**{k: str(p) for k, p in self.members.items()}, **extra}
        npz_from_files(self.tmp / "trajectories.npz", {k: members[k] for k in order})
        for p in (*self.members.values(), *self.hidden.values()):
            p.unlink(missing_ok=True)

    def ema_sim(self, stop: Optional[int] = None, step: int = 1) -> dict:
        """{label: simulated EMA (T, 12) cm}, every ``step``-th frame up to ``stop``."""
        return {k: read_every(p, step, stop) for k, p in self.hidden.items()}


def read_every(path: Path, step: int, stop: Optional[int] = None,
               block_frames: int = BLOCK_FRAMES) -> np.ndarray:
    """Every ``step``-th row (from row 0) of a .npy up to ``stop``, read a block at a time."""
    n = npy_shape(path)[0][0] if stop is None else int(stop)
    block = max(step, block_frames // step * step)
    return np.concatenate([read_rows(path, a, min(a + block, n))[::step]
                           for a in range(0, n, block)])


class VideoRows:
    """Trajectories at 200 Hz, given a block at a time, resampled to the video's frames as
    ``artic_sim.render.frames.resample_qpos`` resamples the whole trajectory: frame j
    shows t = j / fps, linear between the two 200 Hz frames around it (the last one held),
    quaternions renormalised."""

    def __init__(self, mj_model, n_frames: int, fps: float, labels):
        from artic_sim.render.video import n_video_frames

        self.n_frames, self.fps = int(n_frames), float(fps)
        self.n_video = n_video_frames(self.n_frames, FRAME_RATE_HZ, self.fps)
        self.labels = list(labels)
        self.quaternions = _quaternion_slices(mj_model)
        self.rows = {k: [] for k in self.labels}
        self.targets: list = []
        self._last: Optional[dict] = None  # the previous block's last frame
        self._start = 0  # first 200 Hz frame of the next block
        self._next = 0  # next video frame

    def add(self, block: dict, targets: np.ndarray) -> None:
        """The next block's {label: qpos (k, nq)} and targets (k, 6, 3) m."""
        k = len(targets)
        cur = {**block, "targets": targets}
        if self._last is not None:  # one frame of the block before, for the interpolation
            cur = {n: np.concatenate([self._last[n], v]) for n, v in cur.items()}
        first = self._start - (1 if self._last is not None else 0)
        stop = self._start + k
        j = np.arange(self._next, self.n_video)
        pos = np.clip(j / self.fps * FRAME_RATE_HZ, 0.0, self.n_frames - 1.0)
        lo = np.floor(pos).astype(int)
        hi = np.minimum(lo + 1, self.n_frames - 1)
        ready = hi < stop
        j, pos, lo, hi = j[ready], pos[ready], lo[ready], hi[ready]
        f = pos - lo
        for name, v in cur.items():
            w = f.reshape((-1,) + (1,) * (v.ndim - 1))
            out = (1.0 - w) * v[lo - first] + w * v[hi - first]
            if name == "targets":
                self.targets.append(out)
            else:
                for sl in self.quaternions:
                    out[:, sl] /= np.linalg.norm(out[:, sl], axis=1, keepdims=True)
                self.rows[name].append(out)
        self._next += len(j)
        self._last = {n: v[-1:] for n, v in cur.items()}
        self._start = stop

    def result(self) -> tuple[dict, np.ndarray]:
        """({label: qpos (N, nq)}, targets (N, 6, 3)) at the video's frames."""
        if self._next != self.n_video:
            raise DataError(f"{self._next} of {self.n_video} video frames resampled")
        return ({k: np.concatenate(v) for k, v in self.rows.items()},
                np.concatenate(self.targets))


def _quaternion_slices(mj_model) -> list:
    import mujoco

    out = []
    for j in range(mj_model.njnt):
        jt, adr = int(mj_model.jnt_type[j]), int(mj_model.jnt_qposadr[j])
        if jt == mujoco.mjtJoint.mjJNT_FREE:
            out.append(slice(adr + 3, adr + 7))
        elif jt == mujoco.mjtJoint.mjJNT_BALL:
            out.append(slice(adr, adr + 4))
    return out
