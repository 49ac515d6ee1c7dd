"""The reduced Gauss-Newton frame solver, in numpy: the reference of csrc/frame_solver.c.

Gauss-Newton in the activations alone: the posture is the balance's solution ``q(a)``
(Newton), its sensitivity ``dq/da = -f_q^-1 f_a``. Each iteration forms the normal equations
of the linearised least-squares problem directly (coil rows, effort, smoothness, and the
joint-range and contact penalty rows only where they are active), solves the box QP
``act_lo <= a + step <= act_hi`` (artic_sim.fit.box_qp), re-solves it with the pairs the step
would drive into contact, and takes a backtracking line search (quadratic interpolation) on
the true cost. The C frame solver takes the same steps in the same order
(tests/fit/test_fit_compiled_paths.py compares them); this one runs where no C compiler is
available, and for a frame whose compiled box QP did not finish.
"""

from __future__ import annotations

from typing import NamedTuple, Optional

import numpy as np

from artic_sim.fit.box_qp import box_quadratic


def _solve(a, b):
    """a^-1 b for a small dense square ``a`` (LAPACK dgesv: a fraction of np.linalg.solve's
    per-call overhead); raises np.linalg.LinAlgError when ``a`` is singular. scipy is imported
    here, off a normal run's start-up (the compiled Newton does its own LU)."""
    from scipy.linalg import lapack as _lapack

    _, _, x, info = _lapack.dgesv(a, b)
    if info != 0:
        raise np.linalg.LinAlgError(f"singular matrix (dgesv info {info})")
    return x


def newton_equilibrium(problem, act, qpos_init, tol: float = 1e-11, max_iter: int = 20):
    """Newton on the (scaled) balance ``f(q, act) = 0`` of ``problem`` from ``qpos_init``.

    Returns (qpos (nq,), converged, frame terms at qpos: f, f_q, f_a, coil, d coil/dq,
    contact gaps, d gap/dq); the geometry is evaluated only at the final posture.
    """
    q = np.array(qpos_init, dtype=float)
    for _ in range(max_iter):
        bal = problem.eval_balance(q, act)
        f, f_q = bal[0], bal[1]
        if np.abs(f).max() < tol:
            return q, True, bal + tuple(problem.eval_geometry(q))
        try:
            q = q - _solve(f_q, f)
        except np.linalg.LinAlgError:
            return q, False, bal + tuple(problem.eval_geometry(q))
        if not np.all(np.isfinite(q)):
            return q, False, bal + tuple(problem.eval_geometry(q))
    terms = problem.eval(q, act)
    return q, bool(np.max(np.abs(terms[0])) < 1e-8), terms


def equilibrium_and_sensitivity(problem, act, qpos_init, tol: float, max_iter: int = 20, compiled=None):
    """:func:`newton_equilibrium` and the sensitivity dq/da (nq, M) there (None on failure):
    (qpos, converged, terms, dq/da); ``compiled``: the C Newton (native.CompiledEquilibrium) instead."""
    if compiled is not None:
        return compiled(act, qpos_init, tol, 1e-8, max_iter)
    q, ok, terms = newton_equilibrium(problem, act, qpos_init, tol, max_iter)
    sens = None
    if ok:
        try:
            sens = -_solve(terms[1], terms[2])
        except np.linalg.LinAlgError:
            ok = False
    return q, ok, terms, sens


class Iterate(NamedTuple):
    """One Gauss-Newton iterate: activations, posture, frame terms, dq/da, cost, weighted coil
    residual (2 n_coils,) and joint-range violation (nq,)."""

    a: np.ndarray
    q: np.ndarray
    terms: tuple
    sens: np.ndarray
    cost: float
    res: np.ndarray
    viol: np.ndarray


def gauss_newton_frame(problem, options, target, a_prev, w_smooth, q0, a0, compiled_newton=None):
    """One frame: (result, failure). ``result`` (a (M,), q (nq,), residual_mm (n_coils,),
    iterations, True), or None with ``failure`` saying why (the caller falls back to IPOPT).

    ``target`` (2 n_coils,) mm, ``a_prev`` (M,), ``w_smooth`` (M,) (zeros on a first frame), start at
    (``q0``, ``a0``); ``options``: :class:`~artic_sim.fit.options.GaussNewtonOptions`.
    """
    p, o = problem, options

    def at(a, q_start):
        q, ok, terms, sens = equilibrium_and_sensitivity(p, a, q_start, o.eq_tol, compiled=compiled_newton)
        if not ok:
            return None
        cost, res, viol = p.cost_terms(terms[3], target, a, a_prev, w_smooth, q, terms[5])
        return Iterate(a, q, terms, sens, cost, res, viol)

    cur = at(a0.copy(), q0)
    if cur is None:
        return None, "no equilibrium at the starting activations"
    converged = False
    iters = 0
    for iters in range(1, o.max_iter + 1):
        step, slope = _step(p, cur, a_prev, w_smooth)
        if np.abs(step).max() < o.step_tol or slope > -1e-12 * (1.0 + cur.cost):
            converged = True
            break
        new, alpha = _line_search(p, cur, step, slope, at)
        if new is None:
            # no decrease along the step: converged when what it promised is round-off
            if -slope <= 1e-7 * (1.0 + cur.cost):
                converged = True
                break
            return None, f"line search failed at iteration {iters} (slope {slope:.3g}, cost {cur.cost:.3g})"
        decrease = cur.cost - new.cost
        moved = float(np.abs(new.a - cur.a).max())
        cur = new
        if _done(o, cur, iters, alpha, moved, decrease):
            converged = True
            break
    if not converged:
        return None, f"not converged in {o.max_iter} iterations"
    if np.abs(cur.viol).max() > o.limit_tol:
        return None, "the equilibrium posture leaves the joint ranges"
    q = np.clip(cur.q, p.q_lo, p.q_hi)  # within limit_tol: the joint limit holds the rest
    return (cur.a, q, p.residual_mm(cur.terms[3], target), iters, True), None


def _normal_equations(p, cur, a_prev, w_smooth):
    """(h (M, M), g (M,), d gap / d a (n_pairs, M) or None) of the linearised problem at ``cur``:
    coil rows, effort and smoothness (per-muscle weights), and the penalty rows of the joint
    ranges left and the pairs in contact."""
    a, sens, res, viol = cur.a, cur.sens, cur.res, cur.viol
    _, _, _, _, jc, gap, jg = cur.terms
    jac = (p.residual_weights[:, None] * jc) @ sens  # weighted d coil / d a (2 n_coils, M)
    h = jac.T @ jac
    h[np.diag_indices(p.nu)] += p.w_effort + w_smooth
    g = -(jac.T @ res) - p.w_effort * a - w_smooth * (a - a_prev)
    outside = viol != 0.0
    if outside.any():
        rows = sens[outside] / p.q_scale[outside, None]
        h += p.w_limit * (rows.T @ rows)
        g -= p.w_limit * (rows.T @ viol[outside])
    inside = gap < 0.0  # penetrating pairs (mm)
    gap_rows = None
    if inside.any():
        gap_rows = jg @ sens
        rows = gap_rows[inside]
        h += p.w_contact * (rows.T @ rows)
        g -= p.w_contact * (rows.T @ gap[inside])
    return h, g, gap_rows


def _step(p, cur, a_prev, w_smooth):
    """(step (M,), slope): the box-QP step at ``cur`` and the directional derivative of the cost.

    Pairs the step would drive into contact join the model (their linearised penalty) and the
    step is solved again, so the iterates do not zig-zag between touching and separated; the
    slope stays that of the true cost."""
    h, g, gap_rows = _normal_equations(p, cur, a_prev, w_smooth)
    lower, upper = p.act_lo - cur.a, p.act_hi - cur.a
    step = box_quadratic(h, g, lower, upper)
    slope = -2.0 * float(g @ step)
    gap, jg = cur.terms[5], cur.terms[6]
    if p.w_contact and gap.size:
        if gap_rows is None:
            gap_rows = jg @ cur.sens
        entering = ~(gap < 0.0) & (gap + gap_rows @ step < 0.0)
        if entering.any():
            rows = gap_rows[entering]
            h2 = h + p.w_contact * (rows.T @ rows)
            g2 = g - p.w_contact * (rows.T @ gap[entering])
            step2 = box_quadratic(h2, g2, lower, upper)
            slope2 = -2.0 * float(g @ step2)
            if slope2 < 0.0:
                step, slope = step2, slope2
    return step, slope


def _line_search(p, cur, step, slope, at) -> tuple[Optional[Iterate], float]:
    """(iterate, alpha): backtracking from the full step (Armijo, the step shrunk to the
    minimiser of the quadratic through cost, slope and the trial cost, kept in [0.1, 0.5]);
    (None, alpha) when alpha fell below 1e-4. ``at(a, q_start)`` is the iterate at ``a``."""
    alpha = 1.0
    while True:
        a_new = np.minimum(np.maximum(cur.a + alpha * step, p.act_lo), p.act_hi)
        # first-order predictor of the new equilibrium, then Newton
        new = at(a_new, cur.q + cur.sens @ (a_new - cur.a))
        shrink = 0.5
        if new is not None:
            if new.cost <= cur.cost + 1e-4 * alpha * slope:
                return new, alpha
            curvature = new.cost - cur.cost - alpha * slope
            if curvature > 0.0:
                shrink = min(0.5, max(0.1, -0.5 * slope * alpha / curvature))
        alpha *= shrink
        if alpha < 1e-4:
            return None, alpha


def _done(o, cur, iters, alpha, moved, decrease) -> bool:
    """Whether the iteration stops at the iterate ``cur`` just taken."""
    if alpha == 1.0 and (moved < o.step_tol or decrease <= 1e-12 * max(1.0, cur.cost)):
        return True  # a full step this small: the next would be smaller still
    if decrease <= o.cost_rtol * (1.0 + cur.cost):
        return True  # crawling (e.g. along a contact): what is left is negligible
    gap = cur.terms[5]
    # the budget is spent: every step taken decreased the objective (a posture still outside
    # the joint ranges or in contact penetration iterates on)
    return (o.budget is not None and iters >= o.budget and np.abs(cur.viol).max() <= o.limit_tol
            and (gap.size == 0 or gap.min() >= -o.contact_tol_mm))
