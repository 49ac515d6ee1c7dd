"""VocalTractLab's own 3-D vocal tract (speaker JD3), derived on this machine and cached.

VocalTractLab is GPL-3.0 and this project MIT: its geometry is never part of the
repository. It is read from the installed ``vocaltractlab_cython`` (``get_surface_vertices``
at the neutral shape "@") by a separate process (``python -m artic_sim.render.vtl_meshes
OUT.npz``: the renderer itself never imports VocalTractLab) and kept in
:func:`cache_dir` (``$ARTIC_SIM_VTL_CACHE``, default ``~/.cache/artic_sim/vtl_meshes``),
keyed by VocalTractLab's version and the speaker file. Without ``vocaltractlab_cython``
:func:`load_surfaces` returns None and prints a one-line note once; the renderer then
draws the model's own shapes.

The cache holds each surface's vertex grid (ribs x points x 3, VocalTractLab cm: x
anterior, y superior, z lateral) and the six coils of the same shape (for the placement
in the model frame, ``artic_sim.render.anatomy``).
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import subprocess
import sys
from pathlib import Path
from typing import Optional

import numpy as np

# name -> VocalTractLab surface index (its SurfaceIndex enum); "one-sided" surfaces cover
# the half z <= 0 and end at the midsagittal plane (the cutaway's cut surfaces), the others
# both halves (the face view)
SURFACES: dict[str, int] = {
    "upper_teeth_half": 0, "lower_teeth_half": 1, "upper_cover_half": 2,
    "lower_cover_half": 3, "upper_lip_half": 4, "lower_lip_half": 5,
    "velum_half": 10, "tongue": 16, "upper_cover": 17, "lower_cover": 18,
    "upper_teeth": 19, "lower_teeth": 20, "upper_lip": 21, "lower_lip": 22,
    "uvula": 27, "epiglottis": 30,
}
NEUTRAL_SHAPE = "@"
_NOTED = []  # the fallback note is printed once per process


def cache_dir() -> Path:
    """Where derived meshes are kept (never inside the repository)."""
    default = Path.home() / ".cache" / "artic_sim" / "vtl_meshes"
    return Path(os.environ.get("ARTIC_SIM_VTL_CACHE", default))


def available() -> bool:
    """Whether ``vocaltractlab_cython`` is installed (found, not imported)."""
    return importlib.util.find_spec("vocaltractlab_cython") is not None


def _cache_key() -> str:
    """VocalTractLab's package version and speaker file, hashed (read without importing)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        v = version("vocaltractlab-cython")
    except PackageNotFoundError:
        v = "unknown"
    spec = importlib.util.find_spec("vocaltractlab_cython")
    speakers = sorted(Path(spec.origin).parent.rglob("*.speaker")) if spec and spec.origin else []
    h = hashlib.sha256(v.encode())
    for p in speakers:
        h.update(p.read_bytes())
    return h.hexdigest()[:16]


def derive(out_path) -> Path:
    """Read the surfaces and coils of the neutral shape from VocalTractLab into
    ``out_path`` (.npz, written atomically). Imports VocalTractLab: run it in its own
    process (:func:`load_surfaces` does)."""
    from artic_sim.corpora import vtl
    from artic_sim.corpora.vtl_multi import shape_coils
    from artic_sim.io.atomic import atomic_file

    lib = vtl._vtl()
    state = np.asarray(lib.get_shape(NEUTRAL_SHAPE, "tract"), dtype=np.float64)
    arrays = {f"surface_{name}": np.asarray(lib.get_surface_vertices(state, idx), np.float64)
              for name, idx in SURFACES.items()}
    arrays["coils_cm"] = shape_coils([NEUTRAL_SHAPE])[0]
    out_path = Path(out_path)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_file(out_path, suffix=".npz") as tmp:
        with open(tmp, "wb") as f:
            np.savez(f, **arrays)
    return out_path


def _note(text: str) -> None:
    if not _NOTED:
        _NOTED.append(text)
        print(f"note: {text}", file=sys.stderr)


def load_surfaces() -> Optional[dict]:
    """{"surfaces": {name: (ribs, points, 3) cm}, "coils_cm": (6, 3)} from the cache,
    derived first (in a child process) when missing; None (with a one-line note) when
    VocalTractLab is not installed or the derivation fails."""
    if not available():
        _note("vocaltractlab_cython is not installed: the video shows the model's own "
              "shapes, not VocalTractLab's anatomy")
        return None
    path = cache_dir() / f"jd3_{_cache_key()}.npz"
    if not path.is_file():
        proc = subprocess.run([sys.executable, "-m", "artic_sim.render.vtl_meshes", str(path)],
                              capture_output=True, text=True)
        if proc.returncode != 0 or not path.is_file():
            last = (proc.stderr.strip().splitlines() or ["no output"])[-1]
            _note(f"could not derive VocalTractLab's meshes ({last}): the video shows the "
                  f"model's own shapes")
            return None
    with np.load(path, allow_pickle=False) as z:
        surfaces = {k[len("surface_"):]: np.asarray(z[k]) for k in z.files
                    if k.startswith("surface_")}
        return {"surfaces": surfaces, "coils_cm": np.asarray(z["coils_cm"])}


def main(argv=None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1:
        print("usage: python -m artic_sim.render.vtl_meshes OUT.npz", file=sys.stderr)
        return 2
    derive(args[0])
    return 0


if __name__ == "__main__":
    sys.exit(main())
