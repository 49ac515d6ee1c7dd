"""Triangle meshes of the articulator's parts, posed from a MuJoCo state (no GL here).

Every visible MjModel geom (groups 0-2 by default, as MuJoCo's viewer shows) becomes a
triangle mesh in its geom frame and is assigned to one *part* by name:

    skull   skull, palate, maxilla, upper teeth, anything fixed to the world
    jaw     jaw / mandible and lower teeth
    lips    upper and lower lip
    tongue  the tongue: its segment geoms are replaced by one smooth tube skinned to the
            segment bodies' frames by linear-blend skinning, so it bends with the segments
    other   anything else

Flex bodies (if the model has any) are taken as they are: their vertices are read from
``MjData.flexvert_xpos``.  All positions are metres in the model frame (x anterior,
z superior, y to the speaker's left).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Optional, Sequence

import mujoco
import numpy as np

from artic_sim.errors import DataError, ModelError

PARTS: tuple[str, ...] = ("skull", "jaw", "lips", "tongue", "other")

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
TUBE_STATIONS, TUBE_RING = 40, 20  # the skinned tongue: 1520 triangles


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
        pos = xpos[self.body_ids]  # (K, 3)
        world = np.einsum("kij,kvj->kvi", rot, self.vertices_bone_m) + pos[:, None, :]
        return np.einsum("vk,kvi->vi", self.weights, world)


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


def interpolating_spline(x: np.ndarray, y: np.ndarray, u: np.ndarray
                         ) -> tuple[np.ndarray, np.ndarray]:
    """Values and first derivatives at ``u`` (within [x[0], x[-1]]) of the interpolating
    spline through (x (n,) increasing, y (n, d)): cubic with not-a-knot ends for n >= 4,
    the parabola for n = 3, the line for n = 2 (``scipy.interpolate.make_interp_spline``
    with k = min(3, n - 1), without SciPy's import)."""
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64).reshape(len(x), -1)
    u = np.asarray(u, dtype=np.float64)
    n = len(x)
    if n < 2 or np.any(np.diff(x) <= 0):
        raise ModelError(f"a spline needs 2+ points at increasing parameters, got {n}")
    if n == 3:  # one parabola through three points (Newton form)
        d1 = (y[1] - y[0]) / (x[1] - x[0])
        d2 = ((y[2] - y[1]) / (x[2] - x[1]) - d1) / (x[2] - x[0])
        t0, t1 = (u - x[0])[:, None], (u - x[1])[:, None]
        return y[0] + d1 * t0 + d2 * t0 * t1, d1 + d2 * (t0 + t1)
    h = np.diff(x)
    slope = np.diff(y, axis=0) / h[:, None]
    m = np.zeros((n, y.shape[1]))  # second derivatives at the knots (0 for a line)
    if n >= 4:
        a = np.zeros((n, n))
        rhs = np.zeros((n, y.shape[1]))
        for i in range(1, n - 1):
            a[i, i - 1:i + 2] = h[i - 1], 2.0 * (h[i - 1] + h[i]), h[i]
            rhs[i] = 6.0 * (slope[i] - slope[i - 1])
        # not-a-knot: the third derivative is continuous at x[1] and at x[n-2]
        a[0, :3] = h[1], -(h[0] + h[1]), h[0]
        a[-1, -3:] = h[-1], -(h[-2] + h[-1]), h[-2]
        m = np.linalg.solve(a, rhs)
    i = np.clip(np.searchsorted(x, u, side="right") - 1, 0, n - 2)
    t = (u - x[i])[:, None]
    hi = h[i][:, None]
    b = slope[i] - hi * (2.0 * m[i] + m[i + 1]) / 6.0
    cubic = (m[i + 1] - m[i]) / (6.0 * hi)
    return (y[i] + t * (b + t * (0.5 * m[i] + t * cubic)),
            b + t * (m[i] + 3.0 * t * cubic))


def _tube_surface(
    centres: np.ndarray,
    radii_lat: np.ndarray,
    radii_up: np.ndarray,
    ends: tuple[float, float],
    n_stations: int = TUBE_STATIONS,
    n_ring: int = TUBE_RING,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A closed tube through ``centres`` (K, 3) with elliptic sections.

    Returns (vertices (V, 3), faces (F, 3), station parameter of each vertex (V,) in units of
    segment index: vertex near centre k has parameter k).  ``ends`` = how far (m) the tube
    extends before the first and after the last centre.
    """
    k = len(centres)
    t0 = centres[1] - centres[0]
    t1 = centres[-1] - centres[-2]
    t0 /= np.linalg.norm(t0)
    t1 /= np.linalg.norm(t1)
    pts = np.vstack([centres[0] - ends[0] * t0, centres, centres[-1] + ends[1] * t1])
    # the parameter runs -1 .. k in "segment index" units at the control points
    d = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    chord = np.concatenate([[0.0], np.cumsum(d)])
    idx_param = np.concatenate([[-1.0], np.arange(k, dtype=float), [float(k)]])
    u = np.linspace(0.0, chord[-1], n_stations)
    c, tangent = interpolating_spline(chord, pts, u)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    lateral = np.array([0.0, 1.0, 0.0])
    lat = lateral[None, :] - (tangent @ lateral)[:, None] * tangent
    lat /= np.linalg.norm(lat, axis=1, keepdims=True)
    up = np.cross(tangent, lat)
    seg = np.interp(u, chord, idx_param)  # station parameter in segment-index units
    r_lat = np.interp(seg, np.arange(k), radii_lat)
    r_up = np.interp(seg, np.arange(k), radii_up)
    # rounded ends: elliptic taper over the extension lengths
    s_from_start = u
    s_to_end = chord[-1] - u
    taper = np.ones_like(u)
    for dist, length in ((s_from_start, ends[0]), (s_to_end, ends[1])):
        inside = dist < length
        x = 1.0 - dist[inside] / max(length, 1e-9)
        taper[inside] = np.minimum(taper[inside], np.sqrt(np.clip(1.0 - x * x, 0.0, 1.0)))
    r_lat = r_lat * taper
    r_up = r_up * taper
    theta = np.linspace(0.0, 2 * np.pi, n_ring, endpoint=False)
    ring = (
        c[:, None, :]
        + r_lat[:, None, None] * np.cos(theta)[None, :, None] * lat[:, None, :]
        + r_up[:, None, None] * np.sin(theta)[None, :, None] * up[:, None, :]
    )  # (S, R, 3)
    inner = slice(1, n_stations - 1)  # first and last stations collapse to poles
    body = ring[inner].reshape(-1, 3)
    n_body_st = n_stations - 2
    verts = np.vstack([body, c[0][None], c[-1][None]])
    pole0, pole1 = len(body), len(body) + 1
    faces = []
    for s in range(n_body_st - 1):
        for r in range(n_ring):
            a = s * n_ring + r
            b = s * n_ring + (r + 1) % n_ring
            a2 = a + n_ring
            b2 = b + n_ring
            faces.append((a, a2, b))
            faces.append((b, a2, b2))
    last = (n_body_st - 1) * n_ring
    for r in range(n_ring):
        faces.append((pole0, r, (r + 1) % n_ring))
        faces.append((pole1, last + (r + 1) % n_ring, last + r))
    faces = np.asarray(faces, dtype=np.int32)
    # orient outward: flip all if the signed volume is negative
    tri = verts[faces]
    vol = np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum()
    if vol < 0:
        faces = faces[:, ::-1].copy()
    vparam = np.concatenate([np.repeat(seg[inner], n_ring), [seg[0], seg[-1]]])
    return verts, faces, vparam


def _skin_weights(vparam: np.ndarray, k: int) -> np.ndarray:
    """(V, k) weights: linear blend between neighbouring segment centres (parameter 0..k-1)."""
    p = np.clip(vparam, 0.0, k - 1.0)
    w = np.zeros((len(p), k))
    lo = np.floor(p).astype(int)
    hi = np.minimum(lo + 1, k - 1)
    f = p - lo
    f = f * f * (3 - 2 * f)  # smoothstep: C1 across the segment centres
    np.add.at(w, (np.arange(len(p)), lo), 1.0 - f)
    np.add.at(w, (np.arange(len(p)), hi), f)
    return w


def _world(xpos: np.ndarray, xmat: np.ndarray, local: np.ndarray) -> np.ndarray:
    return local @ xmat.reshape(3, 3).T + xpos


class ArticulatorMeshes:
    """The triangle meshes of a model's parts, and their posing from ``qpos``.

    Args:
        model: a ``mujoco.MjModel`` or an object with ``.mj_model`` (``ArticulatorModel``).
        groups: geom groups to include (MuJoCo's viewer shows 0, 1, 2 by default).
        skin_tongue: replace the tongue's rigid segment geoms by one skinned tube.
    """

    def __init__(self, model, groups: Sequence[int] = (0, 1, 2), skin_tongue: bool = True,
                 anatomy: str = "shapes"):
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
        self._deform_memo = None  # (qpos bytes, vertices, normals): deformable_with_normals
        self._all_faces = None
        if anatomy in ("vtl", "auto"):
            self._use_vtl_anatomy(required=anatomy == "vtl")
        if not (self.rigid or self.skinned or self.flexes):
            raise ModelError("the model has no visible geoms to render")

    def _use_vtl_anatomy(self, required: bool) -> None:
        """VocalTractLab's surfaces (``artic_sim.render.anatomy``) instead of the model's
        own shapes, where they are to be had (else the shapes stay, or ModelError when
        ``required``)."""
        from artic_sim.render import anatomy

        surfaces = anatomy.load(self.mj_model, self.home_qpos)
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
        verts, faces, vparam = _tube_surface(centres, np.array(r_lat), np.array(r_up), ends)
        weights = _skin_weights(vparam, k)
        body_ids = np.asarray(bodies, dtype=int)
        rot = home.xmat[body_ids].reshape(-1, 3, 3)
        pos = home.xpos[body_ids]
        local = np.einsum("kji,kvj->kvi", rot, verts[None, :, :] - pos[:, None, :])
        return SkinnedSurface(part, part, body_ids, weights, local, faces)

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

    def deformable_with_normals(self, data: mujoco.MjData, qpos: np.ndarray
                                ) -> tuple[list, list]:
        """(vertices, unit vertex normals) (V, 3) of every deforming surface at ``data``
        (the state of ``qpos``), the normals of all surfaces in one pass
        (``artic_sim.render.scene.vertex_normals``). The last state's are kept: renderers
        sharing these meshes (the panels of a frame) pose them once."""
        from artic_sim.render.scene import vertex_normals

        key = np.asarray(qpos, dtype=np.float64).tobytes()
        if self._deform_memo is not None and self._deform_memo[0] == key:
            return self._deform_memo[1], self._deform_memo[2]
        verts = self.deformable_vertices_m(data)
        if self._all_faces is None:
            faces, off = [], 0
            for v, f in zip(verts, self.deformable_faces()):
                faces.append(f + off)
                off += len(v)
            self._all_faces = np.vstack(faces) if faces else np.zeros((0, 3), np.int32)
        normals = []
        if verts:
            n = vertex_normals(np.vstack(verts), self._all_faces)
            normals = np.split(n, np.cumsum([len(v) for v in verts])[:-1])
        self._deform_memo = (key, verts, normals)
        return verts, normals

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
