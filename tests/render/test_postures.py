"""Issue 22, item 3: postures that read. VocalTractLab's JD3 targets /a/ /i/ /u/ /m/ /s/ /k/
through the fit and the simulation (artic_sim.render.legibility.vtl_target_postures:
calibrated on the neutral "@" with JD3's own scale; JD3's tongue coils 1, 3 and 5 cm from
the apex, as the corpus places them, docs/coils.md), measured on the video's own panels
(480 x 240: cutaway 288 x 240 of the model's own shapes; face view 192 x 240) with
artic_sim.render.legibility.posture_measures.

Held here (each against the rest posture's figure, so none passes by a measure that cannot
move): /m/'s lips touch (aperture 0 px; /a/'s and the rest's open); /u/'s lips protrude at
least 3 mm more than /i/'s; /i/'s dorsum at least 10 mm higher and 10 mm further forward
than /a/'s; /k/'s dorsum touches the palate (the model's capsules in contact, and at most
one background row between them in the cutaway: the drawn tongue lies up to 0.37 mm
inside its capsules; the rest 10 rows and more); the simulation follows the fit (coils
within 1 mm; /i/'s was 2-6 mm off before the fit's joint-range penalty was made stiff
enough to keep the jaw at occlusion, artic_sim.fit.problem.W_LIMIT); with VocalTractLab's
own tongue vertices (T3 on the root, 8.2 cm from the apex) /i/'s dorsum is no higher than
/a/'s (the cause the arc-length placement removes).

/s/'s tongue within 2 mm of the alveolar ridge (measured 0.8 mm drawn, 1.7 mm between the
model's capsules; JD3's own 1.4 mm; the rest 6.7 mm): met since model 0.8.0, whose ridge is
where JD3's is (up to 0.7.0 the ridge began 3 mm higher, at a 10-mm crown's cervical line,
and the tongue, its tip where JD3's is behind the incisor, ended 3.6 mm from it, 4.8 between
the capsules;
models_xml/articulators/CHANGELOG.md).

Not met, held as a strict xfail with the reason (docs/video.md, "Postures from
VocalTractLab's targets"): /a/'s jaw at least 10 mm more open than /i/'s. JD3's own /a/ has
its jaw 2.07 deg, 4.2 mm at the lower incisor coil, more open than its /i/ (JA -4.15 vs
-2.08 deg; its most open vowel, "o", 4.1 deg, 8.5 mm); mapped 1 cm to 1 cm (JD3's scale) the
model follows /a/ (the lower incisor coil within 0.04 mm) and stops /i/ at occlusion (1.2 mm
short of its target), 2.9 mm of incisal gap apart: VocalTractLab's target is not that posture.
"""

import importlib.util

import numpy as np
import pytest

pytestmark = [pytest.mark.gl, pytest.mark.skipif(
    importlib.util.find_spec("vocaltractlab_cython") is None,
    reason="needs vocaltractlab_cython (the targets are its shapes)")]

FRAME = (480, 240)


@pytest.fixture(scope="module")
def measured():
    from artic_sim.articulator.model import ArticulatorModel
    from artic_sim.render import legibility
    from artic_sim.render.layout import Panels, frame_layout

    art = ArticulatorModel.load()
    postures, fit, sim, _, _, ends = legibility.vtl_target_postures(art)
    panels = Panels(art, frame_layout(*FRAME, ("midsagittal", "three_quarter"), ("fit",),
                                      strip=False), msaa_samples=0, anatomy="shapes")
    try:
        m = {n: legibility.posture_measures_panels(panels, q) for n, q in postures.items()}
        m["rest"] = legibility.posture_measures_panels(panels, art.home_qpos)
        mpp = legibility.mm_per_px(*panels._renderer_of(0))
    finally:
        panels.close()
    print({n: {k: round(v, 2) for k, v in vars(x).items()} for n, x in m.items()})
    return m, mpp, fit, sim, ends, art


def _sim_minus_fit_mm(measured, name):
    """The largest distance (mm) between a posture's simulated coils and its fitted ones."""
    import mujoco

    from artic_sim.render.legibility import TARGET_SHAPES

    _, _, fit, sim, ends, art = measured
    e = ends[1 + list(TARGET_SHAPES).index(name)]
    d = mujoco.MjData(art.mj_model)
    d.qpos[:] = fit.qpos[e]
    mujoco.mj_kinematics(art.mj_model, d)
    return 1e3 * np.linalg.norm(sim.coil_positions_m[e] - d.site_xpos[art.coil_site_ids], axis=1).max()


@pytest.mark.parametrize("name", list("aiumsk"))
def test_the_simulation_follows_the_fit(measured, name):
    assert measured[3].max_contact_penetration_m < 0.5e-3
    assert _sim_minus_fit_mm(measured, name) < 1.0


def test_m_closes_the_lips(measured):
    m, *_ = measured
    assert m["m"].lip_aperture_px == 0, m["m"]
    assert m["a"].lip_aperture_px >= 2 and m["rest"].lip_aperture_px >= 2, (m["a"], m["rest"])


def test_u_protrudes_the_lips_3_mm_more_than_i(measured):
    m, *_ = measured
    assert m["u"].lip_protrusion_mm - m["i"].lip_protrusion_mm >= 3.0, (m["u"], m["i"])
    assert m["u"].lip_protrusion_mm - m["rest"].lip_protrusion_mm >= 3.0


def test_k_dorsum_touches_the_palate(measured):
    import mujoco

    from artic_sim.render.legibility import PALATE_GEOMS, TARGET_SHAPES

    m, mpp, _, sim, ends, art = measured
    assert m["k"].palate_gap_mm <= 1.01 * mpp, m["k"]
    assert m["rest"].palate_gap_mm >= 10 * mpp, m["rest"]
    mm, d = art.mj_model, mujoco.MjData(art.mj_model)
    d.qpos[:] = sim.qpos[ends[1 + list(TARGET_SHAPES).index("k")]]
    mujoco.mj_forward(mm, d)
    names = [mujoco.mj_id2name(mm, mujoco.mjtObj.mjOBJ_GEOM, g) or "" for g in range(mm.ngeom)]
    tongue = [g for g, n in enumerate(names) if n.startswith("tongue")]
    palate = [names.index(n) for n in PALATE_GEOMS]
    gap = min(mujoco.mj_geomDistance(mm, d, a, b, 0.01, None) for a in tongue for b in palate)
    assert gap < 5e-5, gap


def test_i_dorsum_is_10_mm_higher_and_further_forward_than_a(measured):
    m, *_ = measured
    assert m["i"].dorsum_height_mm - m["a"].dorsum_height_mm >= 10.0, (m["i"], m["a"])
    assert m["i"].dorsum_front_mm - m["a"].dorsum_front_mm >= 10.0, (m["i"], m["a"])
    assert m["a"].dorsum_height_mm < m["rest"].dorsum_height_mm  # /a/'s tongue lowered


def test_with_vtls_own_tongue_vertices_i_is_no_higher_than_a():
    """The finding the corpus's placement removes: VocalTractLab's own T3 vertex is on the
    tongue root; JD3's /a/ raises it and lifts the model's back dorsum to /i/'s height."""
    from artic_sim.articulator.model import ArticulatorModel
    from artic_sim.render import legibility
    from artic_sim.render.layout import Panels, frame_layout

    art = ArticulatorModel.load()
    postures, *_ = legibility.vtl_target_postures(art, names=("a", "i"), tongue_arc_cm=None)
    panels = Panels(art, frame_layout(*FRAME, ("midsagittal", "three_quarter"), ("fit",),
                                      strip=False), msaa_samples=0, anatomy="shapes")
    try:
        m = {n: legibility.posture_measures_panels(panels, q) for n, q in postures.items()}
    finally:
        panels.close()
    assert m["i"].dorsum_height_mm - m["a"].dorsum_height_mm < 3.0, m


@pytest.mark.xfail(strict=True, reason="the target lacks it: JD3's /a/ jaw is 2.07 deg, 4.2 mm at its lower "
                   "incisor coil, more open than its /i/ (JA -4.15 vs -2.08 deg), mapped 1:1; /i/ stops at occlusion")
def test_a_opens_the_jaw_10_mm_more_than_i(measured):
    m, *_ = measured
    assert m["a"].jaw_opening_mm - m["i"].jaw_opening_mm >= 10.0, (m["a"], m["i"])


def test_s_tip_within_2_mm_of_the_alveolar_ridge(measured):
    import mujoco

    from artic_sim.render.legibility import TARGET_SHAPES

    m, _, _, sim, ends, art = measured
    assert m["s"].tip_ridge_mm <= 2.0, m["s"]
    assert m["rest"].tip_ridge_mm >= 5.0, m["rest"]
    # the model's capsules too (measured 1.7 mm; JD3's own tongue to its upper cover 1.4)
    mm, d = art.mj_model, mujoco.MjData(art.mj_model)
    d.qpos[:] = sim.qpos[ends[1 + list(TARGET_SHAPES).index("s")]]
    mujoco.mj_forward(mm, d)
    names = [mujoco.mj_id2name(mm, mujoco.mjtObj.mjOBJ_GEOM, g) or "" for g in range(mm.ngeom)]
    ridge = names.index("alveolar_ridge")
    gap = min(mujoco.mj_geomDistance(mm, d, g, ridge, 0.05, None)
              for g, n in enumerate(names) if n.startswith("tongue"))
    assert gap <= 2e-3, gap
