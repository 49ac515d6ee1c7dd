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
   restart posture (``artic_sim.fit.initial_postures``);
4. the activation fit frame after frame with its state carried across blocks
   (``artic_sim.run.chunked_fit.BlockFit``: the frames of one ``fit_activations`` call) and
   the MuJoCo simulation of each fitted frame (``artic_sim.run.simulation_beside_fit``,
   in this thread, its frames taken back every block).

``finish()`` flushes the end (the last frames' analysis windows, the network's lookahead).

Latency. Output frame t (centred at t x 5 ms) needs audio up to t x 5 ms + L x 5 ms +
12.5 ms, and that sample is processed when its block is complete: the algorithmic latency is
L x 5 ms + 12.5 ms + the block length (:func:`algorithmic_latency_ms`), plus the block's
compute time, which the session measures per block.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from artic_sim.conventions import AUDIO_RATE_HZ, FRAME_RATE_HZ
from artic_sim.errors import DataError, ModelError

FRAME_MS = 1000.0 / FRAME_RATE_HZ
OUTPUTS = ("ema_cm", "targets_m", "activations", "qpos_fit", "fit_residual_mm", "qpos", "coil_positions_m",
           "muscle_activation")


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


@dataclass
class BlockTimes:
    """Compute seconds of each pushed block, total (wall clock and this thread's CPU time:
    on a shared machine the wall clock also counts the time other processes held the CPU)
    and per stage (wall clock)."""

    total: list = field(default_factory=list)
    cpu: list = field(default_factory=list)
    stages: dict = field(default_factory=lambda: {k: [] for k in ("features", "network", "fit", "simulation")})

    def summary(self, block_s: float) -> dict:
        def stats(v):
            a = 1000.0 * np.asarray(v, dtype=float)
            if a.size == 0:
                return {"mean": None, "p95": None, "max": None}
            return {"mean": float(a.mean()), "p95": float(np.percentile(a, 95)), "max": float(a.max())}

        out = {"blocks": len(self.total), **stats(self.total)}
        out["over_block_length"] = int(np.sum(np.asarray(self.total) > block_s))
        out["real_time_factor"] = (float(np.mean(self.total)) / block_s) if self.total else None
        out["cpu"] = stats(self.cpu)
        out["stages"] = {k: stats(v) for k, v in self.stages.items()}
        return out


class StreamSession:
    """See the module. ``model``: an InversionModel (causal TCN); ``articulator``: an
    ArticulatorModel and ``calibration`` a Calibration, or both None for EMA only."""

    def __init__(self, model, articulator=None, calibration=None, source=None):
        from artic_sim.stream.features import StreamingFeatures
        from artic_sim.stream.network import StreamingTCN

        check_streaming_model(model)
        if (articulator is None) != (calibration is None):
            raise ValueError("articulator and calibration go together")
        self.model, self.articulator, self.calibration = model, articulator, calibration
        self.features = StreamingFeatures(model.feature_spec, source)
        self.network = StreamingTCN(model.forward_network)
        self.times = BlockTimes()
        self.frames = 0  # output frames emitted
        self._fit = self._beside = None
        self._rest = None
        if articulator is not None:
            from artic_sim.run.chunked_fit import BlockFit
            from artic_sim.run.simulation_beside_fit import SimulationBesideFit

            self._fit = BlockFit(articulator)
            # an open-ended run: the frame count is not known; take() empties the buffer each block
            self._beside = SimulationBesideFit(articulator, 1 << 62, FRAME_RATE_HZ, kind="serial", capacity=4096)
            rest = getattr(calibration, "rest_ema_cm", None)
            self._rest = None if rest is None else np.asarray(rest, dtype=float)

    @property
    def lookahead_frames(self) -> int:
        return self.network.lookahead_frames

    def push(self, samples) -> dict:
        """One block of 16 kHz samples -> {name: the new frames' rows} (OUTPUTS; without an
        articulator only "ema_cm"); timed."""
        t0, c0 = time.perf_counter(), time.thread_time()
        feats = self.features.push(samples)
        out = self._frames_of(feats, t0, flush=False)
        self.times.total.append(time.perf_counter() - t0)
        self.times.cpu.append(time.thread_time() - c0)
        return out

    def finish(self, n_frames: Optional[int] = None) -> dict:
        """The last frames (see StreamingFeatures.finish for ``n_frames``); not timed as a block."""
        t0 = time.perf_counter()
        out = self._frames_of(self.features.finish(n_frames), t0, flush=True)
        if self._beside is not None:
            self._beside.close()
        return out

    def close(self) -> None:
        """Stop the simulation's worker (a run given up)."""
        if self._beside is not None:
            self._beside.cancel()

    def _frames_of(self, feats: np.ndarray, t0: float, flush: bool) -> dict:
        st = self.times.stages
        t1 = time.perf_counter()
        st["features"].append(t1 - t0)
        y = self.network.push(self.model.network_inputs(feats)) if len(feats) else \
            np.zeros((0, self.model.forward_network.n_out), np.float32)
        if flush:
            y = np.concatenate([y, self.network.finish()])
        ema = self.model.ema_from_targets_cm(np.asarray(self.model.output_norm.invert(y), dtype=np.float64),
                                             use_mlpg=False)
        t2 = time.perf_counter()
        st["network"].append(t2 - t1)
        out = {"ema_cm": ema}
        if self._fit is not None:
            out.update(self._physics(ema))
        self.frames += len(ema)
        return out

    def _physics(self, ema: np.ndarray) -> dict:
        from artic_sim.fit.api import initial_postures

        st = self.times.stages
        t0 = time.perf_counter()
        if len(ema) == 0:
            block = {"targets_m": np.zeros((0, 6, 3)), "activations": np.zeros((0, self.articulator.mj_model.nu)),
                     "qpos_fit": np.zeros((0, self.articulator.mj_model.nq)), "fit_residual_mm": np.zeros((0, 6))}
            st["fit"].append(0.0)
            st["simulation"].append(0.0)
            return {**block, **self._empty_simulation()}
        if not np.all(np.isfinite(ema)):
            raise DataError(f"the inversion gave non-finite EMA near frame {self.frames}")
        targets = np.asarray(self.calibration.ema_to_model_m(ema.astype(np.float64)), dtype=np.float64)
        start = initial_postures(self.articulator, ema.astype(np.float64), self._rest)
        fit = self._fit.fit(targets, start, on_frame=self._beside.on_frame)
        t1 = time.perf_counter()
        sim = self._beside.take()
        st["fit"].append(t1 - t0)
        st["simulation"].append(time.perf_counter() - t1)
        return {"targets_m": targets, "activations": fit.activations, "qpos_fit": fit.qpos,
                "fit_residual_mm": fit.residual_mm,
                "qpos": sim["qpos"], "coil_positions_m": sim["coil_positions_m"],
                "muscle_activation": sim["muscle_activation"]}

    def _empty_simulation(self) -> dict:
        m = self.articulator.mj_model
        return {"qpos": np.zeros((0, m.nq)), "coil_positions_m": np.zeros((0, len(self.articulator.coil_site_ids), 3)),
                "muscle_activation": np.zeros((0, m.na))}


def block_samples(block_ms: float) -> int:
    """Samples per block at 16 kHz (DataError unless 1 ms <= block <= 1 s)."""
    if not 1.0 <= float(block_ms) <= 1000.0:
        raise DataError(f"--block-ms must be in [1, 1000], got {block_ms}")
    return int(round(AUDIO_RATE_HZ * float(block_ms) / 1000.0))
