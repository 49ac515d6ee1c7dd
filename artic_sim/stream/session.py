"""Live speech to articulation: audio blocks in, EMA, activations and the simulated state out.

A :class:`StreamSession` takes 16 kHz mono samples a block at a time (``push``) and, for
each block, runs every stage on the frames that block completes:

1. features of the frames whose analysis window has fully arrived
   (:class:`artic_sim.stream.features.StreamingFeatures`, 12.5 ms past the frame centre);
2. the causal inversion network with its per-layer state (:class:`StreamingTCN`): output
   frame t once input frame t + L has arrived (L = the model's ``lookahead_frames``); the
   statics, de-normalised and through the model's output affine map (no MLPG, which
   smooths over the whole utterance);
3. the calibration (fixed in advance: a causal run cannot estimate it from the whole
   utterance) to model-frame coil targets, and the analytic pose as each frame's
   restart posture (:class:`AnalyticStart`: ``artic_sim.fit.initial_postures``' postures);
4. the activation fit frame after frame with its state carried across blocks
   (``artic_sim.run.chunked_fit.BlockFit``: the frames of one ``fit_activations`` call) and
   the MuJoCo simulation of each fitted frame (``artic_sim.run.simulation_beside_fit``,
   in this thread, its frames taken back every block).

``finish()`` flushes the end (the last frames' analysis windows, the network's lookahead).

Falling behind (the catch-up rule). Every block's compute is timed, and from it the
backlog a live source would build up (``artic_sim.stream.timing``: the work still queued
when the next block arrives). While that backlog exceeds ``max_backlog_ms``, the next
block is not fitted: its frames keep the last fitted activations and posture
(``BlockFit.hold``), the simulation steps on with those activations, so the articulators
hold still rather than jump, and the features, the network and the simulation (whose
state must not skip) run as usual, and the whole blocks the backlog stands for, queued at
a live source, are taken with it in one push (:meth:`StreamSession.queued_blocks`, at most
:data:`MAX_MERGED_BLOCKS`): held blocks skip the fit, and the features and the network
cost less per frame in one call for many frames than in one call per block (each call has
its fixed cost), so a push of k held blocks costs far less than k blocks, and the
backlog drains even where held blocks one at a time would not keep up (a machine loaded
beyond its cores). The delay then stays bounded instead of growing. Held frames are flagged
(``fit_held``) and counted in the report; the first block with a fit never holds. ``max_backlog_ms`` None
(or inf) never holds, so the result does not depend on the timing: a file fed as fast as
it can go.

Latency. Output frame t (centred at t x 5 ms) needs audio up to t x 5 ms + L x 5 ms +
12.5 ms, and that sample is processed when its block is complete: the algorithmic latency is
L x 5 ms + 12.5 ms + the block length (:func:`algorithmic_latency_ms`), plus the block's
compute time, which the session measures per block.
"""

from __future__ import annotations

from typing import Optional

import numpy as np

from artic_sim.conventions import AUDIO_RATE_HZ, FRAME_RATE_HZ
from artic_sim.errors import DataError, ModelError
from artic_sim.stream.timing import StageClock

FRAME_MS = 1000.0 / FRAME_RATE_HZ
MAX_MERGED_BLOCKS = 50  # blocks one push takes at most while catching up


def algorithmic_latency_ms(lookahead_frames: int, block_ms: float) -> dict:
    """{"total", "network_lookahead", "feature_window", "block"} in ms (see the module)."""
    from artic_sim.stream.features import LOOKAHEAD_S

    parts = {"network_lookahead": lookahead_frames * FRAME_MS, "feature_window": 1000.0 * LOOKAHEAD_S,
             "block": float(block_ms)}
    return {"total": sum(parts.values()), **parts}


def check_streaming_model(model) -> None:
    """ModelError unless ``model`` (an InversionModel) can run live: a causal TCN, one input
    frame per step, no per-utterance normalisation."""
    arch = model.config["architecture"]
    if arch.get("kind") != "tcn" or not arch.get("causal"):
        raise ModelError(f"artic stream needs a causal TCN (architecture causal: true, trained e.g. with "
                         f"recipes/configs/stream_tcn_lsf.json), this is a non-causal {arch.get('kind')}",
                         model.path)
    if model.feature_spec.utterance_norm:
        raise ModelError("the model normalises each utterance as a whole: it cannot run live", model.path)


class StreamSession:
    """See the module. ``model``: an InversionModel (causal TCN); ``articulator``: an
    ArticulatorModel and ``calibration`` a Calibration, or both None for EMA only.
    ``block_ms``: the blocks' length, against which the backlog is counted;
    ``max_backlog_ms``: the catch-up rule (None or inf: never hold)."""

    def __init__(self, model, articulator=None, calibration=None, source=None,
                 block_ms: float = 10.0, max_backlog_ms: Optional[float] = None):
        from artic_sim.stream.features import StreamingFeatures
        from artic_sim.stream.network import StreamingTCN
        from artic_sim.stream.timing import BlockTimes

        check_streaming_model(model)
        if (articulator is None) != (calibration is None):
            raise ValueError("articulator and calibration go together")
        self.model, self.articulator, self.calibration = model, articulator, calibration
        self.features = StreamingFeatures(model.feature_spec, source)
        self.network = StreamingTCN(model.forward_network)
        self.times = BlockTimes(block_ms / 1000.0)
        self.max_backlog_s = None if max_backlog_ms is None or not np.isfinite(max_backlog_ms) \
            else float(max_backlog_ms) / 1000.0
        self.frames = 0  # output frames emitted
        self.held_frames = 0  # frames held instead of fitted (the catch-up rule)
        self._fit = self._beside = self._start = None
        if articulator is not None:
            from artic_sim.run.chunked_fit import BlockFit
            from artic_sim.run.simulation_beside_fit import SimulationBesideFit

            self._fit = BlockFit(articulator)
            # an open-ended run: the frame count is not known; take() empties the buffer each block
            self._beside = SimulationBesideFit(articulator, 1 << 62, FRAME_RATE_HZ, kind="serial", capacity=4096)
            self._start = AnalyticStart(articulator, getattr(calibration, "rest_ema_cm", None))

    @property
    def lookahead_frames(self) -> int:
        return self.network.lookahead_frames

    def behind(self) -> bool:
        """Whether the next block holds the posture instead of fitting (see the module)."""
        return (self.max_backlog_s is not None and self._fit is not None and self._fit.frames > 0
                and self.times.backlog_s > self.max_backlog_s)

    def queued_blocks(self) -> int:
        """While behind, the whole blocks a live source has queued (the backlog's, at most
        MAX_MERGED_BLOCKS - 1): the caller pushes them with the next one (see the module)."""
        if not self.behind():
            return 0
        return min(MAX_MERGED_BLOCKS - 1, int(self.times.backlog_s / self.times.block_s))

    def push(self, samples, sink=None) -> dict:
        """One block of 16 kHz samples (or several, queued ones taken together) -> {name:
        the new frames' rows} (:func:`row_shapes`; without an articulator only "ema_cm");
        ``sink(frames)`` (e.g. the output files) runs inside the block's timing, as its
        "outputs" stage."""
        clock = StageClock()  # every stage's wall-clock and CPU time, from the block's start
        hold = self.behind()
        blocks = max(1, -(-np.size(samples) // round(AUDIO_RATE_HZ * self.times.block_s)))  # a short last one counts
        out = self._frames_of(self.features.push(samples), clock, flush=False, hold=hold)
        if sink is not None:
            sink(out)
            clock.lap("outputs")
        self.times.add(*clock.elapsed(), clock.wall, hold, blocks, cpu_stages=clock.cpu)
        return out

    def finish(self, n_frames: Optional[int] = None) -> dict:
        """The last frames (see StreamingFeatures.finish for ``n_frames``); not timed as a
        block, never held."""
        out = self._frames_of(self.features.finish(n_frames), StageClock(), flush=True, hold=False)
        if self._beside is not None:
            self._beside.close()
        return out

    def close(self) -> None:
        """Stop the simulation's worker (a run given up)."""
        if self._beside is not None:
            self._beside.cancel()

    def _frames_of(self, feats: np.ndarray, clock, flush: bool, hold: bool) -> dict:
        """The network's, the fit's and the simulation's frames of ``feats``, each stage
        lapped on ``clock`` (a StageClock)."""
        clock.lap("features")
        y = self.network.push(self.model.network_inputs(feats)) if len(feats) else \
            np.zeros((0, self.model.forward_network.n_out), np.float32)
        if flush:
            y = np.concatenate([y, self.network.finish()])
        ema = self.model.ema_from_targets_cm(np.asarray(self.model.output_norm.invert(y), dtype=np.float64),
                                             use_mlpg=False)
        clock.lap("network")
        out = {"ema_cm": ema}
        if self._fit is not None:
            out.update(self._physics(ema, clock, hold))
        self.frames += len(ema)
        return out

    def _physics(self, ema: np.ndarray, clock, hold: bool) -> dict:
        if len(ema) == 0:  # no frame: the fit and the simulation are not lapped (they count 0)
            return {k: np.zeros((0, *shape), dtype) for k, (shape, dtype) in row_shapes(self.articulator).items()
                    if k != "ema_cm"}
        if not np.all(np.isfinite(ema)):
            raise DataError(f"the inversion gave non-finite EMA near frame {self.frames}")
        e = ema.astype(np.float64)
        targets = np.asarray(self.calibration.ema_to_model_m(e), dtype=np.float64)
        if hold:
            fit = self._fit.hold(targets, on_frame=self._beside.on_frame)
            self.held_frames += len(e)
        else:
            # the analytic pose only where a frame restarts (BlockFit calls it then)
            fit = self._fit.fit(targets, lambda: self._start(e), on_frame=self._beside.on_frame)
        clock.lap("fit")
        sim = self._beside.take()
        clock.lap("simulation")
        return {"targets_m": targets, "activations": fit.activations, "qpos_fit": fit.qpos,
                "fit_residual_mm": fit.residual_mm, "fit_held": np.full(len(e), hold),
                "qpos": sim["qpos"], "coil_positions_m": sim["coil_positions_m"],
                "muscle_activation": sim["muscle_activation"]}


class AnalyticStart:
    """Each block's restart postures for the fit: the analytic Eq. 4-6 pose of its EMA, as
    ``artic_sim.fit.initial_postures`` gives it (bit for bit), with the model's geometry and
    unit responses computed once instead of every block; None (the fit's rest posture)
    where the model lacks what the mapping needs."""

    def __init__(self, articulator, rest_ema_cm=None):
        from artic_sim.articulator import analytic

        self.rest = None if rest_ema_cm is None else np.asarray(rest_ema_cm, dtype=float)
        try:
            self.geometry = analytic.AnalyticGeometry.from_model(articulator)
            self.pose = analytic.AnalyticPose(articulator)
        except (AttributeError, KeyError):
            self.pose = None

    def __call__(self, ema_cm: np.ndarray) -> Optional[np.ndarray]:
        from artic_sim.articulator.analytic import analytic_controls

        if self.pose is None:
            return None
        q = self.pose(analytic_controls(ema_cm, self.geometry, self.rest))
        return q if np.all(np.isfinite(q)) else None


def row_shapes(articulator=None) -> dict:
    """{name: (row shape, dtype)} of the frames a session gives: "ema_cm" (cm), and with an
    articulator the coil "targets_m", the fit's "activations", "qpos_fit", "fit_residual_mm"
    and "fit_held" (the frame was held, not fitted), the simulated "qpos",
    "coil_positions_m" and "muscle_activation"."""
    shapes = {"ema_cm": ((12,), np.float64)}
    if articulator is not None:
        m, n_coils = articulator.mj_model, len(articulator.coil_site_ids)
        shapes.update({"targets_m": ((n_coils, 3), np.float64), "activations": ((m.nu,), np.float64),
                       "qpos_fit": ((m.nq,), np.float64), "fit_residual_mm": ((n_coils,), np.float64),
                       "fit_held": ((), bool), "qpos": ((m.nq,), np.float64),
                       "coil_positions_m": ((n_coils, 3), np.float64), "muscle_activation": ((m.na,), np.float64)})
    return shapes


def block_samples(block_ms: float) -> int:
    """Samples per block at 16 kHz (DataError unless 1 ms <= block <= 1 s)."""
    if not 1.0 <= float(block_ms) <= 1000.0:
        raise DataError(f"--block-ms must be in [1, 1000], got {block_ms}")
    return int(round(AUDIO_RATE_HZ * float(block_ms) / 1000.0))
