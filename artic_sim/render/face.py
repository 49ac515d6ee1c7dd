"""The lower face's skin around the mouth (lips, chin, cheeks), driven by the lip and jaw
bodies, for the face views.

The skin is a ring-shaped grid seen from the front (``artic_sim.render.anatomy`` adds it
to VocalTractLab's surfaces): its inner edge follows the outer outline of the lips at the
rest posture, its outer edge an ellipse of :data:`FACE_RADII_M` around the mouth's
centre, set back along a rounded face (:data:`FACE_CURVE`). Linear-blend skinning on four
bones: the inner edge moves with the upper lip above the mouth's corners and the lower lip
below them, the outer edge with the skull above and the jaw below, blended smoothly by
ring and by angle, so the skin opens, closes, rounds and spreads with the lips and
drops with the jaw.
"""

from __future__ import annotations

import numpy as np

N_ANGLES, N_RINGS = 48, 7
FACE_RADII_M = (0.036, 0.032)  # lateral, vertical half-extents of the skin
FACE_CURVE = 0.45  # how far the face curves back: x drops by this times y^2 / lateral radius
SKIN_RGBA = (0.86, 0.66, 0.57, 1.0)
INNER_MARGIN_M = -0.002  # the inner edge sits this far outside the lips' outline (inside)
INNER_SETBACK_M = 0.004  # and this far behind the lips: tucked under them, no gap shows


def _smooth(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3 - 2 * x)


def lip_outline(lips_m: np.ndarray, centre: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """(A, 3) the lips' outer outline seen from the front: per angle (0 = the speaker's
    left, pi / 2 = up), the lip vertex furthest from ``centre`` in the (y, z) plane within
    the angle's sector, moved out by :data:`INNER_MARGIN_M` and back by
    :data:`INNER_SETBACK_M`."""
    rel = lips_m[:, [1, 2]] - centre[[1, 2]]
    phi = np.arctan2(rel[:, 1], rel[:, 0])
    rad = np.linalg.norm(rel, axis=1)
    half = np.pi / len(angles)
    out = np.empty((len(angles), 3))
    for k, a in enumerate(angles):
        sector = np.abs(np.angle(np.exp(1j * (phi - a)))) <= 2 * half
        i = np.flatnonzero(sector)[np.argmax(rad[sector])] if sector.any() else np.argmax(rad)
        r = rad[i] + INNER_MARGIN_M
        out[k] = [lips_m[i, 0] - INNER_SETBACK_M, centre[1] + r * np.cos(a),
                  centre[2] + r * np.sin(a)]
    return out


def face_grid(lips_m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(vertices (N_RINGS * N_ANGLES, 3), ring fraction (V,) 0 inner .. 1 outer, angle (V,))
    of the skin around lips ``lips_m`` (V_lips, 3) at rest."""
    centre = 0.5 * (lips_m.min(axis=0) + lips_m.max(axis=0))
    centre[1] = 0.0
    front_x = lips_m[:, 0].max()
    angles = np.linspace(0.0, 2 * np.pi, N_ANGLES, endpoint=False)
    inner = lip_outline(lips_m, centre, angles)
    ry, rz = FACE_RADII_M
    outer = np.stack([np.zeros_like(angles), ry * np.cos(angles), rz * np.sin(angles)], 1)
    outer[:, [1, 2]] += centre[[1, 2]]
    outer[:, 0] = front_x - FACE_CURVE * outer[:, 1] ** 2 / ry
    f = np.linspace(0.0, 1.0, N_RINGS)
    verts = (1 - f)[:, None, None] * inner[None] + f[:, None, None] * outer[None]
    # the face between rounds forward a little (cheeks), never behind the straight blend
    verts[:, :, 0] += 0.004 * np.sin(np.pi * f)[:, None]
    ring = np.repeat(f, N_ANGLES)
    return verts.reshape(-1, 3), ring, np.tile(angles, N_RINGS)


def ring_faces() -> np.ndarray:
    """Triangles of the grid: rings x angles, closed around the angle."""
    r, a = np.meshgrid(np.arange(N_RINGS - 1), np.arange(N_ANGLES), indexing="ij")
    p = r * N_ANGLES + a
    q = r * N_ANGLES + (a + 1) % N_ANGLES
    return np.concatenate([np.stack([p, p + N_ANGLES, q], -1).reshape(-1, 3),
                           np.stack([q, p + N_ANGLES, q + N_ANGLES], -1).reshape(-1, 3)]
                          ).astype(np.int32)


def face_weights(ring: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """(V, 4) weights on (upper lip, lower lip, skull, jaw)."""
    up = _smooth(0.5 + 0.5 * np.sin(angle) / 0.35)  # 1 above the corners, 0 below
    lip = 1.0 - _smooth(ring / 0.8)
    return np.stack([lip * up, lip * (1 - up), (1 - lip) * up, (1 - lip) * (1 - up)], 1)
