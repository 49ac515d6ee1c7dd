"""The simulation of a fit's controls, run by a background worker while the fit goes on.

The fit is sequential, and so is the simulation, but frame k of the simulation needs only
the fit's frames up to k (its controls come from the activations of frames k - 1 and k:
``artic_sim.physics.muscle_activation.ControlStream``). The fit's callback
(:meth:`SimulationBesideFit.on_frame`) hands the fitted activations, a batch at a time, to
a worker (``artic_sim.run.workers``: a thread by default; MuJoCo's step releases the GIL)
made at the first frame, which turns them into controls (:class:`BatchedControls`) and
steps MuJoCo on them (``artic_sim.physics.simulate.Simulation``); when the fit ends,
:meth:`result` collects the trajectories. The result is the same, bit for bit, as
``simulate`` on ``FitResult.controls`` afterwards, whatever the worker
(tests/run/test_simulation_beside_fit.py).
"""

from __future__ import annotations

import time
from typing import Optional

import numpy as np

from artic_sim.conventions import FRAME_RATE_HZ
from artic_sim.errors import ArticError, SimulationError

BATCH_FRAMES = 16  # fitted frames per call to the worker (the last call may have fewer)


class SimulationBesideFit:
    """Simulate a fit's frames as they are fitted (see the module).

    ``beside = SimulationBesideFit(articulator, n_frames)``; pass ``beside.on_frame`` to
    ``fit_activations(..., on_frame=...)``; then ``beside.result()`` (a SimulationResult,
    started at the fit's first posture and activations, as the pipeline's simulation is),
    or ``beside.cancel()`` if the fit failed. ``kind``: "thread", "fork" or "serial"
    (``artic_sim.run.workers``; None: the default). ``busy_s``: the worker's time."""

    def __init__(self, articulator, n_frames: int, frame_rate_hz: float = FRAME_RATE_HZ,
                 kind: Optional[str] = None, batch_frames: int = BATCH_FRAMES,
                 capacity: Optional[int] = None):
        from artic_sim.run.workers import kind_for

        self.articulator = articulator
        self.n_frames = int(n_frames)
        # frames the worker holds before take() hands them back (None: all of them)
        self.capacity = self.n_frames if capacity is None else min(int(capacity), self.n_frames)
        self.frame_rate_hz = float(frame_rate_hz)
        self.batch_frames = max(1, int(batch_frames))
        self.kind = kind_for("simulation", kind)
        self.busy_s: Optional[float] = None
        self.worker = None  # made at the first frame
        self._pending: list = []  # fitted activations not handed over yet
        self._steps: list = []  # the Futures of the handed-over batches
        self._next = 0

    def on_frame(self, k: int, activations: np.ndarray, qpos: np.ndarray) -> None:
        """The fit's callback: frame ``k`` was fitted to ``activations`` (M,) at ``qpos``."""
        if k != self._next:
            raise SimulationError(f"fitted frames out of order: got {k}, expected {self._next}")
        self._next += 1
        if k == 0:
            from artic_sim.run.workers import Worker

            start = (np.array(qpos, dtype=float), np.array(activations, dtype=float))
            self.worker = Worker(self.kind, _Stepper, self.articulator, self.capacity,
                                 self.frame_rate_hz, *start, name="artic-simulate")
        self._pending.append(np.array(activations, dtype=float))
        if len(self._pending) >= self.batch_frames:
            self._hand_over()

    def _hand_over(self) -> None:
        rows, self._pending = np.array(self._pending), []
        self._steps.append(self.worker.submit("step", rows))

    def _collect(self, method: str):
        """Hand over the pending frames, wait for every batch, then ``method``'s result."""
        if self.worker is None:
            raise SimulationError("no fitted frames to simulate")
        try:
            if self._pending:
                self._hand_over()
            for future in (self.worker.made, *self._steps):  # the first failure, as raised
                future.result()
            self._steps = []
            return self.worker.call(method)
        except ArticError as exc:
            self.cancel()
            raise SimulationError(exc.problem, exc.path) from None
        except Exception as exc:  # the worker itself failed (e.g. its process died)
            from artic_sim.run.workers import one_line

            self.cancel()
            raise SimulationError(f"the simulating worker failed: {one_line(exc)}") from None

    def take(self) -> dict:
        """The frames simulated since the last ``take`` (all those fitted so far):
        {"qpos" (k, nq), "coil_positions_m" (k, 6, 3), "tendon_lengths_m", "muscle_activation"
        (k, M), "max_contact_penetration_m" (over the run so far)}; the worker's buffer is
        then reused, so a run of any length holds ``capacity`` frames at most."""
        return self._collect("take")

    def result(self):
        """The SimulationResult of every fitted frame (SimulationError as the simulation
        raised it, naming the frame)."""
        if self._next != self.n_frames:
            raise SimulationError(f"the fit gave {self._next} of {self.n_frames} frames")
        try:
            sim, self.busy_s = self._collect("result")
        finally:
            self.cancel()
        return sim

    def close(self) -> float:
        """Stop the worker after the last ``take``; returns its busy seconds."""
        try:
            self.busy_s = self._collect("busy") if self.worker is not None else 0.0
        finally:
            self.cancel()
        return self.busy_s

    def cancel(self) -> None:
        """Stop the worker (the fit failed or was interrupted) and wait for it."""
        if self.worker is not None:
            self.worker.close()


class _Stepper:
    """The worker's side: a Simulation started at the fit's first posture and activations,
    stepped a batch of fitted activations at a time; after a failure the later batches
    are skipped (the failure is the first batch's Future's error)."""

    def __init__(self, articulator, n_frames: int, frame_rate_hz: float, q0, a0):
        from artic_sim.physics.muscle_activation import MuscleActivation
        from artic_sim.physics.simulate import Simulation

        t0 = time.perf_counter()
        self.sim = Simulation(articulator, n_frames, frame_rate_hz, q0, a0)
        self.controls = BatchedControls(MuscleActivation(articulator.mj_model, frame_rate_hz), a0)
        self.n_muscles = articulator.mj_model.nu
        self.failed = False
        self.offset = 0  # frames handed back by take()
        self.busy_s = time.perf_counter() - t0

    def step(self, activations: np.ndarray) -> None:
        """Simulate the frames whose fitted activations are ``activations`` (B, M): their
        controls, checked as ``simulate`` checks its input, one frame each."""
        from artic_sim.physics.simulate import check_activations

        if self.failed:
            return
        t0 = time.perf_counter()
        try:
            for row in check_activations(self.controls.take(activations), self.n_muscles):
                self.sim.step(row)
        except SimulationError as exc:
            self.failed = True
            if self.offset:  # the buffers were rewound: the frame number is the block's
                raise SimulationError(f"{exc.problem} (counted from frame {self.offset})",
                                      exc.path) from None
            raise
        except BaseException:
            self.failed = True
            raise
        finally:
            self.busy_s += time.perf_counter() - t0

    def result(self):
        """(SimulationResult, busy s) of the frames stepped."""
        return self.sim.result(), self.busy_s

    def busy(self) -> float:
        return self.busy_s

    def take(self) -> dict:
        """The frames stepped since the last take (copies); the Simulation's buffers are
        rewound (its MuJoCo state goes on), so the next frames fill them again."""
        sim, k = self.sim, self.sim.k
        out = {"qpos": sim.qpos[:k].copy(), "coil_positions_m": sim.coils[:k].copy(),
               "tendon_lengths_m": sim.tendons[:k].copy(),
               "muscle_activation": sim.act[:k].copy(),
               "max_contact_penetration_m": max(0.0, sim.deepest)}
        sim.k = 0
        self.offset += k
        return out


class BatchedControls:
    """``MuscleActivation.controls(activations, a0)`` a batch of frames at a time, bit for bit.

    While every target so far was reachable, a batch is solved at once by
    ``MuscleActivation.controls`` started from the previous target (what the whole-sequence
    call does for those frames); from the first batch with a target out of reach, a
    ``ControlStream`` (in the state of one that solved every frame so far) solves the
    frames one after another. Memory does not grow with the number of frames.
    """

    TOL = 1e-9  # the reach tolerance, as MuscleActivation.controls and ControlStream use it

    def __init__(self, activation, a0):
        self.activation = activation
        self.previous = np.array(a0, dtype=float)  # the last target (while all were reachable)
        self.stream = None  # the ControlStream, once a target was out of reach

    def take(self, targets: np.ndarray) -> np.ndarray:
        """Controls (B, M) of the next frames, whose targets are ``targets`` (B, M)."""
        targets = np.asarray(targets, dtype=float)
        if self.stream is None:
            act = self.activation
            u = act.controls(targets, act_init=self.previous, tol=self.TOL)
            starts = np.vstack([self.previous[None], targets[:-1]])
            if np.abs(act.after_frame(starts, u) - targets).max() <= self.TOL:
                self.previous = targets[-1]
                return u
            from artic_sim.physics.muscle_activation import ControlStream

            # a stream that has solved every frame so far from the previous target is in
            # the state of one started at the last of them
            self.stream = ControlStream(act, self.previous, tol=self.TOL)
        return np.array([self.stream.next(target) for target in targets])
