"""Offscreen pyrender frames of the articulator posed from MuJoCo states.

Headless by default (``artic_sim.render.headless``: EGL on Mesa). ``Renderer`` poses the
scene (``artic_sim.render.scene``: the merged rigid meshes, the cameras of ``VIEWS``) at a
qpos and draws each view through pyrender with this project's changes to its internals
(``artic_sim.render.pyrender_patches``). A frame of several views is the views side by side
(``Renderer.render_frame``); the frames of a video, rows of trajectories tiled and
labelled, are ``artic_sim.render.frames.VideoFrames``.
"""

from __future__ import annotations

from artic_sim.render import headless  # noqa: F401  (before OpenGL: EGL by default)

import os  # noqa: E402
from typing import Optional, Sequence  # noqa: E402

import numpy as np  # noqa: E402

from artic_sim.conventions import VIEWS  # noqa: E402,F401  (the view names, defined there)
from artic_sim.errors import RenderError  # noqa: E402
from artic_sim.render import pyrender_patches as patches  # noqa: E402
from artic_sim.render.meshes import ArticulatorMeshes  # noqa: E402
from artic_sim.render.scene import (BACKGROUND_RGB, COIL_RGBA, DEFAULT_VIEWS,  # noqa: E402,F401
                                    MARKER_SUBDIVISIONS, PART_RGBA, TARGET_RGBA, Camera,
                                    default_camera, look_at, material, rigid_groups,
                                    vertex_normals)
# re-exported: the frames' tiling and resampling, pyrender's import as the video worker makes
# it, and the MP4 writer ("artic_sim.render.renderer: ... MP4 writer", docs/interfaces.md);
# the video's frames themselves are artic_sim.render.frames.VideoFrames (above this module)
from artic_sim.render.overlay import label, tile  # noqa: E402,F401
from artic_sim.render.pyrender_patches import import_pyrender_without_scipy  # noqa: E402,F401
from artic_sim.render.video import (VideoWriter, resample_qpos, write_png,  # noqa: E402,F401
                                    write_video)

_GL_CONTEXTS_MADE = 0  # offscreen GL contexts this process has created (Renderer)


def gl_context_made() -> bool:
    """Whether this process has created an offscreen GL context (after which a forked
    child must not create its own: Mesa's EGL state and rasteriser threads do not survive
    a fork)."""
    return _GL_CONTEXTS_MADE > 0


class Renderer:
    """Renders posed frames of one model from one or more views.

    Rigid geoms of one body and one colour are merged into one mesh posed by the body's
    frame; deforming surfaces (the skinned tongue, flexes) are rewritten every frame.
    A Renderer is used by one thread only (its GL context is current there).

    Args:
        model: MjModel / ArticulatorModel, or an ``ArticulatorMeshes`` already built.
        width, height: size of each view's panel in pixels.
        views: names from ``VIEWS`` (or ``Camera`` objects).
        show_coils: draw the model's coil sites (named in ``coil_sites``) as small spheres.
        fast_shading: a light-weight Blinn-Phong shader instead of pyrender's PBR one.
        msaa_samples: multisample anti-aliasing samples (4, pyrender's default; 0 = off,
            about 3x faster on a CPU rasteriser).
        anatomy: "shapes" (the model's own geoms), "vtl" (VocalTractLab's surfaces,
            ``artic_sim.render.anatomy``) or "auto" (those where available, else the shapes).
    """

    def __init__(self, model, width: int = 480, height: int = 480,
                 views: Sequence = DEFAULT_VIEWS, show_coils: bool = True,
                 coil_sites: Sequence[str] = ("UL", "LL", "LI", "T1", "T2", "T3"),
                 fast_shading: bool = True, msaa_samples: int = 4, anatomy: str = "shapes"):
        import pyrender

        if width < 16 or height < 16:
            raise RenderError(f"image size {width}x{height} is too small (at least 16x16)")
        self.meshes = (model if isinstance(model, ArticulatorMeshes)
                       else ArticulatorMeshes(model, anatomy=anatomy))
        self.width, self.height = int(width), int(height)
        aspect = self.width / self.height
        self.cameras = [v if isinstance(v, Camera) else default_camera(v, self.meshes, aspect)
                        for v in views]
        if not self.cameras:
            raise RenderError("no views to render")
        self._pyrender = pyrender
        self._flags = pyrender.RenderFlags.FLAT if fast_shading else pyrender.RenderFlags.NONE
        self.scene = pyrender.Scene(bg_color=(*BACKGROUND_RGB, 1.0),
                                    ambient_light=(0.28, 0.28, 0.30))
        self._groups = rigid_groups(pyrender, self.scene, self.meshes,
                                    any(c.cutaway for c in self.cameras))
        self._deform_materials = [
            material(pyrender, rgba or PART_RGBA.get(p, PART_RGBA["other"]))
            for p, rgba in zip(self.meshes.deformable_parts(), self.meshes.deformable_rgba())]
        self._deform_views = self.meshes.deformable_views()
        self._deform_drawn = [any(w == "all" or (w == "cut") == c.cutaway for c in self.cameras)
                              for w in self._deform_views]
        self._deform_faces = self.meshes.deformable_faces()
        self._deform_nodes: list = []
        self._init_markers(coil_sites if show_coils else ())
        self._init_camera_and_lights(aspect)
        self._gl = self._make_context(fast_shading)
        self.msaa_samples = int(msaa_samples)
        if self.msaa_samples != 4:  # pyrender's fixed 4x multisampling
            patches.set_msaa_samples(self._gl, self.scene, self._flags, self.msaa_samples)

    def _init_markers(self, coil_sites: Sequence[str]) -> None:
        """The marker sphere (its radius a fraction of the model's size) and materials."""
        import mujoco
        import trimesh

        m = self.meshes.mj_model
        self._coil_ids = [i for i in (mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, s)
                                      for s in coil_sites) if i >= 0]
        span = np.ptp(np.vstack(list(self.meshes.posed_vertices_m(
            self.meshes.home_qpos).values())), axis=0).max()
        self._marker_radius = 0.012 * span
        sphere = trimesh.creation.icosphere(subdivisions=MARKER_SUBDIVISIONS,
                                            radius=self._marker_radius)
        self._sphere_v = np.asarray(sphere.vertices, dtype=np.float32)
        self._sphere_f = np.asarray(sphere.faces, dtype=np.int32)
        self._coil_material = material(self._pyrender, COIL_RGBA)
        self._target_material = material(self._pyrender, TARGET_RGBA)
        self._marker_nodes: list = []
        self._marker_node: dict = {}  # "coils" / "targets" -> pyrender Node

    def _init_camera_and_lights(self, aspect: float) -> None:
        """The camera (moved to each view in turn), a head light with it, a key light."""
        pyrender = self._pyrender
        self._camera_node = self.scene.add(pyrender.PerspectiveCamera(
            yfov=self.cameras[0].yfov_rad, aspectRatio=aspect, znear=0.002, zfar=5.0),
            pose=self.cameras[0].pose)
        self._head_light = self.scene.add(pyrender.DirectionalLight(color=np.ones(3),
                                                                    intensity=2.2),
                                          pose=self.cameras[0].pose)
        key = look_at(np.array([0.3, -0.3, 0.6]), np.zeros(3))
        self.scene.add(pyrender.DirectionalLight(color=np.ones(3), intensity=1.6), pose=key)

    def _make_context(self, fast_shading: bool):
        """The offscreen GL context (pyrender.OffscreenRenderer), patched for speed."""
        global _GL_CONTEXTS_MADE
        _GL_CONTEXTS_MADE += 1  # counted before the attempt: a failed one may leave state
        try:
            gl = self._pyrender.OffscreenRenderer(self.width, self.height)
        except Exception as exc:  # GL context creation: no EGL, no display
            raise RenderError(f"cannot create an offscreen OpenGL context "
                              f"({os.environ.get('PYOPENGL_PLATFORM')}): {exc}") from exc
        if fast_shading:
            gl._renderer._program_cache = patches.shader_cache()
            patches.fast_colour_readback(gl._renderer)
            patches.lean_forward_pass(gl._renderer, [g.cut for g in self._groups if g.cut])
        return gl

    def _marker_arrays(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(vertices (n * nv, 3), normals (n * nv, 3)) float32 of small spheres at ``points``
        (n, 3) m; a non-finite point's sphere collapses to one point (it draws nothing)."""
        pts = np.asarray(points, np.float32).reshape(-1, 3)
        bad = ~np.all(np.isfinite(pts), axis=1)
        verts = self._sphere_v[None] + np.where(bad[:, None], 0.0, pts)[:, None]
        verts[bad] = 0.0  # zero-area triangles: no fragments
        normals = np.tile(self._sphere_v / self._marker_radius, (len(pts), 1))
        return verts.reshape(-1, 3), normals

    def _markers(self, points: np.ndarray, mat):
        """One mesh of small spheres at ``points`` (n, 3) m."""
        pyrender = self._pyrender
        n, nv = len(points), len(self._sphere_v)
        verts, normals = self._marker_arrays(points)
        faces = (self._sphere_f[None] + (np.arange(n) * nv)[:, None, None]).reshape(-1, 3)
        return pyrender.Mesh([pyrender.Primitive(positions=verts, normals=normals,
                                                 indices=faces, material=mat)])

    # ------------------------------------------------------------------ posing
    def set_state(self, qpos: np.ndarray, targets_m: Optional[np.ndarray] = None) -> None:
        """Pose every mesh at ``qpos`` (nq,); optional coil targets (n, 3) m as markers.

        Rigid groups and deforming surfaces of one bone get new node poses; the other
        deforming surfaces and the markers keep their meshes and GL buffers, only their
        vertices are rewritten (a change in the number of target markers makes a new
        marker mesh)."""
        d = self.meshes.kinematics(qpos)
        for g in self._groups:
            tf = _body_pose(d, g.body_id)
            self.scene.set_pose(g.full, tf)
            if g.cut:
                self.scene.set_pose(g.cut, tf)
        deform, normals = self.meshes.deformable_with_normals(d, qpos, moving_only=True)
        if not self._deform_nodes:
            self._add_deform_nodes(deform, normals)
        self._gl._platform.make_current()  # once, for every upload below
        for k, (node, verts, norms) in enumerate(zip(self._deform_nodes, deform, normals)):
            b = self._deform_bones[k]
            if b >= 0:  # moves rigidly with its body: a new pose, the same vertices
                self.scene.set_pose(node, _body_pose(d, b))
            elif self._deform_drawn[k]:  # (a surface none of its views draws keeps its own)
                patches.update_vertex_buffer(self._gl, node.mesh.primitives[0], verts, norms,
                                             current=True)
        if self._coil_ids:
            self._set_markers("coils", d.site_xpos[self._coil_ids], self._coil_material)
        pts = None
        if targets_m is not None:
            pts = np.asarray(targets_m, dtype=np.float64).reshape(-1, 3)
            if not np.any(np.all(np.isfinite(pts), axis=1)):
                pts = None
        self._set_markers("targets", pts, self._target_material)
        self._marker_nodes = [n for n in self._marker_node.values() if n is not None]

    def _add_deform_nodes(self, deform: list, normals: list) -> None:
        """The deforming surfaces' meshes, first posed: open ones drawn double-sided; those
        of one bone (``ArticulatorMeshes.deformable_bones``) in their body's frame."""
        pyrender = self._pyrender
        lean = getattr(self._gl._renderer._forward_pass, "open_nodes", None)
        self._deform_bones = self.meshes.deformable_bones()
        for k, (verts, norms, faces, mat, closed) in enumerate(zip(
                deform, normals, self._deform_faces, self._deform_materials,
                self.meshes.deformable_closed())):
            if self._deform_bones[k] >= 0:
                verts = self.meshes.skinned[k].vertices_bone_m[0]
                norms = vertex_normals(verts, faces)
            prim = pyrender.Primitive(positions=verts.astype(np.float32),
                                      normals=norms.astype(np.float32), indices=faces,
                                      material=mat)
            node = patches.in_order(self.scene.add(pyrender.Mesh([prim])))
            self._deform_nodes.append(node)
            if lean is not None and not closed:  # open: drawn double-sided
                lean.add(node)

    def _set_markers(self, key: str, points: Optional[np.ndarray], mat) -> None:
        """Markers ``key`` at ``points`` (n, 3) m (None: none): vertices rewritten in place
        while n is unchanged, else the marker mesh is replaced."""
        node = self._marker_node.get(key)
        n_old = -1 if node is None else len(node.mesh.primitives[0].positions)
        n_new = -1 if points is None else len(points) * len(self._sphere_v)
        if node is not None and n_old == n_new:
            patches.update_vertex_buffer(self._gl, node.mesh.primitives[0],
                                         *self._marker_arrays(points), current=True)
            return
        if node is not None:
            self.scene.remove_node(node)
        self._marker_node[key] = (None if points is None
                                  else patches.in_order(self.scene.add(self._markers(points, mat))))

    def _render_camera(self, cam: Camera, flags=None, seg_node_map=None) -> np.ndarray:
        for g in self._groups:
            g.full.mesh.is_visible = g.full_visible(cam.cutaway)
            if g.cut:
                g.cut.mesh.is_visible = cam.cutaway
        for node, where in zip(self._deform_nodes, self._deform_views):
            node.mesh.is_visible = where == "all" or (where == "cut") == cam.cutaway
        for node in self._marker_nodes:  # with a face the markers are inside it
            node.mesh.is_visible = cam.cutaway or not self.meshes.has_face
        self._camera_node.camera.yfov = cam.yfov_rad
        self.scene.set_pose(self._camera_node, cam.pose)
        self.scene.set_pose(self._head_light, cam.pose)
        try:
            color, _ = self._gl.render(self.scene, flags=self._flags if flags is None else flags,
                                       seg_node_map=seg_node_map)
        except Exception as exc:
            raise RenderError(f"offscreen rendering failed: {exc}") from exc
        return np.ascontiguousarray(color[:, :, :3])

    def project_px(self, points_m: np.ndarray, view: int = 0) -> np.ndarray:
        """Pixel coordinates (n, 2) (column, row; row 0 at the top) of world points (n, 3) m."""
        cam = self.cameras[view]
        pts = np.asarray(points_m, float).reshape(-1, 3)
        world_to_cam = np.linalg.inv(cam.pose)
        pc = pts @ world_to_cam[:3, :3].T + world_to_cam[:3, 3]
        f = 0.5 * self.height / np.tan(cam.yfov_rad / 2)
        col = 0.5 * self.width + f * pc[:, 0] / -pc[:, 2]
        row = 0.5 * self.height - f * pc[:, 1] / -pc[:, 2]
        return np.stack([col, row], axis=1)

    def piece_mask(self, names: Sequence[str], view: int = 0) -> np.ndarray:
        """Where the rigid pieces ``names`` are visible in ``view`` at the current state:
        (height, width) bool, from a segmentation render (call after :meth:`set_state`).
        Pieces are drawn merged per body and colour: a merged mesh counts when any of its
        pieces is named."""
        wanted = set(names)
        return self._mask(lambda g: bool(wanted & set(g.names)), lambda k: False, view)

    def part_mask(self, parts: Sequence[str], view: int = 0) -> np.ndarray:
        """Where the parts ``parts`` (``artic_sim.render.meshes.PARTS``: rigid pieces and
        deforming surfaces alike) are visible in ``view`` at the current state: (height,
        width) bool (call after :meth:`set_state`)."""
        wanted = set(parts)
        part_of = {p.name: p.part for p in self.meshes.rigid}
        deform = self.meshes.deformable_parts()
        return self._mask(lambda g: any(part_of[n] in wanted for n in g.names),
                          lambda k: deform[k] in wanted, view, markers=False)

    def _mask(self, group_wanted, deform_wanted, view: int, markers: bool = True
              ) -> np.ndarray:
        """A segmentation render of ``view``: True where a wanted rigid group or deforming
        surface (its index) is the nearest surface; the coil and target markers never
        count, and hide what is behind them only where ``markers``."""
        cam = self.cameras[view]
        seg = {}
        for g in self._groups:
            if not (g.full_visible(cam.cutaway) or (cam.cutaway and g.cut)):
                continue
            node = g.cut if (cam.cutaway and g.cut) else g.full
            seg[node] = (255, 255, 255) if group_wanted(g) else (0, 0, 64)
        for k, (node, where) in enumerate(zip(self._deform_nodes, self._deform_views)):
            if where == "all" or (where == "cut") == cam.cutaway:
                seg[node] = (255, 255, 255) if deform_wanted(k) else (0, 0, 64)
        for node in self._marker_nodes if markers else ():
            seg[node] = (0, 0, 64)
        color = self._render_camera(cam, flags=self._pyrender.RenderFlags.SEG,
                                    seg_node_map=seg)
        return color[:, :, 0] > 127

    def render_views(self, qpos: np.ndarray, targets_m: Optional[np.ndarray] = None
                     ) -> list[np.ndarray]:
        """One RGB image (height, width, 3) uint8 per view at ``qpos`` (nq,)."""
        self.set_state(qpos, targets_m)
        return [self._render_camera(c) for c in self.cameras]

    def render_frame(self, qpos: np.ndarray, targets_m: Optional[np.ndarray] = None
                     ) -> np.ndarray:
        """The views side by side: (height, width * n_views, 3) uint8."""
        return np.concatenate(self.render_views(qpos, targets_m), axis=1)

    def close(self) -> None:
        """Free the GL context (``pyrender_patches.release_context``)."""
        gl, self._gl = getattr(self, "_gl", None), None
        if gl is not None:
            patches.release_context(gl)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()




def _body_pose(data, body: int) -> np.ndarray:
    """Body ``body``'s world transform (4, 4) in ``data``."""
    tf = np.eye(4)
    tf[:3, :3] = data.xmat[body].reshape(3, 3)
    tf[:3, 3] = data.xpos[body]
    return tf


def render_png(model, qpos: np.ndarray, path, width: int = 480, height: int = 480,
               views: Sequence = DEFAULT_VIEWS) -> np.ndarray:
    """Render one frame at ``qpos`` (nq,) and write it to ``path`` (PNG, atomic)."""
    with Renderer(model, width, height, views) as r:
        frame = r.render_frame(qpos)
    write_png(path, frame)
    return frame
