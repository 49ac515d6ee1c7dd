"""The interactive viewer: playback keys, run loading, target markers, and a real window
under Xvfb (MUJOCO_GL=glfw in a subprocess) whose screenshot shows the model."""

import os
import shutil
import subprocess
import sys

import mujoco
import numpy as np
import pytest

from artic_sim.errors import DataError
from artic_sim.render.viewer import (KEY_COMMA, KEY_LEFT_BRACKET, KEY_PERIOD, KEY_RIGHT_BRACKET,
                              KEY_SPACE, KEY_ZERO, Playback, draw_targets, load_run)


@pytest.fixture(scope="module")
def articulator():
    from artic_sim.articulator.model import ArticulatorModel

    return ArticulatorModel.load()


@pytest.fixture
def run_dir(tmp_path, articulator):
    """A run folder as sim-animate writes it: the jaw opening and closing over 1 s."""
    q = np.tile(articulator.home_qpos, (200, 1))
    q[:, articulator.qpos_index("jaw_open")] += 0.15 * np.sin(np.linspace(0, 2 * np.pi, 200))
    targets = articulator.coil_positions_at_m(q) + np.array([0.0, 0.0, 0.003])
    np.savez(tmp_path / "trajectories.npz", qpos_physics=q, targets_m=targets)
    return tmp_path


def test_playback_keys_and_real_time_advance():
    pb = Playback(n_frames=100)
    assert pb.advance(0.1) == 20  # 0.1 s at 200 Hz
    pb.key(KEY_SPACE)
    assert pb.paused and pb.advance(1.0) == 20
    pb.key(KEY_PERIOD)
    assert pb.advance(0.0) == 21
    pb.key(KEY_COMMA)
    pb.key(KEY_COMMA)
    assert pb.advance(0.0) == 19
    pb.key(KEY_SPACE)
    pb.key(KEY_RIGHT_BRACKET)
    assert pb.speed == 2.0
    assert pb.advance(0.1) == 59  # twice as fast: 40 frames in 0.1 s
    pb.key(KEY_LEFT_BRACKET)
    pb.key(KEY_LEFT_BRACKET)
    assert pb.speed == 0.5
    assert pb.advance(0.5) == (59 + 50) % 100  # loops at the end
    pb.key(KEY_ZERO)
    assert pb.frame == 0.0
    for _ in range(10):
        pb.key(KEY_LEFT_BRACKET)
    assert pb.speed == 1 / 16


def test_load_run_and_its_errors(run_dir, tmp_path_factory):
    run = load_run(run_dir)
    assert run.qpos.shape[0] == 200 and run.targets_m.shape == (200, 6, 3)
    assert run.source == "qpos_physics"
    empty = tmp_path_factory.mktemp("empty")
    with pytest.raises(DataError, match="not a sim-animate output folder"):
        load_run(empty)
    with pytest.raises(DataError, match="not found"):
        load_run(empty / "missing")
    np.savez(empty / "trajectories.npz", qpos_physics=np.full((3, 4), np.nan))
    with pytest.raises(DataError, match="finite"):
        load_run(empty)


def test_targets_become_scene_spheres(articulator):
    scene = mujoco.MjvScene(articulator.mj_model, maxgeom=16)
    pts = articulator.rest_coil_positions_m + 0.001
    pts[2] = np.nan  # a missing target is skipped
    draw_targets(scene, pts)
    assert scene.ngeom == 5
    got = np.array([scene.geoms[i].pos for i in range(scene.ngeom)])
    np.testing.assert_allclose(got, np.delete(pts, 2, axis=0), atol=1e-7)
    assert all(scene.geoms[i].type == mujoco.mjtGeom.mjGEOM_SPHERE for i in range(5))
    draw_targets(scene, None)
    assert scene.ngeom == 0


def _xvfb_view(args, shot, timeout_s=90):
    env = dict(os.environ, MUJOCO_GL="glfw")
    env.pop("PYOPENGL_PLATFORM", None)
    cmd = ["xvfb-run", "-a", "-s", "-screen 0 1024x768x24", sys.executable, "-m",
           "artic_sim.cli.main", "view", *args, "--max-seconds", "3", "--screenshot", str(shot)]
    return subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=timeout_s)


def _model_pixels(image):
    a = image.astype(int)
    pink = (a[..., 0] > a[..., 1] + 40) & (a[..., 0] > 120)  # lips and tongue
    bone = (a[..., :3].min(axis=2) > 150)  # teeth, palate, jaw
    return pink.sum(), bone.sum()


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("xvfb-run") is None, reason="needs xvfb-run")
def test_viewer_window_under_xvfb_shows_the_run(run_dir, tmp_path):
    from PIL import Image

    shot = tmp_path / "shot.png"
    proc = _xvfb_view([str(run_dir)], shot)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "viewer closed after" in proc.stdout
    image = np.asarray(Image.open(shot).convert("RGB"))
    assert image.std() > 10  # not blank
    pink, bone = _model_pixels(image)
    assert pink > 500 and bone > 500  # the model's soft tissue and bone are on screen


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("xvfb-run") is None, reason="needs xvfb-run")
def test_viewer_model_only_under_xvfb(tmp_path):
    from PIL import Image

    shot = tmp_path / "shot.png"
    proc = _xvfb_view(["--articulator-only"], shot)
    assert proc.returncode == 0, proc.stderr[-2000:]
    image = np.asarray(Image.open(shot).convert("RGB"))
    pink, bone = _model_pixels(image)
    assert image.std() > 10 and pink > 500 and bone > 500


def test_view_command_needs_one_source(capsys):
    from artic_sim.cli.main import main

    assert main(["view"]) == 2
    assert "RUN_DIR or --articulator-only" in capsys.readouterr().err


def test_loading_screen_is_not_a_scene():
    from artic_sim.render.viewer import shows_a_scene

    loading = np.zeros((100, 200, 3), np.uint8)
    loading[:, 120:] = 64  # the grey UI panel
    loading[5:12, 10:60] = 255  # "LOADING..."
    assert not shows_a_scene(loading)
    shaded = np.random.default_rng(0).integers(0, 256, (100, 200, 3), dtype=np.uint8)
    assert shows_a_scene(shaded)


@pytest.mark.skipif(__import__("importlib").util.find_spec("vocaltractlab_cython") is None,
                    reason="needs vocaltractlab_cython")
def test_viewer_shows_the_videos_meshes_as_mujoco_skins(articulator, tmp_path, monkeypatch):
    """artic view's model carries VocalTractLab's surfaces and the face as MuJoCo skins on
    the same bodies: MuJoCo's own skinning of them (mjv_updateScene) puts every vertex where
    the video's renderer does (float32 precision), with the jaw open; the model's own geoms
    are invisible and its joints unchanged."""
    from artic_sim.render.meshes import ArticulatorMeshes
    from artic_sim.render.viewer import viewer_model

    monkeypatch.setenv("ARTIC_SIM_VTL_CACHE", str(tmp_path / "cache"))
    m = viewer_model(articulator)
    assert m.nskin > 0 and m.nq == articulator.mj_model.nq
    assert np.all(m.geom_rgba[m.geom_group <= 2, 3] == 0)
    q = articulator.home_qpos.copy()
    q[articulator.qpos_index("jaw_open")] += 0.2
    d = mujoco.MjData(m)
    d.qpos[:] = q
    mujoco.mj_forward(m, d)
    scn = mujoco.MjvScene(m, 2000)
    mujoco.mjv_updateScene(m, d, mujoco.MjvOption(), None, mujoco.MjvCamera(),
                           mujoco.mjtCatBit.mjCAT_ALL, scn)
    meshes = ArticulatorMeshes(articulator, anatomy="vtl")
    ours = np.vstack([v for s, v in zip(meshes.skinned,
                                        meshes.deformable_vertices_m(meshes.kinematics(q)))
                      if s.views != "cut"])
    theirs = np.asarray(scn.skinvert).reshape(-1, 3)
    assert theirs.shape == ours.shape
    assert np.abs(theirs - ours).max() < 1e-6
