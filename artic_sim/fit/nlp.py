"""The full per-frame NLP over (q, a) with CasADi's IPOPT or sqpmethod.

``"ipopt"``: IPOPT on the NLP of artic_sim.fit.problem over the scaled posture and the
activations (exact Hessian, warm start); it also re-solves the frames where the Gauss-Newton
path fails. ``"sqp"``: ``sqpmethod`` with ``qrqp`` and a limited-memory Hessian (it agrees on
the small test chain but does not converge on the articulator; kept for the benchmark).
"""

from __future__ import annotations

import numpy as np

from artic_sim.fit.problem import M_TO_MM, XZ
from artic_sim.physics.kinematics import ca


def _options(plugin: str, max_iter: int) -> dict:
    """CasADi nlpsol options of ``plugin`` ("ipopt" or "sqpmethod")."""
    if plugin == "ipopt":
        return {
            "expand": True,
            "print_time": False,
            "ipopt": {
                "print_level": 0,
                "sb": "yes",
                "max_iter": max_iter * 5,
                "tol": 1e-10,
                "acceptable_tol": 1e-8,
                "warm_start_init_point": "yes",
                "warm_start_bound_push": 1e-9,
                "warm_start_mult_bound_push": 1e-9,
                "mu_init": 1e-4,
            },
        }
    return {
        "expand": True,
        "print_time": False,
        "print_header": False,
        "print_iteration": False,
        "print_status": False,
        "qpsol": "qrqp",
        "qpsol_options": {"print_iter": False, "print_header": False, "print_info": False, "error_on_fail": False},
        "hessian_approximation": "limited-memory",
        "max_iter": max_iter,
        "tol_pr": 1e-10,
        "tol_du": 1e-8,
        "min_step_size": 1e-12,
        "error_on_fail": False,
    }


class FrameNLP:
    """The NLP of one frame of a :class:`~artic_sim.fit.problem.FrameProblem`, built (and its
    solver created) on first use: the Gauss-Newton path rarely needs it."""

    def __init__(self, problem, solver: str = "ipopt", max_iter: int = 30):
        self.problem = problem
        self.plugin = "sqpmethod" if solver == "sqp" else "ipopt"
        self.options = _options(self.plugin, int(max_iter))
        self._solver = None
        p = problem
        self._lbx = np.concatenate([p.q_lo / p.q_scale, np.zeros(p.nu)])
        self._ubx = np.concatenate([p.q_hi / p.q_scale, np.ones(p.nu)])

    def build(self) -> dict:
        """The NLP over the scaled posture and the activations (CasADi SX): x, p, f, g."""
        pr = self.problem
        kin = pr.kin
        z = ca.SX.sym("z", pr.nq)  # scaled posture
        a = ca.SX.sym("a", pr.nu)
        target = ca.SX.sym("target_mm", 2 * pr.n_coils)
        a_prev = ca.SX.sym("a_prev", pr.nu)
        smooth_weight = ca.SX.sym("w_smooth", pr.nu)  # (M,) w_smooth, or zeros on a first frame / restart
        q = z * ca.DM(pr.q_scale)
        sites = kin.site_positions_fn(q)
        coil_xz = ca.vertcat(*[sites[list(XZ), s] for s in pr.coil_site_ids]) * M_TO_MM
        r = (coil_xz - target) * ca.DM(pr.residual_weights)
        penetration = ca.fmin(kin.contact_distances_fn(q) * M_TO_MM, 0.0) if kin.contact_pairs else ca.SX(0.0)
        objective = (
            ca.sumsqr(r)
            + ca.dot(ca.DM(pr.w_effort), a * a)
            + ca.dot(smooth_weight, (a - a_prev) * (a - a_prev))
            + pr.w_contact * ca.sumsqr(penetration)
        )
        q1 = ca.SX.sym("q1", pr.nq)
        q0_prev = ca.SX.sym("q0", pr.nq)
        dyn_on = ca.SX.sym("dynamic")
        g = pr.balance_expression(q, a, q1, q0_prev, dyn_on)
        return {"x": ca.vertcat(z, a), "p": ca.vertcat(target, a_prev, smooth_weight, q1, q0_prev, dyn_on),
                "f": objective, "g": g}

    @property
    def solver(self):
        """The CasADi NLP solver, built on first use (seconds)."""
        if self._solver is None:
            self._solver = ca.nlpsol("activation_fit", self.plugin, self.build(), self.options)
        return self._solver

    def solve(self, target, a_prev, w_smooth, q0, a0):
        """One frame from (``q0``, ``a0``) with the problem's history and activation range:
        (act (M,), qpos (nq,), residual_mm (n_coils,), iterations, ok)."""
        pr = self.problem
        nq = pr.nq
        x0 = np.concatenate([q0 / pr.q_scale, np.clip(a0, 0, 1)])
        hist = np.concatenate([pr.q1, pr.q0, pr.dyn])  # zeros on a static frame
        lbx, ubx = self._lbx.copy(), self._ubx.copy()
        lbx[nq:], ubx[nq:] = pr.act_lo, pr.act_hi
        x0[nq:] = np.clip(x0[nq:], pr.act_lo, pr.act_hi)
        solver = self.solver
        sol = solver(x0=x0, p=np.concatenate([target, a_prev, np.broadcast_to(w_smooth, (pr.nu,)), hist]), lbx=lbx, ubx=ubx, lbg=0, ubg=0)
        stats = solver.stats()
        x = np.asarray(sol["x"]).reshape(-1)
        q = x[:nq] * pr.q_scale
        a = np.clip(x[nq:], pr.act_lo, pr.act_hi)
        ok = bool(stats.get("success", False))
        iters = int(stats.get("iter_count", -1))
        residual = pr.residual_mm(pr.coil_xz_mm(q).reshape(-1), target)
        # the balance must hold for the reported posture even if the solver stopped early
        g = np.asarray(sol["g"]).reshape(-1)
        if not np.all(np.isfinite(x)) or np.max(np.abs(g)) > 1e-6:
            ok = False
        return a, q, residual, iters, ok
