"""The activation fit: known optimum recovered, solvers agree, unreachable targets flagged, bad input refused."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from artic_sim.errors import DataError, FitError
from artic_sim.fit import ActivationFitter

CHAIN = Path(__file__).parents[1] / "data" / "kin_chain.xml"
COIL_SITES = ("s1b", "s2a", "s3a")  # three "coils" on the test chain: 6 x/z targets, 4 muscles, 5 joints


@pytest.fixture(scope="module")
def chain():
    m = mujoco.MjModel.from_xml_path(str(CHAIN))
    ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, n) for n in COIL_SITES]
    return m, ids


@pytest.fixture(scope="module")
def gn_fitter(chain):
    m, ids = chain
    return ActivationFitter(m, ids, solver="gn", dynamic=False)  # static targets: the quasi-static fit


def _known_sequence(fitter, n_frames, seed):
    """Smooth activations in [0, 1] (some at 0), their equilibrium postures and coil targets (m)."""
    rng = np.random.default_rng(seed)
    t = np.arange(n_frames) / 200.0
    phase = rng.uniform(0, 2 * np.pi, fitter.nu)
    acts = np.clip(0.45 + 0.6 * np.sin(2 * np.pi * 3.0 * t[:, None] + phase), 0.0, 1.0)
    qpos = np.array([fitter.statics.solve_equilibrium(a) for a in acts])
    sites = np.array([fitter.kin.site_positions_m(q)[fitter.coil_site_ids] for q in qpos])
    return acts, qpos, sites


def test_known_optimum_is_recovered(chain, gn_fitter):
    m, _ = chain
    acts, qpos, targets = _known_sequence(gn_fitter, 30, seed=0)
    # the muscles of this chain are not redundant for these coils: d coil / d a has full column rank
    res = gn_fitter.fit(targets, initial_qpos=m.qpos_spring)
    assert res.success.all() and not res.unreachable.any()
    assert res.residual_mm.max() < 0.05
    hinge = m.jnt_type == mujoco.mjtJoint.mjJNT_HINGE
    dq = np.abs(res.qpos - qpos)
    assert np.degrees(dq[:, m.jnt_qposadr[hinge]]).max() < 0.5
    assert (dq[:, m.jnt_qposadr[~hinge]] * 1000).max() < 0.1
    assert np.abs(res.activations - acts).max() < 0.02
    # the balance holds at every fitted posture
    for a, q in zip(res.activations, res.qpos):
        assert np.abs(gn_fitter.statics.equilibrium_residual(q, a)).max() < 1e-8


@pytest.mark.parametrize("solver,dynamic", [("ipopt", False), ("ipopt", True), ("sqp", False)])
def test_solvers_agree_with_gauss_newton(chain, gn_fitter, solver, dynamic):
    """The Gauss-Newton path and the full NLP find the same optimum (quasi-static or dynamic)."""
    m, ids = chain
    acts, _, targets = _known_sequence(gn_fitter, 6, seed=1)
    targets = targets + np.random.default_rng(2).normal(0, 0.3e-3, targets.shape)  # 0.3 mm noise
    # the optimum: Gauss-Newton iterated to convergence (gn_budget=None), not the default cap
    ref = ActivationFitter(m, ids, solver="gn", dynamic=dynamic, gn_budget=None).fit(targets, initial_qpos=m.qpos_spring)
    other = ActivationFitter(m, ids, solver=solver, dynamic=dynamic).fit(targets, initial_qpos=m.qpos_spring)
    # same optimum: residuals to 1 micron, activations to 1e-3
    np.testing.assert_allclose(other.residual_mm, ref.residual_mm, atol=1e-3)
    np.testing.assert_allclose(other.activations, ref.activations, atol=1e-3)


def test_unreachable_targets_are_flagged_not_fatal(chain, gn_fitter):
    m, _ = chain
    _, _, targets = _known_sequence(gn_fitter, 8, seed=3)
    targets[3:5] += np.array([0.5, 0.0, -0.4])  # 50 cm away: far outside the workspace
    res = gn_fitter.fit(targets, initial_qpos=m.qpos_spring)
    assert res.unreachable[3:5].all() and not res.unreachable[[0, 1, 2, 6, 7]].any()
    assert np.all(res.activations >= 0) and np.all(res.activations <= 1)
    assert np.all((res.qpos >= m.jnt_range[:, 0] - 1e-9) & (res.qpos <= m.jnt_range[:, 1] + 1e-9))
    assert res.residual_mm[6:].max() < 0.05  # recovers after the outliers
    summary = res.summary()
    assert summary["unreachable_frames"] == 2 and summary["frames"] == 8


def test_bad_targets_are_refused(gn_fitter):
    with pytest.raises(DataError, match="shape"):
        gn_fitter.fit(np.zeros((5, 2, 3)))
    bad = np.zeros((4, 3, 3))
    bad[2, 1, 0] = np.nan
    with pytest.raises(DataError, match="frame 2"):
        gn_fitter.fit(bad)
    with pytest.raises(FitError, match="solver"):
        ActivationFitter(gn_fitter.mj_model, gn_fitter.coil_site_ids, solver="newton")


def _articulator():
    from artic_sim.resources import articulator_scene_path

    if not articulator_scene_path().exists():
        pytest.skip("articulator scene not built")
    from artic_sim.articulator.model import ArticulatorModel

    return ArticulatorModel.load()


@pytest.mark.slow
def test_articulator_known_optimum_is_recovered():
    """Targets made by the articulator model from known smooth activations are recovered.

    The 28 muscles are redundant for the 12 coil coordinates: d coil / d a has rank <= 12,
    so activations are only identifiable in its row space. The test checks that (1) the coils
    are recovered to 0.05 mm and the posture: the jaw and lip joints to 0.5 deg / 0.25 mm
    each, and every point of the model (sites, capsule ends) to 0.5 mm. The tongue's posture
    is only seen through its three coils, and its joints trade against each other at the
    optimum: the root's height and advance against the bends (the mylohyoid moves the root
    height alone, since model 0.3.0), and, since 0.5.0, the tip's bend against its thickness
    slide (both move T1 alone), which turns a fraction of a millimetre into degrees of a
    short segment's bend; so the tongue is checked by where its points are rather than by
    its joint angles ((3) shows the fitted posture is no worse than the true one, so the
    tolerance is the model's, not the solver's), (2) the part of
    the activation error that the coils can see (the row space of d coil / d a, singular
    values > 1 mm per unit activation) is below 0.02, and (3) the fitted solution takes no
    higher objective than the true one would (effort + smoothness, same previous frame): it
    is the optimum, not just a fit. Equivalent solutions differ by up to ~0.15 in single
    activations along the null space.
    """
    model = _articulator()
    m = model.mj_model
    # these activations push the tongue tip into the lower incisor (the equilibrium knows no
    # contacts), so the contact penalty is off here; test_contact_penalty_* covers it
    fitter = ActivationFitter(m, model.coil_site_ids, solver="gn", w_contact=0.0, dynamic=False, step_tol=1e-5)
    n = 40
    t = np.arange(n) / 200.0
    rng = np.random.default_rng(0)
    phase, amp = rng.uniform(0, 2 * np.pi, m.nu), rng.uniform(0.1, 0.3, m.nu)
    acts = np.clip(amp * np.sin(2 * np.pi * 4 * t[:, None] + phase), 0, 1)
    for name in ("masseter", "temporalis", "styloglossus", "digastric_anterior"):
        acts[:, model.muscle_names.index(name)] = 0.0  # these press the jaw onto its limits
    qpos, q = [], m.qpos_spring.copy()
    for a in acts:
        q = fitter.statics.solve_equilibrium(a, q)
        qpos.append(q)
    qpos = np.array(qpos)
    assert np.all((qpos >= m.jnt_range[:, 0]) & (qpos <= m.jnt_range[:, 1]))  # a fair test: no limit forces
    targets = np.array([fitter.kin.site_positions_m(q)[model.coil_site_ids] for q in qpos])
    res = fitter.fit(targets, initial_qpos=model.home_qpos)
    assert res.success.all() and res.residual_mm.max() < 0.05
    dq = np.abs(res.qpos - qpos)
    hinge = m.jnt_type == mujoco.mjtJoint.mjJNT_HINGE
    tongue = np.array([m.joint(j).name.startswith("tongue") for j in range(m.njnt)])
    assert np.degrees(dq[:, hinge & ~tongue]).max() < 0.5
    assert (dq[:, ~hinge & ~tongue] * 1000).max() < 0.25
    moved = max(np.linalg.norm(_model_points_m(m, a) - _model_points_m(m, b), axis=1).max()
                for a, b in zip(res.qpos, qpos))
    assert moved * 1000 < 0.5
    for k in range(0, n, 8):
        _, fq, fa, _, jc = fitter.problem.terms(qpos[k], acts[k])[:5]
        jac = jc @ -np.linalg.solve(fq, fa)  # d coil (mm) / d a
        _, sv, vt = np.linalg.svd(jac)
        seen = vt[: int(np.sum(sv > 1.0))]
        assert np.abs(seen @ (res.activations[k] - acts[k])).max() < 0.02
    for k in range(1, n):
        goal = targets[k][:, [0, 2]].reshape(-1) * 1000.0
        a_prev = res.activations[k - 1]
        coil_fit = fitter.coil_xz_mm(res.qpos[k]).reshape(-1)
        cost_fit = fitter.problem.cost(coil_fit, goal, res.activations[k], a_prev, fitter.problem.w_smooth, res.qpos[k])
        cost_true = fitter.problem.cost(goal, goal, acts[k], a_prev, fitter.problem.w_smooth, qpos[k])
        assert cost_fit <= cost_true + 1e-6
    _KNOWN_CACHE["data"] = (acts, qpos, targets, res)


_KNOWN_CACHE: dict = {}


def _model_points_m(m, qpos) -> np.ndarray:
    """World positions (n, 3) m of every site and every capsule's two end points at ``qpos``."""
    d = mujoco.MjData(m)
    d.qpos[:] = qpos
    mujoco.mj_kinematics(m, d)
    caps = [g for g in range(m.ngeom) if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE]
    axis = np.array([d.geom_xmat[g].reshape(3, 3)[:, 2] * m.geom_size[g, 1] for g in caps])
    return np.vstack([d.site_xpos, d.geom_xpos[caps] + axis, d.geom_xpos[caps] - axis])


@pytest.mark.slow
def test_contact_penalty_keeps_fitted_postures_out_of_contact():
    """Targets whose postures put the tongue tip 2-4 mm into the lower incisor: with the
    contact penalty the fitted postures penetrate < 0.2 mm (MuJoCo's contact distances), the
    coils come as close as contact allows."""
    model = _articulator()
    if "data" not in _KNOWN_CACHE:
        test_articulator_known_optimum_is_recovered()
    acts, qpos, targets, free_fit = _KNOWN_CACHE["data"]
    fitter = ActivationFitter(model.mj_model, model.coil_site_ids, solver="gn", dynamic=False)
    gaps_true = np.array([fitter.kin.contact_distances_m(q) for q in qpos]).min(axis=1)
    assert gaps_true.min() < -1.5e-3  # the true postures do penetrate
    res = fitter.fit(targets, initial_qpos=model.home_qpos)
    d = mujoco.MjData(model.mj_model)
    deepest = 0.0
    for q in res.qpos:
        d.qpos[:] = q
        mujoco.mj_forward(model.mj_model, d)
        if d.ncon:
            deepest = max(deepest, -float(d.contact.dist[: d.ncon].min()))
    assert deepest < 0.2e-3
    assert res.residual_mm.max() > free_fit.residual_mm.max()  # contact costs coil accuracy here


# ---------------------------------------------------------------------- regression on clips
GOLDEN = Path(__file__).parents[1] / "data" / "golden_fit_residuals.json"
GOLDEN_ABS_MM = 0.005  # residual statistics may move by 5 microns ...
GOLDEN_REL = 0.10  # ... or 10 %, whichever is larger (BLAS, compiler, platform)


def _residual_stats(result):
    s = result.summary()
    return {
        "residual_mm": {c: {k: v[k] for k in ("mean_mm", "p95_mm", "max_mm")} for c, v in s["residual_mm"].items()},
        "unreachable_frames": s["unreachable_frames"],
    }


def _clips(model):
    """(name, EMA (T, 12) cm, calibration or None): the model-made clip, and the bundled one if present."""
    from artic_sim.evaluation.compare import model_made_ema
    from artic_sim.resources import examples_dir

    ema, cal = model_made_ema(model, n_frames=200, seed=0)
    yield "model_made_seed0_200", ema, cal
    bundled = examples_dir() / "example_ema.npy"
    if bundled.exists():
        yield "example_ema", np.load(bundled).astype(np.float64), None


def _fit_clip(model, ema, cal):
    from artic_sim.fit import fit_ema

    return fit_ema(model, ema, cal)[2]


def test_default_weights_come_from_the_problem_module():
    """FrameProblem, ActivationFitter and `artic fit` default to problem.W_EFFORT, W_SMOOTH
    (the lips'; the CLI's help says the tongue and jaw get TIED_SCALE times them) and W_CONTACT."""
    import argparse
    import inspect

    from artic_sim.cli import fit as fit_command
    from artic_sim.fit import problem
    from artic_sim.fit.problem import FrameProblem

    weights = {"w_effort": problem.W_EFFORT, "w_smooth": problem.W_SMOOTH, "w_contact": problem.W_CONTACT}
    for cls in (FrameProblem, ActivationFitter):
        params = inspect.signature(cls).parameters
        assert {k: params[k].default for k in weights} == weights, cls
    parser = argparse.ArgumentParser()
    fit_command.add_arguments(parser)
    options = {a.dest: a for a in parser._actions}
    for name in ("w_effort", "w_smooth"):
        assert options[name].default == weights[name]
        assert f"the tongue and jaw get {problem.TIED_SCALE:g} times it" in options[name].help


@pytest.mark.slow
def test_regression_residuals_match_golden():
    """Residual statistics per coil on fixed clips vs tests/data/golden_fit_residuals.json
    (each within 5 microns or 10 %, whichever is larger; the unreachable frames exactly).

    Regenerate (after a deliberate model or fit change) with ARTIC_REGEN_GOLDEN=1. Last
    regenerated for the tongue's and jaw's tied effort and smoothness weights
    (artic_sim.fit.problem.TIED_MUSCLES, 30 times the lips'): example_ema T1/T2/T3 mean
    0.644/0.852/0.704 -> 0.639/0.878/0.759 mm, max 3.45/4.02/2.93 -> 3.66/3.99/2.97, UL/LL/LI
    mean 0.169/0.145/0.504 -> 0.158/0.136/0.502, 0 unreachable; the model-made clip (exactly
    reachable) is now fitted to 0.012 mm mean per tongue coil and LI (was 0.001: the weights'
    bias), maxima within 0.061 mm (were 0.064). Regenerated again for model 0.8.0 (the
    alveolar ridge lowered to JD3's, length ranges rewritten): every figure within 0.01 mm
    (example_ema T1/T2/T3 mean 0.639/0.878/0.759 -> 0.641/0.878/0.762 mm), 0 unreachable.
    """
    import json
    import os

    model = _articulator()
    found = {name: _residual_stats(_fit_clip(model, ema, cal)) for name, ema, cal in _clips(model)}
    if os.environ.get("ARTIC_REGEN_GOLDEN") == "1":
        GOLDEN.write_text(json.dumps(found, indent=2) + "\n")
    golden = json.loads(GOLDEN.read_text())
    missing = set(found) - set(golden)
    assert not missing, f"no golden residuals for {sorted(missing)}: regenerate with ARTIC_REGEN_GOLDEN=1"
    for name, stats in found.items():
        ref = golden[name]
        assert stats["unreachable_frames"] == ref["unreachable_frames"], name
        for coil, vals in stats["residual_mm"].items():
            for key, v in vals.items():
                r = ref["residual_mm"][coil][key]
                assert abs(v - r) <= max(GOLDEN_ABS_MM, GOLDEN_REL * abs(r)), (name, coil, key, v, r)


@pytest.mark.slow
def test_fit_command_writes_outputs_atomically(tmp_path, capsys):
    from artic_sim.cli.main import main
    from artic_sim.evaluation.compare import model_made_ema

    model = _articulator()
    ema, cal = model_made_ema(model, n_frames=40, seed=2)
    clip = tmp_path / "clip.npy"
    np.save(clip, ema.astype(np.float32))
    out = tmp_path / "fit"
    assert main(["fit", str(clip), "--out", str(out)]) == 0
    acts = np.load(out / "activations.npy")
    assert acts.shape == (40, model.n_muscles) and acts.min() >= 0 and acts.max() <= 1
    assert np.load(out / "qpos.npy").shape == (40, model.mj_model.nq)
    assert np.load(out / "residual_mm.npy").shape == (40, 6)
    import json

    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["residual_mm"]) == {"UL", "LL", "LI", "T1", "T2", "T3"}
    assert {"mean_mm", "median_mm", "p95_mm", "max_mm"} <= set(summary["residual_mm"]["T1"])
    assert summary["time_per_frame_s"]["p95"] > 0 and summary["iterations"]["max"] >= 1
    assert (out / "calibration.json").exists()  # estimated from the clip
    assert not list(out.glob(".*tmp"))
    capsys.readouterr()
    # an existing fit is not overwritten; a truncated file is refused with one line, nothing written
    assert main(["fit", str(clip), "--out", str(out)]) == 2
    assert "already holds a fit" in capsys.readouterr().err
    trunc = tmp_path / "trunc.npy"
    trunc.write_bytes(clip.read_bytes()[:100])
    out2 = tmp_path / "fit2"
    assert main(["fit", str(trunc), "--out", str(out2)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and "trunc.npy" in err and "\n" not in err
    assert not out2.exists()
