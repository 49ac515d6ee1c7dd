"""Atomic outputs: write to a temporary name beside the destination, then ``os.replace``.

A crash, an exception or Ctrl-C inside the ``with`` block removes the temporary and
leaves the destination as it was, so no reader ever sees a half-written file or folder.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from artic_sim.errors import OutputError, PathLike

FILE_MODE = 0o644  # mkstemp makes 0600 files; outputs are meant to be shared


def _folder_of(path: Path) -> Path:
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise OutputError("output folder does not exist", folder)
    return folder


class CloseOrAbort:
    """Context-manager half of a writer with ``close()`` (finish: the output is complete) and
    ``abort()`` (discard what was written): ``with`` closes when the block succeeds and aborts
    when it raises, so a failure never leaves a half-written file."""

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc_type is None:
            self.close()
        else:
            self.abort()


@contextmanager
def atomic_file(path: PathLike, suffix: str = ".tmp", prefix_mark: str = ".") -> Iterator[Path]:
    """Yield a temporary path in the destination's folder; on success it becomes ``path``.

    The temporary is named ``.NAME<prefix_mark>XXXX<suffix>``: callers that sweep stale
    temporaries (e.g. a resumable corpus maker) pass their own mark to find them.
    """
    final = Path(path)
    folder = _folder_of(final)
    fd, tmp_name = tempfile.mkstemp(prefix=f".{final.name}{prefix_mark}", suffix=suffix, dir=folder)
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        yield tmp
        os.chmod(tmp, FILE_MODE)
        os.replace(tmp, final)
    finally:
        if tmp.exists():
            tmp.unlink()


@contextmanager
def atomic_dir(path: PathLike) -> Iterator[Path]:
    """Yield a fresh temporary folder beside ``path``; on success it replaces ``path``
    (an existing folder there is removed first; deciding whether that is allowed, e.g.
    ``--force``, is the caller's job)."""
    final = Path(path)
    parent = _folder_of(final)
    tmp = Path(tempfile.mkdtemp(prefix=f".{final.name}.", dir=parent))
    try:
        yield tmp
        os.chmod(tmp, 0o755)
        if final.is_dir() and not final.is_symlink():
            shutil.rmtree(final)
        elif final.exists():
            final.unlink()
        os.replace(tmp, final)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp)


def write_bytes(path: PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically."""
    with atomic_file(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def write_text(path: PathLike, text: str) -> Path:
    """Write UTF-8 ``text`` to ``path`` atomically."""
    with atomic_file(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)


def write_json(path: PathLike, obj: Any, indent: int = 2) -> Path:
    """Write ``obj`` as JSON (with a final newline) to ``path`` atomically."""
    return write_text(path, json.dumps(obj, indent=indent) + "\n")


def save_npy(path: PathLike, array: np.ndarray) -> Path:
    """Save one array as ``.npy`` to ``path`` atomically (the name is kept as given)."""
    with atomic_file(path, suffix=".tmp.npy") as tmp:
        with open(tmp, "wb") as fh:
            np.save(fh, np.asarray(array))
    return Path(path)


def save_npz(path: PathLike, **arrays: np.ndarray) -> Path:
    """Save named arrays as an uncompressed ``.npz`` to ``path`` atomically."""
    with atomic_file(path, suffix=".tmp.npz") as tmp:
        with open(tmp, "wb") as fh:
            np.savez(fh, **arrays)
    return Path(path)


def check_output(path: PathLike, force: bool) -> Path:
    """Refuse an output that exists (unless ``force``) or whose folder does not exist,
    before any work is done; returns ``path`` as a Path."""
    out = Path(path)
    if out.exists() and not force:
        raise OutputError("already exists (use --force to replace it)", out)
    _folder_of(out)
    return out
