"""artic_sim.articulator.model: names, rest geometry measured on the model, errors."""

import shutil

import mujoco
import numpy as np
import pytest

from artic_sim.conventions import COILS
from artic_sim.errors import ModelError
from artic_sim.articulator.model import ArticulatorModel
from artic_sim.resources import articulator_scene_path


@pytest.fixture(scope="module")
def model():
    return ArticulatorModel.load()


def test_load_default_names_and_rest(model):
    m = model.mj_model
    assert model.path == articulator_scene_path()
    assert [m.site(i).name for i in model.coil_site_ids] == list(COILS)
    assert model.muscle_names == tuple(m.actuator(i).name for i in range(m.nu))
    assert model.n_muscles == 28 and model.nq == m.nq
    assert np.array_equal(model.home_qpos, m.key_qpos[m.key("home").id])
    assert model.qpos_index("jaw_open") == m.jnt_qposadr[m.joint("jaw_open").id]
    assert model.tendon_names[model.tendon_id("orbicularis_oris")] == "orbicularis_oris"
    assert model.muscle_names[model.muscle_index("masseter")] == "masseter"
    lo, hi = model.joint_range("jaw_open")
    assert lo < 0 < hi


def test_coil_positions_match_mujoco(model, rng):
    m = model.mj_model
    q = model.home_qpos + rng.uniform(-0.05, 0.05, m.nq) * (m.jnt_type == mujoco.mjtJoint.mjJNT_HINGE)
    d = model.new_data(q)
    got = model.coil_positions_m(d)
    assert got.shape == (6, 3)
    assert np.allclose(got, d.site_xpos[model.coil_site_ids])
    assert np.allclose(model.coil_positions_at_m(q[None])[0], got)
    rest = model.coil_positions_m(model.new_data())
    assert np.allclose(rest, model.rest_coil_positions_m)
    assert np.allclose(rest[:, 1], 0.0)  # midsagittal


def test_rest_geometry_is_measured_on_the_model(model):
    rest = model.rest_coil_positions_m
    assert model.lip_height_m == pytest.approx(rest[0, 2] - rest[1, 2])
    assert 0.003 < model.lip_height_m < 0.02
    g = model.mj_model.geom("upper_lip")
    assert model.lip_length_m == pytest.approx(2 * (g.size[1] + g.size[0]))
    assert 0.04 < model.lip_length_m < 0.07  # mouth width
    assert 0.015 < model.blade_tip_distance_m < 0.05


def test_geometry_follows_an_edited_model(tmp_path):
    folder = tmp_path / "articulators"
    shutil.copytree(articulator_scene_path().parent, folder)
    lip = folder / "upper_lip.xml"
    lip.write_text(lip.read_text().replace('<site name="UL" class="coil" pos="0.0140 0 -0.0010"/>',
                                           '<site name="UL" class="coil" pos="0.0140 0 0.0010"/>'))
    edited = ArticulatorModel.load(folder / "scene.xml")
    assert edited.lip_height_m == pytest.approx(ArticulatorModel.load().lip_height_m + 0.002)


def test_errors_name_the_file(tmp_path):
    with pytest.raises(ModelError, match="no such MJCF file"):
        ArticulatorModel.load(tmp_path / "missing.xml")
    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco><worldbody><body></mujoco>")
    with pytest.raises(ModelError, match="bad.xml: does not compile"):
        ArticulatorModel.load(bad)
    folder = tmp_path / "articulators"
    shutil.copytree(articulator_scene_path().parent, folder)
    tongue = folder / "tongue.xml"
    tongue.write_text(tongue.read_text().replace('name="T2"', 'name="T2x"'))
    with pytest.raises(ModelError, match="no site named 'T2'"):
        ArticulatorModel.load(folder / "scene.xml")


def test_reachable_coil_positions_sample_the_workspace(model):
    w = model.reachable_coil_positions_m(n_postures=6, seed=1, settle_s=0.2)
    assert w.shape == (6, 6, 3) and np.all(np.isfinite(w))
    assert np.allclose(w[0], model.rest_coil_positions_m)  # the first posture is rest
    assert np.linalg.norm(w[1:] - w[0], axis=2).max() > 1e-3  # the others move
    assert np.array_equal(w, model.reachable_coil_positions_m(n_postures=6, seed=1, settle_s=0.2))


def test_tendon_jacobian_matches_finite_differences(model, rng):
    m = model.mj_model
    q = model.home_qpos + 0.3 * rng.uniform(-1, 1, m.nq) * (m.jnt_range[:, 1] - m.jnt_range[:, 0]) / 2
    jac = model.tendon_jacobian_at(q)
    h = 1e-6
    fd = np.empty_like(jac)
    for j in range(m.nq):
        dq = np.zeros(m.nq)
        dq[j] = h
        fd[:, j] = (model.tendon_lengths_at_m((q + dq)[None])[0] - model.tendon_lengths_at_m((q - dq)[None])[0]) / (2 * h)
    assert np.abs(jac - fd).max() < 1e-7  # central differences, step 1e-6
