"""The building blocks of the articulator's meshes (no GL here): which part a geom or body
belongs to, each geom's triangle mesh, surfaces skinned to body frames and their posing,
vertex normals and a half-space clip.

Parts, by name (first match wins; checked on the geom's name, then on its body and the
body's ancestors):

    skull   skull, palate, maxilla, upper teeth, anything fixed to the world
    jaw     jaw / mandible and lower teeth
    lips    upper and lower lip
    tongue  the tongue
    face    the face's skin (``artic_sim.render.face``; no geom is of this part)
    other   anything else

All positions are metres in the model frame (x anterior, z superior, y to the speaker's
left). ``artic_sim.render.meshes`` builds a model's meshes from these.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Optional

import mujoco
import numpy as np

from artic_sim.errors import ModelError

PARTS: tuple[str, ...] = ("skull", "jaw", "lips", "tongue", "face", "other")

# first match wins; checked on the geom's name, then on its body and the body's ancestors
_PART_PATTERNS: tuple[tuple[str, re.Pattern], ...] = (
    ("tongue", re.compile(r"tongue|lingu|genioglos|\bT[123]\b", re.I)),
    ("lips", re.compile(r"lip|labi|orbicular|mouth", re.I)),
    ("jaw", re.compile(r"jaw|mandib|lower_?(teeth|tooth|incis)|chin|condyl", re.I)),
    ("skull", re.compile(r"skull|palat|maxill|upper_?(teeth|tooth|incis)|head|crani|pharyn|"
                         r"velum|teeth|tooth|hyoid|world", re.I)),
)

_TEETH = re.compile(r"teeth|tooth|incis|dent", re.I)

# tessellation: modest, because the renderer is usually Mesa's CPU rasteriser, whose cost
# (with multisampling especially) grows with the triangle count; the smooth normals hide
# the facets at video sizes
CAPSULE_COUNT = (12, 8)  # trimesh capsule: (around, rings) -> 192 triangles (was (16, 8),
# 256: capsules were ~3/4 of the triangles a CPU rasteriser sets up per view; (12, 8) keeps
# the exact radius on both axes, which (12, 6) and (x, 4) do not, and round silhouettes)
CYLINDER_SECTIONS = 16
SPHERE_SUBDIVISIONS = 2  # icosphere: 320 triangles
ELLIPSOID_SUBDIVISIONS = 2


@dataclass(frozen=True)
class RigidPiece:
    """One geom's triangle mesh in its own geom frame (it moves rigidly with the geom)."""

    name: str
    part: str
    geom_id: int
    vertices_local_m: np.ndarray  # (V, 3) float64, geom frame
    faces: np.ndarray  # (F, 3) int32
    is_teeth: bool


@dataclass(frozen=True)
class SkinnedSurface:
    """A surface skinned to body frames: v = sum_k w_k (R_k v_k + p_k) (linear-blend skinning)."""

    name: str
    part: str
    body_ids: np.ndarray  # (K,) int: the bones
    weights: np.ndarray  # (V, K) float64, rows sum to 1
    vertices_bone_m: np.ndarray  # (K, V, 3) float64: each vertex in each bone's home frame
    faces: np.ndarray  # (F, 3) int32
    rgba: Optional[tuple] = None  # its own colour (None: its part's)
    views: str = "all"  # drawn in "all" views, the cutaway only ("cut") or the others ("full")
    closed: bool = True  # a closed surface wound outwards (its back faces may be culled)

    def posed_m(self, xpos: np.ndarray, xmat: np.ndarray) -> np.ndarray:
        """Vertex positions (V, 3) m for body positions ``xpos`` (nbody, 3), ``xmat`` (nbody, 9)."""
        rot = xmat[self.body_ids].reshape(-1, 3, 3)  # (K, 3, 3)
        world = np.matmul(self.vertices_bone_m, rot.transpose(0, 2, 1))  # (K, V, 3)
        world += xpos[self.body_ids][:, None, :]
        world *= self.weights.T[:, :, None]  # in place: a few times einsum's speed
        return world.sum(axis=0)


@dataclass(frozen=True)
class FlexSurface:
    """A MuJoCo flex's surface: vertex ids into ``flexvert_xpos`` and triangles over them."""

    name: str
    part: str
    vert_ids: np.ndarray  # (V,) int into MjData.flexvert_xpos
    faces: np.ndarray  # (F, 3) int32 into vert_ids


def _mj_model(model) -> mujoco.MjModel:
    if isinstance(model, mujoco.MjModel):
        return model
    inner = getattr(model, "mj_model", None)
    if isinstance(inner, mujoco.MjModel):
        return inner
    raise ModelError(f"expected a mujoco.MjModel or an ArticulatorModel, got {type(model).__name__}")


def mj_model_of(model) -> mujoco.MjModel:
    """The ``mujoco.MjModel`` of an MjModel or an ``ArticulatorModel``; ModelError otherwise."""
    return _mj_model(model)


def home_qpos(model) -> np.ndarray:
    """The rest posture (nq,): ``model.home_qpos``, else the keyframe named home, else qpos0."""
    hq = getattr(model, "home_qpos", None)
    m = _mj_model(model)
    if hq is not None:
        return np.asarray(hq, dtype=np.float64).copy()
    key = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, "home")
    if key >= 0:
        return m.key_qpos[key].copy()
    return m.qpos0.copy()


def _name(m: mujoco.MjModel, obj: mujoco.mjtObj, i: int) -> str:
    return mujoco.mj_id2name(m, obj, i) or ""


def _part_of_name(name: str) -> Optional[str]:
    for part, pat in _PART_PATTERNS:
        if pat.search(name):
            return part
    return None


def body_part(m: mujoco.MjModel, body_id: int) -> str:
    """The part a body belongs to: its own name or its nearest named ancestor's."""
    b = body_id
    while True:
        if b == 0:
            return "skull"  # fixed to the world: the head
        part = _part_of_name(_name(m, mujoco.mjtObj.mjOBJ_BODY, b))
        if part is not None:
            return part
        b = int(m.body_parentid[b])


def geom_part(m: mujoco.MjModel, geom_id: int) -> str:
    """The part a geom belongs to (by its name first, then by its body chain)."""
    part = _part_of_name(_name(m, mujoco.mjtObj.mjOBJ_GEOM, geom_id))
    return part if part is not None else body_part(m, int(m.geom_bodyid[geom_id]))


def primitive_mesh(m: mujoco.MjModel, geom_id: int) -> Optional[tuple[np.ndarray, np.ndarray]]:
    """(vertices (V, 3) m in the geom frame, faces (F, 3)) of one geom; None for planes etc."""
    import trimesh

    gtype = int(m.geom_type[geom_id])
    size = m.geom_size[geom_id]
    G = mujoco.mjtGeom
    if gtype == G.mjGEOM_SPHERE:
        tm = trimesh.creation.icosphere(subdivisions=SPHERE_SUBDIVISIONS, radius=size[0])
    elif gtype == G.mjGEOM_ELLIPSOID:
        tm = trimesh.creation.icosphere(subdivisions=ELLIPSOID_SUBDIVISIONS, radius=1.0)
        tm.vertices = tm.vertices * size[None, :3]
    elif gtype == G.mjGEOM_CAPSULE:
        tm = trimesh.creation.capsule(height=2 * size[1], radius=size[0],
                                       count=list(CAPSULE_COUNT))
    elif gtype == G.mjGEOM_CYLINDER:
        tm = trimesh.creation.cylinder(radius=size[0], height=2 * size[1],
                                        sections=CYLINDER_SECTIONS)
    elif gtype == G.mjGEOM_BOX:
        tm = trimesh.creation.box(extents=2 * size[:3])
    elif gtype == G.mjGEOM_MESH:
        mid = int(m.geom_dataid[geom_id])
        va, vn = int(m.mesh_vertadr[mid]), int(m.mesh_vertnum[mid])
        fa, fn = int(m.mesh_faceadr[mid]), int(m.mesh_facenum[mid])
        verts = np.asarray(m.mesh_vert[va:va + vn], dtype=np.float64)
        faces = np.asarray(m.mesh_face[fa:fa + fn], dtype=np.int32)
        return verts.copy(), faces.copy()
    else:
        return None
    return np.asarray(tm.vertices, dtype=np.float64), np.asarray(tm.faces, dtype=np.int32)



def vertex_normals(verts: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals (V, 3) of a triangle mesh."""
    tri = verts[faces]
    fn = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]).T.copy()  # (3, F)
    n = np.empty((3, len(verts)))
    for c in range(3):  # each component's sums over the three corners, contiguous
        n[c] = np.bincount(faces[:, 0], weights=fn[c], minlength=len(verts))
        n[c] += np.bincount(faces[:, 1], weights=fn[c], minlength=len(verts))
        n[c] += np.bincount(faces[:, 2], weights=fn[c], minlength=len(verts))
    n = n.T
    return np.ascontiguousarray(n / np.maximum(np.sqrt(np.einsum("ij,ij->i", n, n)),
                                               1e-20)[:, None])


def facing_cutaway(verts: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """``faces`` (F, 3) of a surface in the midsagittal plane, each wound to face the
    cutaway's camera (-y, right-hand rule): segmentation renders (pyrender's, for the
    legibility measures) draw front faces only."""
    tri = np.asarray(verts)[faces]
    away = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])[:, 1] > 0
    out = np.asarray(faces, dtype=np.int32).copy()
    out[away] = out[away][:, ::-1]
    return out


def closest_point_m(point: np.ndarray, tri: np.ndarray) -> tuple[float, np.ndarray]:
    """(distance m, the nearest point (3,)) from ``point`` (3,) to triangles ``tri``
    (F, 3, 3): each triangle's nearest point (its inside, an edge or a corner)."""
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    n = np.cross(b - a, c - a)
    nn = np.einsum("ij,ij->i", n, n)
    proj = point - (np.einsum("ij,ij->i", point - a, n) / np.maximum(nn, 1e-300))[:, None] * n
    inside = nn > 1e-24  # in each plane (a degenerate triangle: its edges only)
    for p0, p1 in ((a, b), (b, c), (c, a)):
        inside &= np.einsum("ij,ij->i", np.cross(p1 - p0, proj - p0), n) >= 0
    cands = [np.where(inside[:, None], proj, np.inf)]
    for p0, p1 in ((a, b), (b, c), (c, a)):  # the edges, corners included
        e = p1 - p0
        t = np.clip(np.einsum("ij,ij->i", point - p0, e) / np.maximum(
            np.einsum("ij,ij->i", e, e), 1e-300), 0.0, 1.0)
        cands.append(p0 + t[:, None] * e)
    pts = np.concatenate(cands)
    dist = np.linalg.norm(pts - point, axis=1)
    k = int(np.argmin(dist))
    return float(dist[k]), pts[k]


class Bodies:
    """The model's bodies by role (skull, jaw, upper and lower lip, tongue; found by part,
    :func:`body_part`, never by count), and each body's own geometry at the rest posture
    ``d``."""

    def __init__(self, m: mujoco.MjModel, d: mujoco.MjData):
        self.m, self.d = m, d
        parts = [body_part(m, b) for b in range(m.nbody)]
        self.tongue = [b for b in range(1, m.nbody) if parts[b] == "tongue"]
        jaw = [b for b in range(1, m.nbody) if parts[b] == "jaw"]
        lips = sorted((b for b in range(1, m.nbody) if parts[b] == "lips"),
                      key=lambda b: -d.xpos[b][2])  # upper first
        skull = [b for b in range(1, m.nbody) if parts[b] == "skull"
                 and int(m.body_weldid[b]) == 0]
        self.skull = skull[0] if skull else 0
        self.jaw = jaw[0] if jaw else self.skull
        self.upper_lip = lips[0] if lips else self.skull
        self.lower_lip = lips[-1] if len(lips) > 1 else self.jaw
        self._points: dict = {}

    def centre(self, ids) -> np.ndarray:
        """The mean of the rest positions of bodies ``ids`` (3,) m."""
        return np.mean([self.d.xpos[b] for b in ids] or [self.d.xpos[self.skull]], axis=0)

    def points(self, b: int) -> np.ndarray:
        """Vertices (n, 3) m of body ``b``'s geoms at the rest posture (its origin if none:
        bodies may share an origin, which would tie their weights)."""
        if b not in self._points:
            m, d = self.m, self.d
            pts = []
            for g in np.flatnonzero(m.geom_bodyid == b):
                mesh = primitive_mesh(m, int(g))
                if mesh is not None:
                    pts.append(mesh[0] @ d.geom_xmat[g].reshape(3, 3).T + d.geom_xpos[g])
            self._points[b] = np.vstack(pts) if pts else d.xpos[b][None].copy()
        return self._points[b]


def skinned_at_rest(name: str, part: str, body_ids, weights: np.ndarray, verts_m: np.ndarray,
                    faces: np.ndarray, home: mujoco.MjData, **kw) -> SkinnedSurface:
    """A :class:`SkinnedSurface` of vertices ``verts_m`` (V, 3) m given at the rest posture
    ``home`` (its ``xpos``, ``xmat``), skinned to ``body_ids`` with ``weights`` (V, K);
    ``kw``: its colour, views and closedness."""
    body_ids = np.asarray(body_ids, dtype=int)
    rot = home.xmat[body_ids].reshape(-1, 3, 3)
    pos = home.xpos[body_ids]
    local = np.einsum("kji,kvj->kvi", rot, np.asarray(verts_m)[None] - pos[:, None])
    return SkinnedSurface(name, part, body_ids, np.asarray(weights, dtype=np.float64), local,
                          np.asarray(faces, dtype=np.int32), **kw)


def clip_halfspace(verts: np.ndarray, faces: np.ndarray, normal: np.ndarray, origin: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray]:
    """The part of a triangle mesh where (v - origin) . normal >= 0 (triangles crossing the
    plane are cut at it; no cap).  Returns (vertices (V', 3), faces (F', 3))."""
    verts = np.asarray(verts, dtype=np.float64)
    dist = (verts - origin) @ normal
    side = dist[faces] >= 0  # (F, 3)
    keep = faces[side.all(axis=1)]
    new_v = [verts]
    new_f = [keep]
    n = len(verts)
    for tri in faces[side.any(axis=1) & ~side.all(axis=1)]:
        poly = []  # Sutherland-Hodgman on one triangle
        for j in range(3):
            a, b = tri[j], tri[(j + 1) % 3]
            da, db = dist[a], dist[b]
            if da >= 0:
                poly.append(verts[a])
            if (da >= 0) != (db >= 0):
                t = da / (da - db)
                poly.append(verts[a] + t * (verts[b] - verts[a]))
        pts = np.asarray(poly)
        idx = np.arange(n, n + len(pts))
        new_v.append(pts)
        n += len(pts)
        new_f.append(np.array([[idx[0], idx[k], idx[k + 1]] for k in range(1, len(pts) - 1)]))
    out_f = np.vstack([f.reshape(-1, 3) for f in new_f]).astype(np.int32)
    out_v = np.vstack(new_v)
    used = np.unique(out_f)
    remap = np.full(len(out_v), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return out_v[used], remap[out_f].astype(np.int32)

