"""The fit's C code (csrc/box_qp.c, csrc/frame_solver.c), compiled at first use and cached,
and its ctypes fronts.

The libraries are built by ``compile_c_library`` (artic_sim.physics.compile_cache: gcc, one
shared library per source hash, flags and CPU in ``casadi_cache_dir()``), so each is compiled
once per machine and loaded in microseconds afterwards. Without a C compiler (or with
``ARTIC_SIM_NO_JIT=1``) every function here returns None and the fit runs the numpy
references (artic_sim.fit.box_qp, artic_sim.fit.gauss_newton). The frame solver serves every
model: the model's compiled balance and geometry (artic_sim.fit.frame_terms) are passed to it
as function pointers. Not thread-safe: the fronts keep their argument buffers.
"""

from __future__ import annotations

import ctypes
from typing import Optional

import numpy as np

from artic_sim.fit.options import BOX_QP_OPT_FLAG, FRAME_SOLVER_OPT_FLAG

_PTR, _INT, _DBL = ctypes.c_void_p, ctypes.c_int, ctypes.c_double
_LIBRARIES: dict = {}  # name -> ctypes library or None (no compiler), loaded once per process
GN_FAILURES = {  # artic_gn_frame's return codes 1-4 (5: the box QP did not finish)
    1: "no equilibrium at the starting activations",
    2: "line search failed",
    3: "not converged in max_iter iterations",
    4: "the equilibrium posture leaves the joint ranges",
}


def c_source(*names: str) -> str:
    """The text of the C files ``names`` in csrc/ (package data), one after the other."""
    from importlib.resources import files

    folder = files("artic_sim.fit").joinpath("csrc")
    return "".join(folder.joinpath(name).read_text(encoding="utf-8") for name in names)


def _library(name: str, sources: tuple, opt_flag: str, signatures: dict):
    """The compiled ``sources`` as a ctypes library with ``signatures`` (function -> (argtypes,
    restype)) set, or None without a C compiler; compiled (or loaded) once per process."""
    if name not in _LIBRARIES:
        from artic_sim.physics.compile_cache import compile_c_library

        lib = compile_c_library(c_source(*sources), name, opt_flag)
        if lib is not None:
            for fn_name, (argtypes, restype) in signatures.items():
                fn = getattr(lib, fn_name)
                fn.argtypes, fn.restype = argtypes, restype
        _LIBRARIES[name] = lib
    return _LIBRARIES[name]


def box_qp_library():
    """csrc/box_qp.c compiled (``artic_box_qp``), or None."""
    return _library("artic_box_qp", ("box_qp.c",), BOX_QP_OPT_FLAG,
                    {"artic_box_qp": ([_INT, _PTR, _PTR, _PTR, _PTR, _PTR, _PTR, _PTR, _INT], _INT)})


def frame_solver_library():
    """csrc/box_qp.c and csrc/frame_solver.c compiled into one library (``artic_equilibrium``,
    ``artic_gn_frame``), or None."""
    return _library("artic_frame_solver", ("box_qp.c", "frame_solver.c"), FRAME_SOLVER_OPT_FLAG, {
        "artic_equilibrium": ([_PTR] * 6 + [_INT] * 4 + [_PTR] * 5 + [_DBL, _DBL, _INT] + [_PTR] * 12, _INT),
        "artic_gn_frame": ([_PTR] * 6 + [_INT] * 4 + [_PTR] * 13 + [_DBL] * 2 + [_PTR, _PTR, _INT, _INT]
                           + [_DBL] * 5 + [_PTR] * 7, _INT),
    })


_box_qp_buffers: dict = {}  # n -> (h, g, lower, upper, x, work, iwork buffers, their addresses)


def box_quadratic_c(h, g, lower, upper, max_iter: int) -> Optional[np.ndarray]:
    """argmin 0.5 x' h x - g' x subject to lower <= x <= upper by the compiled active-set
    method; None when it is not available or does not finish (not positive definite,
    ``max_iter`` passes). The arguments are copied into buffers kept per problem size."""
    lib = box_qp_library()
    if lib is None:
        return None
    n = g.shape[0]
    if h.shape != (n, n) or np.shape(lower) != (n,) or np.shape(upper) != (n,):
        return None
    bufs = _box_qp_buffers.get(n)
    if bufs is None:
        arrays = [np.zeros((n, n)), np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n),
                  np.zeros(n * n + 3 * n + 1), np.zeros(2 * n + 1, dtype=np.intc)]
        bufs = _box_qp_buffers[n] = (arrays, [arr.ctypes.data for arr in arrays])
    (hb, gb, lb, ub, x, _, _), (ph, pg, pl, pu, px, pw, piw) = bufs
    hb[...] = h
    gb[...] = g
    lb[...] = lower
    ub[...] = upper
    if lib.artic_box_qp(n, ph, pg, pl, pu, px, pw, piw, int(max_iter)) != 0:
        return None
    return x.copy()


def _function_pointer(compiled) -> int:
    """Address of a compiled CasADi function (a ``CompiledFunction``)."""
    return ctypes.cast(getattr(compiled.library, compiled._name), ctypes.c_void_p).value


class CompiledEquilibrium:
    """ctypes front of ``artic_equilibrium``: Newton on the balance of a
    :class:`~artic_sim.fit.problem.FrameProblem` (its history buffers), dq/da and the geometry
    there; :func:`artic_sim.fit.gauss_newton.equilibrium_and_sensitivity` is its reference."""

    def __init__(self, problem):
        lib = frame_solver_library()
        if lib is None or not (problem.balance.compiled and problem.geometry.compiled):
            raise OSError("no compiled frame solver")
        self._fn = lib.artic_equilibrium
        balance, geometry = problem.balance, problem.geometry
        self.nq, self.nu = nq, nu = problem.nq, problem.nu
        (n_coil, _), (n_gap, _) = geometry.out_shapes[0], geometry.out_shapes[2]
        self.shapes = (n_coil, n_gap)
        self.q_init, self.a = np.zeros(nq), np.zeros(nu)
        self.q, self.f, self.fq, self.fa = np.zeros(nq), np.zeros(nq), np.zeros(nq * nq), np.zeros(nq * nu)
        self.sens = np.zeros(nq * nu)
        self.coil, self.jc = np.zeros(n_coil), np.zeros(n_coil * nq)
        self.gap, self.jg = np.zeros(n_gap), np.zeros(n_gap * nq)
        self.lu, self.piv, self.n_eval = np.zeros(nq * nq + nq), np.zeros(nq, dtype=np.intc), np.zeros(1, dtype=np.intc)
        # balance, geometry and their work buffers (the solver calls them through pointers)
        self.model_args = [_function_pointer(balance), _function_pointer(geometry), balance._iw.ctypes.data,
                           balance._w.ctypes.data, geometry._iw.ctypes.data, geometry._w.ctypes.data,
                           nq, nu, n_coil, n_gap]
        self.history_ptrs = [problem.q1.ctypes.data, problem.q0.ctypes.data, problem.dyn.ctypes.data]
        outputs = (self.q, self.f, self.fq, self.fa, self.sens, self.coil, self.jc, self.gap, self.jg,
                   self.lu, self.piv, self.n_eval)
        self._in_ptrs = [self.q_init.ctypes.data, self.a.ctypes.data]
        self._out_ptrs = [arr.ctypes.data for arr in outputs]
        self._keep = problem  # its history buffers, work buffers and libraries stay alive

    def __call__(self, act, qpos_init, tol: float, tol_final: float, max_iter: int):
        """(qpos (nq,), converged, (f, f_q, f_a, coil, d coil/dq, gaps, d gap/dq), dq/da (nq, M)), copies."""
        self.q_init[:] = qpos_init
        self.a[:] = act
        rc = self._fn(*self.model_args, *self._in_ptrs, *self.history_ptrs, tol, tol_final, max_iter, *self._out_ptrs)
        n, nu = self.nq, self.nu
        n_coil, n_gap = self.shapes
        terms = (
            self.f.copy(),
            self.fq.reshape(n, n, order="F").copy(),
            self.fa.reshape(n, nu, order="F").copy(),
            self.coil.copy(),
            self.jc.reshape(n_coil, n, order="F").copy(),
            self.gap.copy(),
            self.jg.reshape(n_gap, n, order="F").copy(),
        )
        return self.q.copy(), rc == 0, terms, self.sens.reshape(n, nu, order="F").copy()


class CompiledGaussNewton:
    """ctypes front of ``artic_gn_frame``: one reduced Gauss-Newton frame of a problem with
    ``options`` (:class:`~artic_sim.fit.options.GaussNewtonOptions`);
    :func:`artic_sim.fit.gauss_newton.gauss_newton_frame` is its reference."""

    def __init__(self, problem, options, equilibrium: CompiledEquilibrium):
        self._fn = frame_solver_library().artic_gn_frame
        self.problem = p = problem
        self.options = options
        self.eq = equilibrium
        n, nu = p.nq, p.nu
        nc, n_gap = equilibrium.shapes
        point = 2 * n + n * n + 2 * n * nu + nc + nc * n + n_gap + n_gap * n
        size = 2 * point + nc * nu + n_gap * nu + 3 * nu * nu + 3 * nu + 1 + 8 * nu + 2 * nc + 3 * n + n * n + n + 64
        self.work = np.zeros(size)
        self.iwork = np.zeros(n + 2 * nu + 8, dtype=np.intc)
        self.target, self.a_prev, self.w_smooth = np.zeros(nc), np.zeros(nu), np.zeros(nu)
        self.q_start, self.a_start = np.zeros(n), np.zeros(nu)
        self.a_out, self.q_out, self.coil_out = np.zeros(nu), np.zeros(n), np.zeros(nc)
        self.iters, self.n_eval = np.zeros(1, dtype=np.intc), np.zeros(1, dtype=np.intc)
        self._weights = np.ascontiguousarray(p.residual_weights, dtype=float)
        self._w_effort = np.ascontiguousarray(p.w_effort, dtype=float)
        self._q_lo, self._q_hi = np.ascontiguousarray(p.q_lo, float), np.ascontiguousarray(p.q_hi, float)
        self._q_scale = np.ascontiguousarray(p.q_scale, float)
        self._ptr = {name: getattr(self, name).ctypes.data for name in (
            "target", "a_prev", "w_smooth", "q_start", "a_start", "a_out", "q_out", "coil_out",
            "iters", "n_eval", "work", "iwork", "_weights", "_w_effort", "_q_lo", "_q_hi", "_q_scale")}
        self._ptr["act_lo"], self._ptr["act_hi"] = p.act_lo.ctypes.data, p.act_hi.ctypes.data

    def __call__(self, target, a_prev, w_smooth, q0, a0):
        """``w_smooth`` (M,) per-muscle weights (zeros on a first frame). (code, result): code 0 with (a, q, residual_mm, iters, True), 1-4 a failure
        (:data:`GN_FAILURES`; None), 5 the box QP did not finish (None: solve the frame with the reference)."""
        p, o, ptr = self.problem, self.options, self._ptr
        self.target[:] = target
        self.a_prev[:] = a_prev
        self.w_smooth[:] = w_smooth  # (M,) weights, or zeros on a first frame
        self.q_start[:] = q0
        self.a_start[:] = a0
        budget = 0 if o.budget is None else int(o.budget)
        code = self._fn(
            *self.eq.model_args, *self.eq.history_ptrs, ptr["target"], ptr["_weights"], ptr["a_prev"], ptr["_q_lo"],
            ptr["_q_hi"], ptr["_q_scale"], ptr["act_lo"], ptr["act_hi"], ptr["_w_effort"], ptr["w_smooth"], p.w_limit,
            p.w_contact, ptr["q_start"], ptr["a_start"], o.max_iter, budget, o.step_tol, o.cost_rtol, o.limit_tol,
            o.contact_tol_mm, o.eq_tol, ptr["a_out"], ptr["q_out"], ptr["coil_out"], ptr["iters"], ptr["n_eval"],
            ptr["work"], ptr["iwork"],
        )
        if code != 0:
            return code, None
        residual = p.residual_mm(self.coil_out, self.target)
        return 0, (self.a_out.copy(), self.q_out.copy(), residual, int(self.iters[0]), True)
