"""The video of a ``sim-animate`` run, set up by a background worker from before the fit on.

Rendering a video has a large fixed cost that does not depend on the trajectory: pyrender's
import, the scene and its GL context, the first frame's shader compilation and the
encoder's start-up. ``VideoJob`` hands that to a worker (``artic_sim.run.workers``: a
forked process by default, where pyrender is imported with SciPy hidden; a thread where
this process has made a GL context already) while this one inverts, fits and simulates;
:meth:`VideoJob.render` then hands over the trajectories, the worker renders the frames
(with a helper of its own for ``processes=2``: ``artic_sim.render.frames.VideoFrames``) and
feeds them to ffmpeg, and the call returns when the MP4 is written. The frames never come
back to this process. Every kind of worker gives the same pixels
(tests/run/test_video_job.py).

The job writes only inside the run's temporary folder (the MP4 atomically, via
``VideoWriter``); :meth:`VideoJob.cancel` stops it and waits for it, so a failed run can
remove that folder with nothing left writing into it.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import numpy as np

from artic_sim.errors import ArticError, RenderError

CHUNK_FRAMES = 4  # frames per call to the worker (the progress bar moves by as many)


@dataclass(frozen=True)
class VideoSpec:
    """What to make. Sizes in pixels, rates in frames per second.

    out_path: the .mp4 to write (None: PNG frames only). labels: one row of views per
    label (e.g. "physics" above "analytic"). width, height: one panel's nominal size: the
    frame is ``frame_size``, laid out by ``artic_sim.render.layout`` (a large cutaway, the
    other views, the speech strip when there is audio).
    audio_path: speech muxed into the MP4, or None. png_dir: every frame as PNG too, or None.
    processes: 1, 2 (a helper renders every other frame) or None (2 on 2+ CPUs).
    helper_kind: the helper's worker kind (None: the default, ``artic_sim.run.workers``)."""

    out_path: Optional[Path]
    labels: tuple
    width: int
    height: int
    fps: float
    audio_path: Optional[Path] = None
    png_dir: Optional[Path] = None
    views: tuple = ("midsagittal", "three_quarter")
    msaa_samples: int = 4
    processes: Optional[int] = 1
    helper_kind: Optional[str] = None

    @property
    def frame_size(self) -> tuple[int, int]:
        """(width, height) of a whole video frame: the nominal panels side by side, rows
        stacked."""
        return self.width * len(self.views), self.height * len(self.labels)


class VideoJob:
    """A run's video, set up by a worker from construction on (see the module).

    ``VideoJob(articulator, spec)`` starts the worker at once; ``render(rows, targets_m,
    bar)`` hands over the trajectories at the video rate and returns the number of frames
    once the MP4 is written (RenderError with the worker's one-line message if it failed);
    ``cancel()`` stops it. ``kind``: "fork", "thread" or "serial" (None: the default).
    ``setup_s`` is how long the worker's set-up took (None when it ran in this thread)."""

    def __init__(self, articulator, spec: VideoSpec, kind: Optional[str] = None):
        from artic_sim.render.renderer import gl_context_made
        from artic_sim.run.workers import Worker, kind_for

        self.spec = spec
        self.kind = kind_for("video", kind, fork_safe=not gl_context_made())
        self.setup_s: Optional[float] = None
        self.worker = Worker(self.kind, _VideoWork, articulator, spec, self.kind == "fork",
                             name="artic-video")

    def render(self, rows: dict, targets_m: Optional[np.ndarray] = None, bar=None) -> int:
        """Render and encode; ``bar`` (tqdm-like, or None) advances per frame."""
        n = len(next(iter(rows.values())))
        if bar is not None:
            bar.reset(total=n)
        try:
            self.worker.made.result()  # the set-up's error, if it failed
            self.worker.submit("set_rows", rows, targets_m)
            chunks = [self.worker.submit("write", j, min(j + CHUNK_FRAMES, n))
                      for j in range(0, n, CHUNK_FRAMES)]
            for chunk in chunks:
                done = chunk.result()
                if bar is not None:
                    bar.update(done)
            n_written, setup_s = self.worker.call("finish")
        except RenderError:
            raise
        except ArticError as exc:
            raise RenderError(str(exc)) from None
        except Exception as exc:  # the worker itself failed (e.g. its process died)
            from artic_sim.run.workers import one_line

            raise RenderError(f"the video worker failed: {one_line(exc)}",
                              self.spec.out_path) from None
        finally:
            self.cancel()
        self.setup_s = None if self.kind == "serial" else setup_s
        return n_written

    def cancel(self) -> None:
        """Stop the job (it aborts the encoder, deleting its temporary MP4) and wait."""
        self.worker.close("abort")


class _VideoWork:
    """The worker's side: the renderers (warmed up) and the encoder, made at once; then
    the frames written a chunk at a time."""

    def __init__(self, articulator, spec: VideoSpec, hide_scipy: bool):
        from artic_sim.render.frames import VideoFrames
        from artic_sim.render.pyrender_patches import import_pyrender_without_scipy
        from artic_sim.render.video import VideoWriter

        t0 = time.perf_counter()
        if hide_scipy:  # a process that does nothing but render
            import_pyrender_without_scipy()
        self.spec = spec
        self.writer = None
        # the renderers first (a forked helper must not inherit the encoder's pipe)
        self.frames = VideoFrames(articulator, None, None, *spec.frame_size,
                                  views=spec.views, msaa_samples=spec.msaa_samples,
                                  processes=spec.processes, labels=spec.labels,
                                  helper_kind=spec.helper_kind, fps=spec.fps,
                                  audio_path=spec.audio_path)
        try:
            self.frames.warm_up()
            if spec.out_path is not None:
                self.writer = VideoWriter(spec.out_path, *spec.frame_size, spec.fps,
                                          spec.audio_path)
        except BaseException:
            self.frames.close()
            raise
        self.setup_s = time.perf_counter() - t0
        self._frames = None

    def set_rows(self, rows: dict, targets_m) -> None:
        self.frames.set_rows(rows, targets_m)
        if self.spec.png_dir is not None:
            Path(self.spec.png_dir).mkdir(parents=True, exist_ok=True)
        self._frames = iter(self.frames)

    def write(self, start: int, stop: int) -> int:
        """Render frames ``start`` .. ``stop - 1`` (the next ones) into the encoder and/or
        PNGs; returns how many."""
        from artic_sim.render.video import write_png

        for j in range(start, stop):
            frame = next(self._frames)
            if self.writer is not None:
                self.writer.append(frame)
            if self.spec.png_dir is not None:
                write_png(Path(self.spec.png_dir) / f"frame_{j:05d}.png", frame)
        return stop - start

    def finish(self) -> tuple:
        """(frames written, set-up seconds), the MP4 moved into place."""
        writer, self.writer = self.writer, None
        if writer is not None:
            writer.close()
        return self.frames.n_frames, self.setup_s

    def abort(self) -> None:
        """Abort the encoder (no MP4 left) and free the renderers."""
        if self.writer is not None:
            self.writer.abort()
            self.writer = None
        self.frames.close()
