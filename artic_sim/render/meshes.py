"""Triangle meshes of the articulator's parts, posed from a MuJoCo state (no GL here).

Every visible MjModel geom (groups 0-2 by default, as MuJoCo's viewer shows) becomes a
triangle mesh in its geom frame and is assigned to one *part* by name
(``artic_sim.render.surfaces``: skull, jaw, lips, tongue, face, other). The tongue's
segment geoms are replaced by one smooth tube skinned to the segment bodies' frames
(``artic_sim.render.tube``), so it bends with the segments; the face's skin
(``artic_sim.render.face``) is added, skinned to the skull, jaw and lips; with
``anatomy="vtl"`` VocalTractLab's surfaces (``artic_sim.render.anatomy``) replace the
model's own shapes.

Flex bodies (if the model has any) are taken as they are: their vertices are read from
``MjData.flexvert_xpos``.  All positions are metres in the model frame (x anterior,
z superior, y to the speaker's left).
"""

from __future__ import annotations

from typing import Optional, Sequence

import mujoco
import numpy as np

from artic_sim.errors import DataError, ModelError
from artic_sim.render import anatomy
from artic_sim.render import face as face_mod
from artic_sim.render import section
from artic_sim.render.surfaces import (  # noqa: F401  (this module's API too)
    CAPSULE_COUNT, CYLINDER_SECTIONS, ELLIPSOID_SUBDIVISIONS, PARTS, SPHERE_SUBDIVISIONS,
    Bodies, FlexSurface, RigidPiece, SkinnedSurface, _TEETH, _mj_model, _name, _part_of_name,
    body_part, clip_halfspace, geom_part, home_qpos, mj_model_of, primitive_mesh,
    skinned_at_rest, vertex_normals)
from artic_sim.render.tube import (TUBE_RING, TUBE_STATIONS,  # noqa: F401
                                   interpolating_spline, tube_surface, tube_weights)


ANATOMIES = ("shapes", "vtl", "auto")  # ArticulatorMeshes' anatomy


def _world(xpos: np.ndarray, xmat: np.ndarray, local: np.ndarray) -> np.ndarray:
    return local @ xmat.reshape(3, 3).T + xpos


class ArticulatorMeshes:
    """The triangle meshes of a model's parts, and their posing from ``qpos``.

    Args:
        model: a ``mujoco.MjModel`` or an object with ``.mj_model`` (``ArticulatorModel``).
        groups: geom groups to include (MuJoCo's viewer shows 0, 1, 2 by default).
        skin_tongue: replace the tongue's rigid segment geoms by one skinned tube.
        anatomy: "shapes" (the model's own), "vtl" (VocalTractLab's surfaces) or "auto".
        face: add the face (``artic_sim.render.face``) where the model has a skull, a jaw
            and two lips; the face views then draw only the teeth of the rigid pieces.
    """

    def __init__(self, model, groups: Sequence[int] = (0, 1, 2), skin_tongue: bool = True,
                 anatomy: str = "shapes", face: bool = True):
        if anatomy not in ANATOMIES:
            raise DataError(f"anatomy must be one of {', '.join(ANATOMIES)}, got {anatomy!r}")
        self.mj_model = _mj_model(model)
        m = self.mj_model
        self.home_qpos = home_qpos(model)
        if self.home_qpos.shape != (m.nq,):
            raise ModelError(f"home posture has shape {self.home_qpos.shape}, model nq = {m.nq}")
        self._data = mujoco.MjData(m)
        self._data.qpos[:] = self.home_qpos
        mujoco.mj_kinematics(m, self._data)
        home = self._data
        self.rigid: list[RigidPiece] = []
        self.skinned: list[SkinnedSurface] = []
        self.flexes: list[FlexSurface] = []
        tongue_geoms: list[int] = []
        for g in range(m.ngeom):
            if int(m.geom_group[g]) not in groups or m.geom_rgba[g, 3] <= 0:
                continue
            part = geom_part(m, g)
            mesh = primitive_mesh(m, g)
            if mesh is None:
                continue
            gname = _name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or f"geom{g}"
            if part == "tongue" and skin_tongue and int(m.geom_bodyid[g]) != 0:
                tongue_geoms.append(g)
            self.rigid.append(RigidPiece(gname, part, g, mesh[0], mesh[1],
                                         bool(_TEETH.search(gname))))
        tongue_bodies = sorted({int(m.geom_bodyid[g]) for g in tongue_geoms})
        if len(tongue_bodies) >= 2:
            self.skinned.append(self._skin_tube("tongue", tongue_bodies, tongue_geoms, home))
            self.rigid = [p for p in self.rigid if p.geom_id not in set(tongue_geoms)]
        for f in range(getattr(m, "nflex", 0)):
            surf = self._flex_surface(f)
            if surf is not None:
                self.flexes.append(surf)
        self.anatomy = "shapes"
        self._deform_memo = None  # (key, vertices, normals): deformable_with_normals
        self._all_faces: dict = {}  # moving_only -> the posed surfaces' faces as one mesh
        bodies = Bodies(m, home)
        self.has_face = face and len({bodies.skull, bodies.jaw, bodies.upper_lip,
                                      bodies.lower_lip}) == 4
        if anatomy in ("vtl", "auto"):
            self._use_vtl_anatomy(required=anatomy == "vtl")
        self.cutaway_frame_m = np.zeros((0, 3))  # what the cutaway frames besides the tract
        if self.has_face:  # the face's skin: the face views show it, not the bones inside;
            # the cutaway its midsagittal section (artic_sim.render.section)
            self.skinned += face_mod.face_surfaces(bodies) + section.section_surfaces(bodies)
            self.cutaway_frame_m = section.frame_points_m(bodies)
        if not (self.rigid or self.skinned or self.flexes):
            raise ModelError("the model has no visible geoms to render")

    def _use_vtl_anatomy(self, required: bool) -> None:
        """VocalTractLab's surfaces (``artic_sim.render.anatomy``) instead of the model's
        own shapes, where they are to be had (else the shapes stay, or ModelError when
        ``required``)."""
        surfaces = anatomy.load(self.mj_model, self.home_qpos, face=self.has_face)
        if surfaces is None:
            if required:
                raise ModelError("VocalTractLab's anatomy is not available "
                                 "(vocaltractlab_cython is not installed)")
            return
        self.rigid, self.skinned, self.anatomy = [], surfaces, "vtl"

    # ----------------------------------------------------------------- construction
    def _skin_tube(self, part, bodies, geoms, home) -> SkinnedSurface:
        m = self.mj_model
        per_body_pts = []
        for b in bodies:
            pts = []
            for p in self.rigid:
                if p.geom_id in geoms and int(m.geom_bodyid[p.geom_id]) == b:
                    pts.append(_world(home.geom_xpos[p.geom_id], home.geom_xmat[p.geom_id],
                                      p.vertices_local_m))
            per_body_pts.append(np.vstack(pts))
        centres = np.array([0.5 * (p.min(axis=0) + p.max(axis=0)) for p in per_body_pts])
        # order the segments along the chain as they are (body id order follows the tree)
        k = len(bodies)
        tang = np.gradient(centres, axis=0)
        tang /= np.maximum(np.linalg.norm(tang, axis=1, keepdims=True), 1e-12)
        lat_axis = np.array([0.0, 1.0, 0.0])
        r_lat, r_up, along_lo, along_hi = [], [], [], []
        for i in range(k):
            rel = per_body_pts[i] - centres[i]
            lat = lat_axis - (tang[i] @ lat_axis) * tang[i]
            lat /= np.linalg.norm(lat)
            up = np.cross(tang[i], lat)
            r_lat.append(np.abs(rel @ lat).max())
            r_up.append(np.abs(rel @ up).max())
            along = rel @ tang[i]
            along_lo.append(-along.min())
            along_hi.append(along.max())
        ends = (max(along_lo[0], 1e-4), max(along_hi[-1], 1e-4))
        verts, faces, vparam = tube_surface(centres, np.array(r_lat), np.array(r_up), ends)
        return skinned_at_rest(part, part, bodies, tube_weights(vparam, k), verts, faces, home)

    def _flex_surface(self, f: int) -> Optional[FlexSurface]:
        m = self.mj_model
        name = _name(m, mujoco.mjtObj.mjOBJ_FLEX, f) or f"flex{f}"
        part = _part_of_name(name) or "other"
        vadr, vnum = int(m.flex_vertadr[f]), int(m.flex_vertnum[f])
        dim = int(m.flex_dim[f])
        if dim == 2:
            eadr, enum = int(m.flex_elemdataadr[f]), int(m.flex_elemnum[f])
            tri = np.asarray(m.flex_elem[eadr:eadr + 3 * enum]).reshape(-1, 3)
        elif dim == 3 and int(m.flex_shellnum[f]) > 0:
            sadr, snum = int(m.flex_shelldataadr[f]), int(m.flex_shellnum[f])
            tri = np.asarray(m.flex_shell[sadr:sadr + 3 * snum]).reshape(-1, 3)
        else:
            return None
        return FlexSurface(name, part, np.arange(vadr, vadr + vnum), tri.astype(np.int32))

    # ----------------------------------------------------------------- posing
    @property
    def parts(self) -> tuple[str, ...]:
        """The parts present, in :data:`PARTS` order."""
        have = {p.part for p in self.rigid} | {s.part for s in self.skinned} | {
            f.part for f in self.flexes}
        return tuple(p for p in PARTS if p in have)

    def check_qpos(self, qpos: np.ndarray, path=None) -> np.ndarray:
        """``qpos`` as float64 of shape (..., nq), finite, else DataError."""
        q = np.asarray(qpos, dtype=np.float64)
        if q.shape[-1:] != (self.mj_model.nq,):
            raise DataError(f"qpos has shape {q.shape}, expected (..., {self.mj_model.nq})", path)
        if not np.all(np.isfinite(q)):
            raise DataError("qpos contains NaN or infinite values", path)
        return q

    def kinematics(self, qpos: np.ndarray) -> mujoco.MjData:
        """Forward kinematics at ``qpos`` (nq,): the (internal, reused) MjData."""
        d = self._data
        d.qpos[:] = self.check_qpos(qpos)
        mujoco.mj_kinematics(self.mj_model, d)
        if self.flexes:
            mujoco.mj_flex(self.mj_model, d)
        return d

    def piece_transforms(self, data: mujoco.MjData) -> np.ndarray:
        """(n_rigid, 4, 4) world transforms of the rigid pieces' geom frames."""
        ids = np.array([p.geom_id for p in self.rigid], dtype=int)
        out = np.zeros((len(ids), 4, 4))
        out[:, :3, :3] = data.geom_xmat[ids].reshape(-1, 3, 3)
        out[:, :3, 3] = data.geom_xpos[ids]
        out[:, 3, 3] = 1.0
        return out

    def deformable_vertices_m(self, data: mujoco.MjData) -> list[np.ndarray]:
        """Vertices (V, 3) m of each skinned surface, then each flex, at ``data``'s state."""
        out = [s.posed_m(data.xpos, data.xmat) for s in self.skinned]
        out += [np.asarray(data.flexvert_xpos[f.vert_ids]) for f in self.flexes]
        return out

    def deformable_with_normals(self, data: mujoco.MjData, qpos: np.ndarray,
                                moving_only: bool = False) -> tuple[list, list]:
        """(vertices, unit vertex normals) (V, 3) of every deforming surface at ``data``
        (the state of ``qpos``), the normals of all surfaces in one pass
        (``artic_sim.render.surfaces.vertex_normals``). ``moving_only``: None for the
        surfaces of one bone (:meth:`deformable_bones`: a renderer poses those as nodes).
        The last state's are kept: renderers sharing these meshes (the panels of a frame)
        pose them once."""
        key = (np.asarray(qpos, dtype=np.float64).tobytes(), bool(moving_only))
        if self._deform_memo is not None and self._deform_memo[0] == key:
            return self._deform_memo[1], self._deform_memo[2]
        posed = self._posed_surfaces(moving_only)
        verts = [self.skinned[k].posed_m(data.xpos, data.xmat) for k in posed]
        verts += [np.asarray(data.flexvert_xpos[f.vert_ids]) for f in self.flexes]
        faces = self._faces_of(moving_only)
        normals = []
        if verts:
            n = vertex_normals(np.vstack(verts), faces)
            normals = np.split(n, np.cumsum([len(v) for v in verts])[:-1])
        verts, normals = self._with_gaps(posed, verts), self._with_gaps(posed, normals)
        self._deform_memo = (key, verts, normals)
        return verts, normals

    def _posed_surfaces(self, moving_only: bool) -> list[int]:
        """The indices of the skinned surfaces :meth:`deformable_with_normals` poses."""
        return [k for k, s in enumerate(self.skinned)
                if not (moving_only and len(s.body_ids) == 1)]

    def _with_gaps(self, posed: list, arrays: list) -> list:
        """``arrays`` of the ``posed`` surfaces (then the flexes) with None for the others."""
        it, posed = iter(arrays), set(posed)
        return [next(it) if k in posed else None for k in range(len(self.skinned))] + list(it)

    def _faces_of(self, moving_only: bool) -> np.ndarray:
        """The faces of the surfaces :meth:`deformable_with_normals` poses, as one mesh."""
        if moving_only not in self._all_faces:
            posed = self._posed_surfaces(moving_only)
            faces, off = [], 0
            for f, nv in [(self.skinned[k].faces, self.skinned[k].vertices_bone_m.shape[1])
                          for k in posed] + [
                    (f.faces, len(f.vert_ids)) for f in self.flexes]:
                faces.append(f + off)
                off += nv
            self._all_faces[moving_only] = (np.vstack(faces) if faces
                                            else np.zeros((0, 3), np.int32))
        return self._all_faces[moving_only]

    def in_face_views(self, piece: RigidPiece) -> bool:
        """Whether the face views draw rigid piece ``piece``: all of them without the face,
        only the teeth with it (the rest lies inside the face; the cutaway shows it)."""
        return not self.has_face or piece.is_teeth

    def deformable_faces(self) -> list[np.ndarray]:
        return [s.faces for s in self.skinned] + [f.faces for f in self.flexes]

    def deformable_parts(self) -> list[str]:
        return [s.part for s in self.skinned] + [f.part for f in self.flexes]

    def deformable_views(self) -> list[str]:
        """Where each deforming surface is drawn: "all", "cut" (the cutaway) or "full"."""
        return [s.views for s in self.skinned] + ["all"] * len(self.flexes)

    def deformable_bones(self) -> list[int]:
        """Per deforming surface, the one body it moves rigidly with (a skinned surface of a
        single bone), else -1: a renderer poses those as nodes instead of rewriting them."""
        return [int(s.body_ids[0]) if len(s.body_ids) == 1 else -1 for s in self.skinned] + \
            [-1] * len(self.flexes)

    def deformable_closed(self) -> list[bool]:
        """Whether each deforming surface is closed (else it is drawn double-sided)."""
        return [s.closed for s in self.skinned] + [False] * len(self.flexes)

    def deformable_rgba(self) -> list:
        """Each deforming surface's own colour, or None (its part's)."""
        return [s.rgba for s in self.skinned] + [None] * len(self.flexes)

    def faces(self) -> dict[str, np.ndarray]:
        """Triangles (F, 3) per part, indexing that part's rows of :meth:`posed_vertices_m`."""
        out: dict[str, list[np.ndarray]] = {}
        counts: dict[str, int] = {}
        items = [(p.part, len(p.vertices_local_m), p.faces) for p in self.rigid]
        items += [(s.part, s.vertices_bone_m.shape[1], s.faces) for s in self.skinned]
        items += [(f.part, len(f.vert_ids), f.faces) for f in self.flexes]
        for part, nv, f in items:
            off = counts.get(part, 0)
            out.setdefault(part, []).append(f + off)
            counts[part] = off + nv
        return {k: np.vstack(v).astype(np.int32) for k, v in out.items()}

    def posed_vertices_m(self, qpos: np.ndarray) -> dict[str, np.ndarray]:
        """Vertices (V_part, 3) m of every part at ``qpos`` (nq,), rows matching :meth:`faces`."""
        d = self.kinematics(qpos)
        out: dict[str, list[np.ndarray]] = {}
        for p, tf in zip(self.rigid, self.piece_transforms(d)):
            out.setdefault(p.part, []).append(p.vertices_local_m @ tf[:3, :3].T + tf[:3, 3])
        for part, v in zip(self.deformable_parts(), self.deformable_vertices_m(d)):
            out.setdefault(part, []).append(v)
        return {k: np.vstack(v) for k, v in out.items()}

    def vertex_trajectories_m(self, qpos: np.ndarray) -> dict[str, np.ndarray]:
        """Vertices (T, V_part, 3) m of every part for a trajectory ``qpos`` (T, nq)."""
        q = self.check_qpos(qpos)
        if q.ndim != 2:
            raise DataError(f"qpos trajectory must be (T, nq), got {q.shape}")
        frames = [self.posed_vertices_m(qk) for qk in q]
        return {k: np.stack([f[k] for f in frames]) for k in frames[0]} if frames else {}


def posed_vertices_m(model, qpos: np.ndarray) -> dict[str, np.ndarray]:
    """Vertices (V_part, 3) m of every part of ``model`` at ``qpos`` (nq,) (see ArticulatorMeshes)."""
    return ArticulatorMeshes(model).posed_vertices_m(qpos)


def part_faces(model) -> dict[str, np.ndarray]:
    """Triangles (F, 3) of every part, matching :func:`posed_vertices_m`'s rows."""
    return ArticulatorMeshes(model).faces()