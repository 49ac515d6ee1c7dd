"""The activation fitter: every frame of a clip, warm-started from the frame before.

The NLP of artic_sim.fit.problem is built once for a model, with targets, ``a_prev`` and
history as parameters, and solved per frame warm-started from the previous frame; the first
frame, and any frame after a failed one, start quasi-statically from ``initial_qpos[k]``
(e.g. the analytic Eq. 4-6 pose) with the activations that best hold that pose (bounded
least squares); a starting pose that puts two capsules more than ``START_PENETRATION_MM``
into each other is replaced by the rest posture (Newton stalls inside a deep contact).
Solvers (``benchmarks/bench_fit.py`` compares them):

- ``"gn"`` (default): reduced Gauss-Newton in the activations (artic_sim.fit.gauss_newton),
  the whole frame in C where a C compiler is available (artic_sim.fit.native), capped at
  ``DEFAULT_GN_BUDGET`` iterations per frame (``gn_budget=None``: to convergence). Frames where
  it fails, or whose posture leaves the joint ranges by more than ``limit_tol``, are re-solved
  by IPOPT. On poorly reachable targets IPOPT can land in a better local optimum.
- ``"ipopt"`` / ``"sqp"``: the full NLP over (q, a) (artic_sim.fit.nlp).

With the force-velocity curve and the activation range in the problem the fitted trajectory is
one MuJoCo can follow: ``FitResult.controls`` are the controls whose activation dynamics end
every frame exactly at the fitted activations (tests/physics/test_simulate_follows_fit.py).
Frames whose largest coil error exceeds ``unreachable_mm`` (or whose solver failed) are flagged
``unreachable``; they keep the best solution found and never raise.
"""

from __future__ import annotations

import time
from typing import Optional, Sequence

import numpy as np

from artic_sim.conventions import COILS
from artic_sim.errors import DataError, FitError
from artic_sim.fit.box_qp import box_least_squares
from artic_sim.fit.gauss_newton import gauss_newton_frame, newton_equilibrium
from artic_sim.fit.native import GN_FAILURES, CompiledEquilibrium, CompiledGaussNewton
from artic_sim.fit.nlp import FrameNLP
from artic_sim.fit.options import DEFAULT_GN_BUDGET, DEFAULT_UNREACHABLE_MM, GaussNewtonOptions
from artic_sim.fit.problem import M_TO_MM, W_CONTACT, W_EFFORT, W_SMOOTH, XZ, FrameProblem
from artic_sim.fit.result import FitResult
from artic_sim.physics.statics import Statics

START_PENETRATION_MM = 1.0
"""A first frame's or a restart's starting pose deeper in contact than this (mm) starts from rest."""


class ActivationFitter:
    """Per-frame fits of ``mj_model``'s activations and posture to coil targets.

    ``coil_site_ids`` (n_coils,) are the site ids of the coils in :data:`COILS` order;
    ``coil_weights`` (n_coils,) weight each coil's squared error (0 = not fitted); the weights,
    ``dynamic``, ``frame_rate_hz`` and ``activation_dynamics`` define the problem
    (:class:`~artic_sim.fit.problem.FrameProblem`), ``max_iter``, ``gn_budget`` and ``step_tol``
    the Gauss-Newton iteration (:class:`~artic_sim.fit.options.GaussNewtonOptions`); ``jit``:
    compile the frame terms and run the Gauss-Newton frame in C where a C compiler is available.
    """

    def __init__(
        self,
        mj_model,
        coil_site_ids: Sequence[int],
        *,
        w_effort: float = W_EFFORT,
        w_contact: float = W_CONTACT,
        w_smooth: float = W_SMOOTH,
        coil_weights: Optional[Sequence[float]] = None,
        solver: str = "gn",
        max_iter: int = 30,
        gn_budget: Optional[int] = DEFAULT_GN_BUDGET,
        step_tol: float = 1e-3,
        unreachable_mm: float = DEFAULT_UNREACHABLE_MM,
        statics: Optional[Statics] = None,
        jit: bool = True,
        dynamic: bool = True,
        frame_rate_hz: float = 200.0,
        activation_dynamics: bool = True,
    ):
        if solver not in ("gn", "sqp", "ipopt"):
            raise FitError(f"unknown solver {solver!r} (use 'gn', 'sqp' or 'ipopt')")
        self.problem = p = FrameProblem(
            mj_model, coil_site_ids, w_effort=w_effort, w_contact=w_contact, w_smooth=w_smooth,
            coil_weights=coil_weights, statics=statics, compiled=solver == "gn" and jit, dynamic=dynamic,
            frame_rate_hz=frame_rate_hz, activation_dynamics=activation_dynamics)
        self.mj_model, self.coil_site_ids, self.n_coils = mj_model, p.coil_site_ids, p.n_coils
        self.nq, self.nu = p.nq, p.nu
        self.solver_name = solver
        self.unreachable_mm = float(unreachable_mm)
        self.gn_options = GaussNewtonOptions.make(max_iter, gn_budget, step_tol)
        self.nlp = FrameNLP(p, solver, max_iter)
        self.n_fallbacks = 0  # frames the Gauss-Newton path handed to IPOPT
        self.last_gn_failure = None  # why the Gauss-Newton path failed on the last frame it failed
        # Newton and the whole Gauss-Newton frame in C (None: the numpy references)
        try:
            self.compiled_newton = CompiledEquilibrium(p)
            self.compiled_gn = CompiledGaussNewton(p, self.gn_options, self.compiled_newton)
        except OSError:
            self.compiled_newton = self.compiled_gn = None

    @property
    def statics(self) -> Statics:
        """The CasADi statics (and kinematics) of the model, built on first use."""
        return self.problem.statics

    @property
    def kin(self):
        """The CasADi kinematics (artic_sim.physics.kinematics.CasadiKinematics), built on first use."""
        return self.problem.kin

    def set_history(self, qpos_prev=None, qpos_prev2=None) -> None:
        """Postures (nq,) of the two frames before the next one (None: a static frame)."""
        self.problem.set_history(qpos_prev, qpos_prev2)

    def set_activation_range(self, act_prev=None) -> None:
        """The next frame's activations stay within one frame's reach of ``act_prev`` (M,)."""
        self.problem.set_activation_range(act_prev)

    def coil_xz_mm(self, qpos) -> np.ndarray:
        """Midsagittal coil coordinates (n_coils, 2) mm at ``qpos``."""
        return self.problem.coil_xz_mm(qpos)

    def holding_activations(self, qpos) -> np.ndarray:
        """Activations in [0, 1] (M,) that best hold ``qpos`` in equilibrium (bounded least squares)."""
        if self.nu == 0:
            return np.zeros(0)
        f0, _, dfda = self.problem.static_balance(np.asarray(qpos, float), np.zeros(self.nu))  # f is linear in a
        lhs = np.vstack([dfda, 1e-6 * np.eye(self.nu)])  # tiny ridge: full rank
        rhs = np.concatenate([-f0, np.zeros(self.nu)])
        return box_least_squares(lhs, rhs, np.zeros(self.nu), np.ones(self.nu))

    def equilibrium_posture(self, act, qpos_init, tol: float = 1e-11, max_iter: int = 20):
        """Newton on the balance (with the next frame's history) from ``qpos_init``: (qpos
        (nq,), converged, frame terms at qpos: f, f_q, f_a, coil, d coil/dq, gaps, d gap/dq)."""
        if self.compiled_newton is not None:
            q, ok, terms, _ = self.compiled_newton(act, qpos_init, tol, 1e-8, max_iter)
            return q, ok, terms
        return newton_equilibrium(self.problem, act, qpos_init, tol, max_iter)

    def fit_frame(self, target_m, a_prev, qpos_init, act_init=None):
        """Fit one frame: target (n_coils, 3) m -> (act (M,), qpos (nq,), residual_mm (n_coils,), iters, ok).

        ``a_prev`` (M,) is the previous frame's activations, or None on a first frame (no
        smoothness term); ``qpos_init``/``act_init`` are the starting point. ``w_effort`` and
        ``w_smooth`` are the lips' weights (the tongue's and jaw's: problem.TIED_SCALE times).
        """
        p = self.problem
        target = np.asarray(target_m, float)[:, list(XZ)].reshape(-1) * M_TO_MM
        w_smooth = p.w_smooth if a_prev is not None else np.zeros(self.nu)  # (M,) weights
        a_prev = np.zeros(self.nu) if a_prev is None else np.asarray(a_prev, float)
        q0 = np.clip(np.asarray(qpos_init, float), p.q_lo, p.q_hi)
        a0 = a_prev if act_init is None else np.asarray(act_init, float)
        if self.solver_name == "gn":
            out = self._fit_frame_gn(target, a_prev, w_smooth, q0, np.clip(a0, p.act_lo, p.act_hi))
            if out is not None:
                return out
            self.n_fallbacks += 1
        return self.nlp.solve(target, a_prev, w_smooth, q0, a0)

    def _fit_frame_gn(self, target, a_prev, w_smooth, q0, a0):
        """The Gauss-Newton frame (in C, or the numpy reference); None when it fails."""
        if self.compiled_gn is not None:
            code, out = self.compiled_gn(target, a_prev, w_smooth, q0, a0)
            if code != 5:  # 5: the compiled box QP did not finish: the reference below
                if out is None:
                    self.last_gn_failure = GN_FAILURES.get(code, f"compiled Gauss-Newton failed ({code})")
                return out
        out, failure = gauss_newton_frame(self.problem, self.gn_options, target, a_prev, w_smooth, q0, a0,
                                          compiled_newton=self.compiled_newton)
        if out is None:
            self.last_gn_failure = failure
        return out

    def fit(self, targets_m, initial_qpos=None, a_init=None, on_frame=None) -> FitResult:
        """Fit every frame of ``targets_m`` (T, n_coils, 3) m. ``initial_qpos`` (T, nq) or (nq,).
        ``on_frame(k, activations (M,), qpos (nq,))`` is called after each frame is fitted
        (e.g. to simulate the frames while the fit goes on)."""
        targets, init = self._checked(targets_m, initial_qpos)
        n = targets.shape[0]
        acts, qpos = np.zeros((n, self.nu)), np.zeros((n, self.nq))
        resid, times = np.zeros((n, self.n_coils)), np.zeros(n)
        iters, success = np.zeros(n, dtype=int), np.zeros(n, dtype=bool)
        restart, a_prev = True, None
        for k in range(n):
            t0 = time.perf_counter()
            q_start, a_start = self._start(k, restart, init, qpos, acts, success, a_init)
            a, q, r, it, ok = self.fit_frame(targets[k], a_prev, q_start, a_start)
            times[k] = time.perf_counter() - t0
            acts[k], qpos[k], resid[k], iters[k], success[k] = a, q, r, it, ok
            restart = not ok
            a_prev = a if ok else a_prev
            if on_frame is not None:
                on_frame(k, acts[k], qpos[k])
        activation = self.problem.activation
        return FitResult(
            activations=acts,
            controls=activation.controls(acts, act_init=acts[0]) if self.nu else acts.copy(),
            qpos=qpos,
            residual_mm=resid,
            unreachable=~success | (resid.max(axis=1) > self.unreachable_mm),
            iterations=iters,
            time_per_frame_s=times,
            success=success,
            solver=self.solver_name,
            unreachable_mm=self.unreachable_mm,
            coil_names=tuple(COILS[: self.n_coils]) if self.n_coils <= len(COILS) else tuple(map(str, range(self.n_coils))),
        )

    def _penetration_mm(self, qpos) -> float:
        """Deepest capsule penetration (mm, >= 0) at ``qpos`` by the problem's contact gaps."""
        if not self.problem.w_contact:
            return 0.0
        gaps = self.problem.eval_geometry(np.asarray(qpos, float))[2]
        return float(max(0.0, -np.min(gaps))) if np.size(gaps) else 0.0

    def _checked(self, targets_m, initial_qpos):
        """(targets (T, n_coils, 3), starting postures (T, nq)) as float arrays; DataError on bad input."""
        targets = np.asarray(targets_m, dtype=float)
        if targets.ndim != 3 or targets.shape[1:] != (self.n_coils, 3) or targets.shape[0] == 0:
            raise DataError(f"targets must have shape (T > 0, {self.n_coils}, 3), got {targets.shape}")
        if not np.all(np.isfinite(targets)):
            bad = int(np.argwhere(~np.isfinite(targets))[0][0])
            raise DataError(f"targets contain NaN or inf (first at frame {bad})")
        n = targets.shape[0]
        if initial_qpos is None:
            return targets, np.repeat(np.asarray(self.mj_model.qpos_spring, float)[None], n, axis=0)
        init = np.asarray(initial_qpos, dtype=float)
        if init.ndim == 1:
            init = np.repeat(init[None], n, axis=0)
        if init.shape != (n, self.nq) or not np.all(np.isfinite(init)):
            raise DataError(f"initial_qpos must be finite with shape ({n}, {self.nq}), got {init.shape}")
        return targets, init

    def _start(self, k, restart, init, qpos, acts, success, a_init):
        """Frame k's starting point (qpos, activations), its history and activation range set:
        a first frame or a restart starts quasi-statically from ``init[k]`` with the activations
        that hold it; otherwise from frame k - 1, the posture extrapolated when frame k - 2 succeeded."""
        if restart:
            q_start = init[k]
            if self._penetration_mm(q_start) > START_PENETRATION_MM:
                # Newton from deep inside a contact (an analytic pose can press the lips
                # several mm into each other) stalls there: start from rest instead
                q_start = np.asarray(self.mj_model.qpos_spring, float)
            a_start = self.holding_activations(q_start) if a_init is None else np.asarray(a_init, float)
        else:
            q_start, a_start = qpos[k - 1], acts[k - 1]
            if k >= 2 and success[k - 2]:
                # Newton's first guess of the posture: the motion continues (one balance
                # evaluation fewer per frame; the equilibrium found is the same)
                q_start = qpos[k - 1] + (qpos[k - 1] - qpos[k - 2])
        p = self.problem
        if restart or k == 0:
            p.set_history(None)  # a first frame (or a restart) is static
            p.set_activation_range(None)
        else:
            p.set_history(qpos[k - 1], qpos[k - 2] if k >= 2 and success[k - 2] else None)
            p.set_activation_range(acts[k - 1])
        return q_start, a_start
