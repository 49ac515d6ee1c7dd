"""The per-frame problem of the fit: its terms, bounds, scaling and cost.

For every frame k the fit solves, over the posture ``q`` (nq,) and activations ``a`` (M,),

    min   sum_c w_c |P_c(q) - target_c|^2_xz  (mm^2)  +  sum_i s_i (w_effort a_i^2 + w_smooth (a_i - a_prev_i)^2)
          + w_contact sum_pairs min(0, gap(q))^2  (mm^2)
    s.t.  f(q, (q - q1) / h, a) = D (q - q1) / h + M (q - 2 q1 + q0) / h^2   (dynamic, the default)
          or f(q, 0, a) = 0                                                (quasi-static)
          a_lo(a_prev) <= a <= a_hi(a_prev) (within [0, 1]),  q within the joint ranges,

where ``P_c`` is coil site c (artic_sim.physics.kinematics), only the midsagittal x and z
components count, ``f(q, qvel, a)`` is the balance of artic_sim.physics.statics (springs,
gravity, muscles with MuJoCo's force-velocity curve at the backward-difference velocity;
``moving_balance_fn``), ``a_lo``/``a_hi`` what one frame of MuJoCo's muscle activation
dynamics can reach from the previous frame's activations (artic_sim.physics.muscle_activation),
``gap`` the capsule contact distances of the CasADi mirror (a penalty: contact forces are not
in the balance), and the dynamic form adds the joint damping D and the joint-space inertia M
(at home) of an implicit-Euler step over one frame h from the two previous fitted postures
q1, q0. ``s_i`` (:func:`regularisation_scale`) is ``TIED_SCALE`` for the tongue and jaw
muscles and 1 for the lips': six coils (12 residuals) leave most of the 28 activations
undetermined, and the directions the coils do not see are where the residuals' and contacts'
second-order terms, which the Gauss-Newton matrix leaves out, dominate it; with the plain
weights there, the capped iteration amplified round-off in the targets from frame to frame
(docs/physics.md, "The fit's undetermined muscles").

:class:`FrameProblem` holds all of it for one model: the scaling (slides in mm, hinges in
rad, balance rows divided by the joint stiffness), the frame terms as two compiled functions
(:mod:`artic_sim.fit.frame_terms`), the history and activation range of the next frame, and the
cost in the reduced (Gauss-Newton) form, where the joint ranges are a penalty too.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Optional, Sequence

import numpy as np

from artic_sim.errors import FitError
from artic_sim.physics.muscle_activation import MuscleActivation

if TYPE_CHECKING:  # imported where used: `artic fit --help` reads the defaults below without CasADi
    from artic_sim.physics.statics import Statics

XZ = (0, 2)  # midsagittal components of a model-frame position (x anterior, z superior)
M_TO_MM = 1000.0
# weight of the joint-range penalty (scaled units: mm, rad) in the reduced form. 1e6: a hinge's
# violation in rad weighs like ~130 x a coil's squared mm at the incisors' 88-mm lever, so a
# coil pulling a joint past its limit leaves it well inside GaussNewtonOptions.limit_tol. With
# 1e4 (one coil's weight) the optimum of a target beyond a limit lay outside that tolerance:
# VocalTractLab's /i/ (the jaw at occlusion) failed every 6-7 frames, the restarts lost the
# activations' continuity and the simulation ended 2-6 mm off the fit (tests/render/test_postures.py)
W_LIMIT = 1e6
# the default weights of the fit (FrameProblem, ActivationFitter and `artic fit` take them from
# here): effort |a|^2 and smoothness |a - a_prev|^2 per unit activation^2, the lips' (the tongue's
# and jaw's are TIED_SCALE times them), and contact penetration per mm^2
W_EFFORT = 1e-3
W_SMOOTH = 1e-2
W_CONTACT = 100.0
# muscles (by name prefix) whose effort and smoothness weights are TIED_SCALE times the lips':
# the tongue's extrinsic and intrinsic muscles and the jaw's. The three tongue coils and the
# incisor do not determine them, and the Gauss-Newton matrix along their co-contractions is
# the regularisation alone. TIED_SCALE makes it outweigh the curvature it leaves out, so a
# capped frame's step there is not amplified into the next frame; the lips move fast and their
# weights stay (tied as hard, their residuals grew)
TIED_MUSCLES = ("genioglossus", "hyoglossus", "styloglossus", "superior_longitudinal", "inferior_longitudinal",
                "transversus", "verticalis", "digastric", "lateral_pterygoid", "masseter", "temporalis",
                "mylohyoid")
TIED_SCALE = 30.0


class FrameProblem:
    """The per-frame problem of the module docstring for ``mj_model`` and its coils.

    ``coil_site_ids`` (n_coils,) are site ids; ``coil_weights`` (n_coils,) weight each coil's
    squared error (0 = not fitted); ``w_effort`` and ``w_smooth`` are the lips' weights, the
    tongue's and jaw's are ``TIED_SCALE`` times them (``self.w_effort``/``self.w_smooth`` hold
    the (M,) weights); ``compiled``: the frame terms compiled to C where a compiler is
    available (else CasADi's virtual machine evaluates them).
    """

    def __init__(self, mj_model, coil_site_ids: Sequence[int], *, w_effort: float = W_EFFORT,
                 w_contact: float = W_CONTACT, w_smooth: float = W_SMOOTH,
                 coil_weights: Optional[Sequence[float]] = None, statics: Optional[Statics] = None,
                 compiled: bool = True, dynamic: bool = True, frame_rate_hz: float = 200.0,
                 activation_dynamics: bool = True):
        from artic_sim.fit.frame_terms import frame_functions  # (it imports this module)

        self.mj_model = m = mj_model
        self._statics = statics  # built on first use (see the statics property)
        self.coil_site_ids = [int(s) for s in coil_site_ids]
        self.n_coils = len(self.coil_site_ids)
        self.nq, self.nu = int(m.nq), int(m.nu)
        self.coil_weights = np.ones(self.n_coils) if coil_weights is None else np.asarray(coil_weights, float)
        if self.coil_weights.shape != (self.n_coils,):
            raise FitError(f"coil_weights must have shape ({self.n_coils},)")
        self.residual_weights = np.repeat(np.sqrt(self.coil_weights), 2)
        self.q_lo, self.q_hi = joint_bounds(m)
        self.q_scale, self.g_scale = _scales(m)
        # per-muscle effort and smoothness weights (M,): see TIED_MUSCLES
        scale = regularisation_scale(m)
        self.w_effort, self.w_smooth, self.w_limit = float(w_effort) * scale, float(w_smooth) * scale, W_LIMIT
        # dynamics (implicit Euler over one frame, h = 1 / frame_rate_hz): the balance of frame k
        # also holds damping D (q - q1) / h and inertia M (q - 2 q1 + q0) / h^2
        self.dynamic = bool(dynamic)
        self.frame_period_s = h = 1.0 / float(frame_rate_hz)
        damping = np.diag(np.asarray(m.dof_damping, dtype=float))
        inertia = home_inertia(m)
        self.dyn_c = damping / h + inertia / h**2  # (nq, nq): d(force)/dq
        self.dyn_c1 = damping / h + 2.0 * inertia / h**2  # multiplies q1
        self.dyn_c0 = inertia / h**2  # multiplies q0 (with a minus sign)
        # the next frame's history (q1, q0, dynamic 0/1): buffers the compiled solver reads too
        self.zero_q = np.zeros(self.nq)
        self.q1, self.q0, self.dyn = np.zeros(self.nq), np.zeros(self.nq), np.zeros(1)
        self.history_key = b""
        # the next frame's activation range (what MuJoCo's activation dynamics reach in a frame)
        self.activation = MuscleActivation(m, frame_rate_hz)
        self.activation_dynamics = bool(activation_dynamics)
        self.act_lo, self.act_hi = np.zeros(self.nu), np.ones(self.nu)
        self.balance, self.geometry, has_contacts = frame_functions(self, compiled)
        self.w_contact = float(w_contact) if has_contacts else 0.0
        self._balance_cache = None  # ((q, a, history) bytes, balance terms) of the last evaluation
        self._geometry_cache = None  # (q bytes, geometry terms) of the last evaluation

    @property
    def statics(self) -> Statics:
        """The CasADi statics (and kinematics) of the model, built on first use."""
        if self._statics is None:
            from artic_sim.physics.statics import Statics

            self._statics = Statics(self.mj_model)
        return self._statics

    @property
    def kin(self):
        """The CasADi kinematics (artic_sim.physics.kinematics.CasadiKinematics), built on first use."""
        return self.statics.kin

    def balance_expression(self, q, a, q1, q0, dynamic):
        """Scaled balance (nq, 1) SX of frame k at posture ``q`` with activations ``a``: the
        springs, gravity and muscles (their force-velocity curve at the backward-difference
        velocity ``(q - q1) / h``) minus damping and inertia of the implicit-Euler step from
        the previous postures ``q1``, ``q0``; ``dynamic`` = 0 gives the static balance."""
        from artic_sim.physics.kinematics import ca

        h = self.frame_period_s
        qvel = dynamic * (q - q1) / h
        dyn_force = ca.mtimes(ca.DM(self.dyn_c), q) - ca.mtimes(ca.DM(self.dyn_c1), q1) + ca.mtimes(ca.DM(self.dyn_c0), q0)
        return (self.statics.moving_balance_fn(q, qvel, a) - dynamic * dyn_force) * ca.DM(self.g_scale)

    # ------------------------------------------------------------------ the next frame's state
    def set_history(self, qpos_prev=None, qpos_prev2=None) -> None:
        """Postures (nq,) of the two frames before the next one (None, or a quasi-static
        problem: a static frame)."""
        if not self.dynamic or qpos_prev is None:
            self.q1[:] = 0.0
            self.q0[:] = 0.0
            self.dyn[0] = 0.0
            self.history_key = b""
            return
        self.q1[:] = qpos_prev
        self.q0[:] = self.q1 if qpos_prev2 is None else qpos_prev2
        self.dyn[0] = 1.0
        self.history_key = self.q1.tobytes() + self.q0.tobytes()

    def set_activation_range(self, act_prev=None) -> None:
        """Bounds of the next frame's activations: what one frame of MuJoCo's activation
        dynamics reaches from ``act_prev`` (M,) (None, or without activation dynamics: [0, 1])."""
        if act_prev is None or not (self.dynamic and self.activation_dynamics):
            self.act_lo[:], self.act_hi[:] = 0.0, 1.0
        else:
            self.act_lo[:], self.act_hi[:] = self.activation.reachable_range(np.asarray(act_prev, float))

    # ------------------------------------------------------------------ terms
    def static_balance(self, qpos, act):
        """Static (scaled) balance terms at (qpos, act): f (nq,), f_q (nq, nq), f_a (nq, M)."""
        return self.balance(qpos, act, self.zero_q, self.zero_q, 0.0)

    def terms(self, qpos, act):
        """All frame terms at (qpos, act) without the dynamic terms: f, f_q, f_a (scaled balance),
        coil x/z (2 n_coils,) mm, d coil / dq, contact gaps (n_pairs,) mm, d gap / dq."""
        return tuple(self.static_balance(qpos, act)) + tuple(self.geometry(qpos))

    def coil_xz_mm(self, qpos) -> np.ndarray:
        """Midsagittal coil coordinates (n_coils, 2) mm at ``qpos``."""
        return self.geometry(np.asarray(qpos, float))[0].reshape(self.n_coils, 2)

    def eval_balance(self, q, act):
        """Balance terms at (q, act) with the next frame's history: f (nq,), f_q (nq, nq),
        f_a (nq, M), scaled; the last evaluation is reused for the same arguments."""
        cache = self._balance_cache
        key = (q.tobytes(), act.tobytes(), self.history_key)  # exact equality of the float64 arguments
        if cache is not None and cache[0] == key:
            return cache[1]
        terms = self.balance(q, act, self.q1, self.q0, float(self.dyn[0]))
        self._balance_cache = (key, terms)
        return terms

    def eval_geometry(self, q):
        """Geometry terms at q: coil x/z (2 n_coils,) mm, d coil/dq, contact gaps (mm), d gap/dq."""
        cache = self._geometry_cache
        key = q.tobytes()
        if cache is not None and cache[0] == key:
            return cache[1]
        terms = self.geometry(q)
        self._geometry_cache = (key, terms)
        return terms

    def eval(self, q, act):
        """Every frame term at (q, act), the balance with the next frame's history."""
        return self.eval_balance(q, act) + tuple(self.eval_geometry(q))

    # ------------------------------------------------------------------ cost (reduced form)
    def cost(self, coil, target, a, a_prev, w_smooth, q, gap=None) -> float:
        return self.cost_terms(coil, target, a, a_prev, w_smooth, q, gap)[0]

    def cost_terms(self, coil, target, a, a_prev, w_smooth, q, gap=None):
        """(cost, weighted coil residual (2 n_coils,), joint-range violation (nq,)) at a point:
        coils x/z and target mm, violation in scaled units (mm for slides, rad for hinges);
        ``w_smooth`` (M,) (or a scalar) weighs each activation's change."""
        r = (coil - target) * self.residual_weights
        v = (q - np.minimum(np.maximum(q, self.q_lo), self.q_hi)) / self.q_scale
        da = a - a_prev
        cost = r @ r + a @ (self.w_effort * a) + da @ (w_smooth * da) + self.w_limit * (v @ v)
        if gap is not None:
            p = np.minimum(gap, 0.0)
            cost += self.w_contact * (p @ p)
        return float(cost), r, v

    def residual_mm(self, coil, target) -> np.ndarray:
        """|coil - target| (n_coils,) mm in the midsagittal plane, from x/z vectors (2 n_coils,) mm."""
        err = (coil - target).reshape(self.n_coils, 2)
        return np.sqrt(np.sum(err * err, axis=1))


def regularisation_scale(m) -> np.ndarray:
    """(M,) multiplier of each muscle's effort and smoothness weights: ``TIED_SCALE`` for the
    actuators named like ``TIED_MUSCLES``, 1 for the others."""
    import mujoco

    names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, i) or "" for i in range(int(m.nu))]
    return np.array([TIED_SCALE if name.startswith(TIED_MUSCLES) else 1.0 for name in names])


def joint_bounds(m):
    """(lower, upper) (nq,) joint ranges of ``m``; +-inf where a joint is not limited."""
    nq = int(m.nq)
    lo, hi = np.full(nq, -np.inf), np.full(nq, np.inf)
    for j in range(m.njnt):
        if bool(m.jnt_limited[j]):
            adr = int(m.jnt_qposadr[j])
            lo[adr], hi[adr] = m.jnt_range[j]
    return lo, hi


def _scales(m):
    """(q_scale (nq,), g_scale (nq,)): slides in mm and hinges in rad (q = q_scale * z), and
    balance rows divided by the joint stiffness (in the scaled units)."""
    is_slide = np.array([int(m.jnt_type[j]) == 2 for j in range(m.njnt)])
    q_scale = np.ones(int(m.nq))
    q_scale[m.jnt_qposadr[is_slide]] = 1e-3
    stiff = np.zeros(int(m.nq))
    stiff[m.jnt_dofadr] = np.abs(m.jnt_stiffness)
    return q_scale, 1.0 / np.where(stiff > 0, stiff * q_scale, 1.0)


def home_inertia(m) -> np.ndarray:
    """Joint-space inertia (nq, nq) at the spring posture (mj_fullM, armature included)."""
    import mujoco

    d = mujoco.MjData(m)
    d.qpos[:] = m.qpos_spring
    mujoco.mj_forward(m, d)
    full = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, full)
    return full
