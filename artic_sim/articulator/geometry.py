"""Speaker-specific geometry: the articulator model scaled to a speaker, and the scales fitted to EMA.

:func:`scaled_model` rebuilds the bundled model (through ``mujoco.MjSpec``) with a few
anatomical scales (:class:`GeometryScales`, dimensionless, 1 = the model as authored):

- ``vocal_tract``: every length, about the upper incisor tip (the model origin);
- ``tongue``: the tongue (bodies ``tongue0..5``), about its apex (site ``tongue_tip``), so
  that the tip keeps its clearance behind the incisors (scaled about the root, a longer
  tongue would push its tip through the teeth at rest);
- ``lips``: the lips and the lip muscles' skull and jaw attachments, about the incisor tip
  (how far the lips sit in front of the teeth, the lip gap and thickness);
- ``jaw``: the mandible and the jaw muscles' skull attachments, about the incisor tip
  (the condyle-incisor lever).

Each region r maps a rest point p to ``vocal_tract * (c_r + s_r (p - c_r))`` (every body
frame is at the origin and world-aligned at rest, so rest points are what the MJCF holds),
and its length factor L = ``vocal_tract * s_r`` scales what keeps the model dynamically
similar: under the same muscle activations a region scaled by L moves its hinges by the same
angles and its slides by L times the distance, at the same speed.  The Lagrangian of the
scaled model is L times the original's when hinge stiffness, damping, armature and body
inertia are multiplied by L, slide stiffness, damping, armature and body masses divided by
L, slide ranges, fixed-tendon hinge coefficients, muscle length ranges (spatial tendons: by
their rest-length ratio) and contact/limit impedance widths multiplied by L; muscle peak
forces stay.  A uniform ``vocal_tract`` scale is exactly similar (tested); different scales
per region are similar within each region and approximate across tendons that join regions.

:func:`calibrate_geometry` fits the scales of :data:`FITTED_SCALES` and a rigid transform
(EMA is metric: 1 cm = 0.01 m, so the size is the model's, not the mapping's) to the
speaker's rest posture (the densest cluster of frames, as artic_sim.articulator.calibrate)
by bounded least squares, then returns the scaled model and the calibration that maps the
EMA onto it (metric scale, the rotation and translation found, and the remaining rest
residuals as per-coil offsets).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Optional, Sequence

import numpy as np

from artic_sim.conventions import COILS
from artic_sim.errors import DataError

FITTED_SCALES = ("vocal_tract", "tongue", "lips")
"""Scales :func:`calibrate_geometry` fits (the jaw scale barely moves the rest coils: LI sits
at the incisor tip, the centre of the jaw scale, so the rest posture cannot tell it)."""

SCALE_BOUNDS = {"vocal_tract": (0.6, 1.3), "tongue": (0.6, 1.6), "lips": (0.5, 1.8), "jaw": (0.7, 1.3)}
"""Bounds of each scale: a 5-year-old's vocal tract is ~0.65 of an adult man's (VocalTractLab's
child speakers), and speakers' proportions vary within these."""

EMA_M_PER_CM = 0.01
LIP_SITES = ("levator_labii_origin", "modiolus_left", "depressor_labii_origin")
JAW_SITES = ("temporalis_origin", "masseter_origin", "lateral_pterygoid_origin")
TONGUE_CENTRE_SITE = "tongue_tip"
_SLIDE = 2  # mjtJoint


@dataclass(frozen=True)
class GeometryScales:
    """Anatomical scales (dimensionless, 1 = the model as authored); see the module docstring."""

    vocal_tract: float = 1.0
    tongue: float = 1.0
    lips: float = 1.0
    jaw: float = 1.0

    def __post_init__(self):
        for name, value in asdict(self).items():
            if not (np.isfinite(value) and value > 0):
                raise DataError(f"geometry scale {name} must be positive and finite, got {value}")

    def to_dict(self) -> dict:
        return {k: float(v) for k, v in asdict(self).items()}


# ---------------------------------------------------------------------- regions
def _region_of_body(name: str) -> str:
    if name.startswith("tongue"):
        return "tongue"
    if name in ("upper_lip", "lower_lip"):
        return "lips"
    if name == "jaw":
        return "jaw"
    return "skull"


def _region_of_site(site) -> str:
    if site.name in LIP_SITES:
        return "lips"
    if site.name in JAW_SITES:
        return "jaw"
    return _region_of_body(site.parent.name)


class _RegionMap:
    """Rest point map and length factor of each region for ``scales``."""

    def __init__(self, scales: GeometryScales, tongue_centre_m: np.ndarray):
        g = scales.vocal_tract
        self.factor = {"skull": g, "jaw": g * scales.jaw, "lips": g * scales.lips, "tongue": g * scales.tongue}
        self.centre = {"skull": np.zeros(3), "jaw": np.zeros(3), "lips": np.zeros(3), "tongue": np.array(tongue_centre_m, dtype=float)}
        self.region_scale = {"skull": 1.0, "jaw": scales.jaw, "lips": scales.lips, "tongue": scales.tongue}
        self.global_scale = g

    def point(self, region: str, p) -> np.ndarray:
        c = self.centre[region]
        return self.global_scale * (c + self.region_scale[region] * (np.asarray(p, float) - c))


# ---------------------------------------------------------------------- the scaled model
def scaled_model(scales: GeometryScales, path=None):
    """The articulator model (``path``, default the bundled scene) scaled by ``scales``: an
    :class:`~artic_sim.articulator.model.ArticulatorModel` (module docstring for the rules)."""
    import mujoco

    from artic_sim.articulator.model import ArticulatorModel
    from artic_sim.errors import ModelError
    from artic_sim.resources import articulator_scene_path

    p = articulator_scene_path() if path is None else path
    base = ArticulatorModel.load(p)
    spec = mujoco.MjSpec.from_file(str(p))
    regions = _RegionMap(scales, np.array(spec.site(TONGUE_CENTRE_SITE).pos, dtype=float))
    for body in spec.bodies[1:]:
        _scale_body(body, regions)
    for site in spec.sites:
        r = _region_of_site(site)
        site.pos = regions.point(r, site.pos)
        site.size = np.asarray(site.size) * regions.factor[r]
    tmp = spec.compile()  # the new rest tendon lengths, for the muscles' length ranges
    ratio = _rest_length_ratio(base.mj_model, tmp, base.home_qpos)
    for i, act in enumerate(spec.actuators):
        act.lengthrange = np.asarray(act.lengthrange) * _fixed_or_spatial(base.mj_model, i, ratio, regions)
    try:
        m = spec.compile()
    except ValueError as exc:
        raise ModelError(f"does not compile scaled by {scales.to_dict()}: {exc}", p) from None
    _scale_fixed_tendon_coefficients(m, regions)
    return ArticulatorModel.from_mj_model(m, p)


def _scale_body(body, regions: _RegionMap) -> None:
    r = _region_of_body(body.name)
    L = regions.factor[r]
    body.ipos = regions.point(r, body.ipos)
    body.mass = float(body.mass) / L
    body.inertia = np.asarray(body.inertia) * L
    for geom in body.geoms:
        if np.all(np.isfinite(geom.fromto)) and np.any(np.asarray(geom.fromto) != 0):
            geom.fromto = np.concatenate([regions.point(r, geom.fromto[:3]), regions.point(r, geom.fromto[3:])])
        else:
            geom.pos = regions.point(r, geom.pos)
        geom.size = np.asarray(geom.size) * L
        solimp = np.asarray(geom.solimp, float).copy()
        solimp[2] *= L
        geom.solimp = solimp
    for joint in body.joints:
        joint.pos = regions.point(r, joint.pos)
        k = L if int(joint.type) != _SLIDE else 1.0 / L
        joint.stiffness = np.asarray(joint.stiffness) * k
        joint.damping = np.asarray(joint.damping) * k
        joint.armature = float(joint.armature) * k
        if int(joint.type) == _SLIDE:
            joint.range = np.asarray(joint.range) * L
            solimp = np.asarray(joint.solimp_limit, float).copy()
            solimp[2] *= L
            joint.solimp_limit = solimp


def _rest_length_ratio(m_old, m_new, home_qpos) -> np.ndarray:
    """(ntendon,) rest tendon length new / old (1 where the old rest length is ~0: fixed tendons)."""
    import mujoco

    lengths = []
    for m in (m_old, m_new):
        d = mujoco.MjData(m)
        d.qpos[:] = home_qpos
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_tendon(m, d)
        lengths.append(np.array(d.ten_length))
    old, new = lengths
    return np.where(np.abs(old) > 1e-9, new / np.where(np.abs(old) > 1e-9, old, 1.0), 1.0)


def _is_fixed(m, tendon: int) -> bool:
    return int(m.wrap_type[int(m.tendon_adr[tendon])]) == 1  # mjWRAP_JOINT


def _fixed_tendon_region(m, tendon: int) -> str:
    adr = int(m.tendon_adr[tendon])
    joint = int(m.wrap_objid[adr])
    return _region_of_body(m.body(int(m.jnt_bodyid[joint])).name)


def _fixed_or_spatial(m, actuator: int, ratio: np.ndarray, regions: _RegionMap) -> float:
    """Length-range factor of a muscle: its fixed tendon's region factor, or its spatial
    tendon's rest-length ratio."""
    tendon = int(m.actuator_trnid[actuator, 0])
    if _is_fixed(m, tendon):
        return regions.factor[_fixed_tendon_region(m, tendon)]
    return float(ratio[tendon])


def _scale_fixed_tendon_coefficients(m, regions: _RegionMap) -> None:
    """Hinge coefficients of fixed tendons (m per rad, a fibre's distance from the centreline)
    times their region's factor; slide coefficients are dimensionless and stay."""
    for t in range(m.ntendon):
        if not _is_fixed(m, t):
            continue
        for k in range(int(m.tendon_adr[t]), int(m.tendon_adr[t] + m.tendon_num[t])):
            joint = int(m.wrap_objid[k])
            if int(m.jnt_type[joint]) != _SLIDE:
                region = _region_of_body(m.body(int(m.jnt_bodyid[joint])).name)
                m.wrap_prm[k] *= regions.factor[region]


# ---------------------------------------------------------------------- fitting the scales
def scaled_rest_coils_m(model, scales: GeometryScales) -> np.ndarray:
    """Rest coil positions (6, 3) m of ``model`` scaled by ``scales``, without building it
    (the region map applied to the model's rest coils)."""
    m = model.mj_model
    regions = _RegionMap(scales, _tongue_centre_m(model))
    out = np.empty((len(COILS), 3))
    for i, site in enumerate(model.coil_site_ids):
        region = _region_of_body(m.body(int(m.site_bodyid[site])).name)
        out[i] = regions.point(region, model.rest_coil_positions_m[i])
    return out


def _tongue_centre_m(model) -> np.ndarray:
    import mujoco

    d = mujoco.MjData(model.mj_model)
    d.qpos[:] = model.home_qpos
    mujoco.mj_kinematics(model.mj_model, d)
    return np.array(d.site_xpos[model.mj_model.site(TONGUE_CENTRE_SITE).id])


def fit_geometry_scales(rest_ema_cm: np.ndarray, model, fitted: Sequence[str] = FITTED_SCALES,
                        bounds: Optional[dict] = None):
    """Scales and rigid transform that put ``model``'s rest coils on the speaker's rest coils.

    ``rest_ema_cm`` (12,) cm is mapped metrically: ``x_m = R(theta) (0.01 x_cm) + t``.
    Returns (GeometryScales, rotation_rad, translation_m (2,), rms rest residual m).
    """
    from scipy.optimize import least_squares

    from artic_sim.articulator.calibrate import _rotation, similarity_fit

    bounds = {**SCALE_BOUNDS, **(bounds or {})}
    src = EMA_M_PER_CM * np.asarray(rest_ema_cm, float).reshape(len(COILS), 2)
    dst0 = np.asarray(model.rest_coil_positions_m)[:, [0, 2]]
    _, theta0, _, _ = similarity_fit(src, dst0)
    names = list(fitted)

    def residual(x):
        scales = GeometryScales(**dict(zip(names, np.exp(x[3:]))))
        dst = scaled_rest_coils_m(model, scales)[:, [0, 2]]
        return ((src @ _rotation(x[0]).T + x[1:3]) - dst).ravel() * 1000.0  # mm

    t0 = dst0.mean(axis=0) - (src @ _rotation(theta0).T).mean(axis=0)
    x0 = np.concatenate([[theta0], t0, np.zeros(len(names))])
    lo = np.concatenate([[-np.pi, -1.0, -1.0], [np.log(bounds[n][0]) for n in names]])
    hi = np.concatenate([[np.pi, 1.0, 1.0], [np.log(bounds[n][1]) for n in names]])
    sol = least_squares(residual, x0, bounds=(lo, hi), x_scale=np.concatenate([[0.1, 0.01, 0.01], np.full(len(names), 0.1)]),
                        xtol=1e-12, ftol=1e-12, gtol=1e-12)
    scales = GeometryScales(**{n: float(v) for n, v in zip(names, np.exp(sol.x[3:]))})
    rms = float(np.sqrt(np.mean(np.sum(sol.fun.reshape(-1, 2) ** 2, axis=1)))) / 1000.0
    return scales, float(sol.x[0]), np.asarray(sol.x[1:3]), rms


def calibrate_geometry(ema_cm: np.ndarray, model=None, fitted: Sequence[str] = FITTED_SCALES,
                       bounds: Optional[dict] = None, speaker: str = "", group_scales: bool = True):
    """Fit the speaker's anatomical scales to EMA (T, 12) cm; returns (scaled model,
    calibration onto it, GeometryScales).

    The calibration maps metrically (0.01 m per cm) with the rotation and translation of the
    fit; with ``group_scales`` (default) each articulator group's movements are scaled by the
    least-squares ratio of its rest coils' spread to the scaled model's (as
    artic_sim.articulator.calibrate's group scales: exactly metric when the speaker is the
    scaled model; what the bounded scales could not absorb otherwise). Its per-coil offsets
    are the rest residuals, so the rest posture maps exactly onto the scaled model's rest
    coils. Scales that would put the model in contact at rest (a tongue too long for the
    tract) are shrunk towards 1 until it is contact-free."""
    from artic_sim.articulator.calibrate import Calibration, _group_scales, rest_frame_cm
    from artic_sim.articulator.model import ArticulatorModel
    from artic_sim.io.ema import check_ema_cm

    e = check_ema_cm(ema_cm)
    base = ArticulatorModel.load() if model is None else model
    rest = rest_frame_cm(e)
    bounds = dict(bounds or {})
    if "tongue" in fitted and "tongue" not in bounds:  # the longest tongue the tract holds at rest
        lo, hi = SCALE_BOUNDS["tongue"]
        bounds["tongue"] = (lo, min(hi, contact_free_limit("tongue", base.path)))
    scales, theta, t, rms = fit_geometry_scales(rest, base, fitted, bounds)
    scaled, scales = _contact_free(scales, base.path)
    cal = Calibration(EMA_M_PER_CM, theta, t, rest_ema_cm=rest, rms_rest_residual_m=rms, speaker=speaker,
                      geometry_scales=scales.to_dict())
    dst = np.asarray(scaled.rest_coil_positions_m)[:, [0, 2]]
    if group_scales:
        cal.coil_scales_m_per_cm = _group_scales(rest.reshape(len(COILS), 2), dst, theta)
    cal.coil_offsets_m = dst - cal.ema_to_model_m(rest[None])[0][:, [0, 2]]
    return scaled, cal, scales


def contact_free_limit(name: str, path=None, upper: Optional[float] = None, steps: int = 14) -> float:
    """The largest scale ``name`` (the others 1, up to ``upper``, default its upper bound) whose
    model has no contact at rest (bisection); a uniform ``vocal_tract`` scale never adds one."""
    hi = SCALE_BOUNDS[name][1] if upper is None else float(upper)
    if scaled_model(GeometryScales(**{name: hi}), path).new_data().ncon == 0:
        return hi
    lo = 1.0
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        if scaled_model(GeometryScales(**{name: mid}), path).new_data().ncon == 0:
            lo = mid
        else:
            hi = mid
    return lo


def _contact_free(scales: GeometryScales, path, steps: int = 12):
    """(scaled model, scales) with no contact at rest: ``scales`` itself when its model has
    none, else the largest fraction (bisection on the log scales) towards 1 that has none."""
    model = scaled_model(scales, path)
    if model.new_data().ncon == 0:
        return model, scales
    logs = {k: np.log(v) for k, v in scales.to_dict().items()}
    lo, hi = 0.0, 1.0  # fraction of the log scales: lo contact-free, hi not
    best = scaled_model(GeometryScales(), path), GeometryScales()
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        trial = GeometryScales(**{k: float(np.exp(mid * v)) for k, v in logs.items()})
        candidate = scaled_model(trial, path)
        if candidate.new_data().ncon == 0:
            lo, best = mid, (candidate, trial)
        else:
            hi = mid
    return best


def model_for_calibration(ema_cm: np.ndarray, model, calibration=None, geometry: bool = False):
    """(the model to fit and simulate, its calibration) for a clip: the fit path's one entry
    to the speaker-specific geometry.

    - ``calibration`` given: the model it maps onto: ``model`` scaled by its
      ``geometry_scales`` when it has them (a calibration made with ``geometry``), else
      ``model`` itself;
    - else with ``geometry``: :func:`calibrate_geometry` (the speaker's scales fitted to the
      EMA, the scaled model and the metric calibration onto it);
    - else ``model`` and :func:`artic_sim.articulator.calibrate.estimate_calibration`.
    """
    if calibration is not None:
        scales = getattr(calibration, "geometry_scales", None)
        if scales:
            return scaled_model(GeometryScales(**scales), model.path), calibration
        return model, calibration
    if geometry:
        scaled, cal, _ = calibrate_geometry(ema_cm, model)
        return scaled, cal
    from artic_sim.articulator.calibrate import estimate_calibration

    return model, estimate_calibration(ema_cm, model)
