"""Meshes posed from qpos: part assignment, rigid posing vs MuJoCo, tongue skinning, clipping."""

from pathlib import Path

import mujoco
import numpy as np
import pytest

from artic_sim.errors import DataError
from artic_sim.render.meshes import ArticulatorMeshes, clip_halfspace, part_faces, posed_vertices_m

MINI = Path(__file__).parents[1] / "data" / "mini_articulator.xml"


@pytest.fixture(scope="module")
def model():
    return mujoco.MjModel.from_xml_path(str(MINI))


@pytest.fixture(scope="module")
def meshes(model):
    return ArticulatorMeshes(model)


def _jid(model, name):
    return model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)]


def test_parts_and_faces_index_their_vertices(meshes):
    assert meshes.parts == ("skull", "jaw", "lips", "tongue", "face")
    names = {p.name: p.part for p in meshes.rigid}
    assert names["upper_teeth"] == "skull" and names["lower_teeth"] == "jaw"
    assert names["upper_lip"] == "lips" and names["lower_lip"] == "lips"
    assert "skull_collision" not in names  # group 3 (collision) is not drawn
    assert not any(p.part == "tongue" for p in meshes.rigid)  # replaced by the skinned tube
    verts = meshes.posed_vertices_m(meshes.home_qpos)
    faces = meshes.faces()
    assert set(verts) == set(faces)
    for part in verts:
        assert faces[part].min() >= 0 and faces[part].max() == len(verts[part]) - 1


def test_rigid_pieces_follow_mujoco_geom_frames(model, meshes):
    q = meshes.home_qpos.copy()
    q[_jid(model, "jaw_rotation")] = 0.2
    d = mujoco.MjData(model)
    d.qpos[:] = q
    mujoco.mj_kinematics(model, d)
    verts = meshes.posed_vertices_m(q)["jaw"]
    g = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "lower_teeth")
    # the box's 8 corners are the geom centre +- half sizes along the geom axes
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    expect = d.geom_xpos[g] + (corners * model.geom_size[g]) @ d.geom_xmat[g].reshape(3, 3).T
    for c in expect:
        assert np.min(np.linalg.norm(verts - c, axis=1)) < 1e-12


def test_tongue_tube_is_closed_and_about_the_segments_volume(model, meshes):
    import trimesh

    tongue = trimesh.Trimesh(meshes.posed_vertices_m(meshes.home_qpos)["tongue"],
                             meshes.faces()["tongue"], process=False)
    assert tongue.is_watertight
    assert tongue.volume > 0  # outward-facing
    caps = 0.0
    for i in range(1, 5):
        g = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"tongue_{i}")
        r, h = model.geom_size[g][:2]
        caps += np.pi * r * r * 2 * h + 4 / 3 * np.pi * r ** 3
    # the tube is smoother than the union of overlapping capsules: within 40 %
    assert 0.6 * caps < tongue.volume < 1.4 * caps


def test_tongue_moves_rigidly_with_the_jaw_and_bends_with_its_joints(model, meshes):
    home = meshes.posed_vertices_m(meshes.home_qpos)["tongue"]
    # rotating the jaw (the tongue's parent) moves the tube rigidly: exact LBS property
    q = meshes.home_qpos.copy()
    q[_jid(model, "jaw_rotation")] = 0.3
    moved = meshes.posed_vertices_m(q)["tongue"]
    d0, d1 = mujoco.MjData(model), mujoco.MjData(model)
    d0.qpos[:] = meshes.home_qpos
    d1.qpos[:] = q
    mujoco.mj_kinematics(model, d0)
    mujoco.mj_kinematics(model, d1)
    jaw = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "jaw")
    r0, r1 = d0.xmat[jaw].reshape(3, 3), d1.xmat[jaw].reshape(3, 3)
    expect = (home - d0.xpos[jaw]) @ r0 @ r1.T + d1.xpos[jaw]
    np.testing.assert_allclose(moved, expect, atol=1e-12)
    # bending the tip joint moves the front of the tongue, not the root
    q = meshes.home_qpos.copy()
    q[_jid(model, "tongue_4_pitch")] = 0.6
    bent = meshes.posed_vertices_m(q)["tongue"]
    disp = np.linalg.norm(bent - home, axis=1)
    x = home[:, 0]
    front, back = x > np.quantile(x, 0.9), x < np.quantile(x, 0.3)
    assert disp[front].mean() > 3e-3
    assert disp[back].max() < 1e-9
    # and the deformation is continuous: neighbouring vertices stay close
    faces = meshes.faces()["tongue"]
    edge = np.linalg.norm(bent[faces[:, 0]] - bent[faces[:, 1]], axis=1)
    edge0 = np.linalg.norm(home[faces[:, 0]] - home[faces[:, 1]], axis=1)
    assert edge.max() < 2.5 * edge0.max()


def test_module_functions_and_trajectories(model, meshes):
    v = posed_vertices_m(model, meshes.home_qpos)
    f = part_faces(model)
    assert {k: a.shape for k, a in v.items()} == {
        k: a.shape for k, a in meshes.posed_vertices_m(meshes.home_qpos).items()}
    assert set(f) == set(v)
    traj = meshes.vertex_trajectories_m(np.tile(meshes.home_qpos, (3, 1)))
    assert traj["jaw"].shape == (3,) + v["jaw"].shape


def test_bad_qpos_is_a_data_error(model, meshes):
    with pytest.raises(DataError, match="shape"):
        meshes.posed_vertices_m(np.zeros(model.nq + 1))
    q = meshes.home_qpos.copy()
    q[0] = np.nan
    with pytest.raises(DataError, match="NaN"):
        meshes.posed_vertices_m(q)


def test_clip_halfspace_cuts_a_box_in_half():
    import trimesh

    box = trimesh.creation.box(extents=(2.0, 4.0, 6.0))
    v, f = clip_halfspace(box.vertices, box.faces, np.array([0.0, 1.0, 0.0]), np.zeros(3))
    assert v[:, 1].min() >= -1e-12
    half = trimesh.Trimesh(v, f, process=False)
    # kept: the whole y = +2 face (2 x 6) and half of the four faces that cross y = 0
    # (two 4 x 6 faces and two 2 x 4 faces)
    expect = 2 * 6 + 0.5 * (2 * 4 * 6 + 2 * 2 * 4)
    assert half.area == pytest.approx(expect)
    v2, f2 = clip_halfspace(box.vertices, box.faces, np.array([0.0, 1.0, 0.0]),
                            np.array([0.0, 5.0, 0.0]))
    assert len(f2) == 0


def test_real_model_tongue_surface_carries_its_coils():
    """On the project's model the skinned tongue follows the tongue coils T1-T3: for
    random tongue postures within the joint ranges, each coil site stays as close to the
    tongue surface as it is at rest (within 1.5 mm)."""
    from artic_sim.articulator.model import ArticulatorModel

    art = ArticulatorModel.load()
    meshes = ArticulatorMeshes(art)
    assert "tongue" in meshes.parts and meshes.skinned
    m = art.mj_model
    sites = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, s) for s in ("T1", "T2", "T3")]

    def gaps_mm(q):
        d = meshes.kinematics(q)
        tongue = meshes.posed_vertices_m(q)["tongue"]
        return np.array([1000 * np.min(np.linalg.norm(tongue - d.site_xpos[s], axis=1))
                         for s in sites])

    rest = gaps_mm(art.home_qpos)
    rng = np.random.default_rng(3)
    tongue_joints = [n for n in art.joint_names if n.startswith("tongue")]
    for _ in range(5):
        q = art.home_qpos.copy()
        for name in tongue_joints:
            lo, hi = art.joint_range(name)
            q[art.qpos_index(name)] = rng.uniform(lo, hi) * 0.8
        assert np.all(gaps_mm(q) < rest + 1.5)


@pytest.mark.parametrize("n", [2, 3, 4, 5, 8, 12])
def test_interpolating_spline_matches_scipy(n):
    """The tongue tube's centre-line spline equals scipy's make_interp_spline (k = min(3,
    n - 1), not-a-knot) in value and first derivative, to 1e-12."""
    from scipy.interpolate import make_interp_spline

    from artic_sim.render.meshes import interpolating_spline

    rng = np.random.default_rng(n)
    x = np.concatenate([[0.0], np.cumsum(rng.uniform(0.1, 1.0, n - 1))])
    y = rng.normal(size=(n, 3))
    u = np.linspace(0.0, x[-1], 57)
    ref = make_interp_spline(x, y, k=min(3, n - 1))
    v, d = interpolating_spline(x, y, u)
    np.testing.assert_allclose(v, ref(u), atol=1e-12)
    np.testing.assert_allclose(d, ref.derivative()(u), atol=1e-12)
    np.testing.assert_allclose(interpolating_spline(x, y, x)[0], y, atol=1e-12)  # it interpolates


def test_moving_only_posing_leaves_out_the_one_bone_surfaces():
    """``deformable_with_normals(..., moving_only=True)`` (what a renderer asks for each
    frame) gives None for the surfaces of one bone (drawn as rigid nodes) and, for every
    other surface, the vertices and normals of the full posing, bit for bit."""
    from artic_sim.articulator.model import ArticulatorModel

    art = ArticulatorModel.load()
    meshes = ArticulatorMeshes(art, anatomy="auto")
    q = meshes.home_qpos.copy()
    q[_jid(meshes.mj_model, meshes.mj_model.joint(0).name)] += 0.05
    d = meshes.kinematics(q)
    all_v, all_n = (list(a) for a in meshes.deformable_with_normals(d, q))
    some_v, some_n = meshes.deformable_with_normals(d, q, moving_only=True)
    bones = meshes.deformable_bones()
    assert any(b < 0 for b in bones)  # (one-bone surfaces: VocalTractLab's teeth, palate...)
    for k, b in enumerate(bones):
        if b >= 0:
            assert some_v[k] is None and some_n[k] is None
        else:
            assert np.array_equal(some_v[k], all_v[k]) and np.array_equal(some_n[k], all_n[k])
