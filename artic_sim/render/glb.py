"""The glTF 2.0 binary container: a binary chunk with its accessors and buffer views
(:class:`Buffer`), and the .glb file's bytes (:func:`glb_bytes`, :func:`read_glb`)."""

from __future__ import annotations

import json
import struct
from typing import Optional

import numpy as np

from artic_sim.errors import DataError

FLOAT, USHORT, UINT = 5126, 5123, 5125  # accessor component types
ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER = 34962, 34963  # buffer view targets
_GLB_MAGIC, _JSON_CHUNK, _BIN_CHUNK = 0x46546C67, 0x4E4F534A, 0x004E4942
_TYPES = {1: "SCALAR", 3: "VEC3", 4: "VEC4", 16: "MAT4"}


class Buffer:
    """The binary chunk and the accessors / buffer views that index it."""

    def __init__(self):
        self.data = bytearray()
        self.views: list = []
        self.accessors: list = []

    def add(self, array: np.ndarray, component: int, target: Optional[int] = None,
            minmax: bool = False) -> int:
        """Append ``array`` (count,) or (count, n) as one accessor; returns its index."""
        dtype = {FLOAT: "<f4", USHORT: "<u2", UINT: "<u4"}[component]
        a = np.ascontiguousarray(array, dtype=dtype)
        count = a.shape[0]
        width = 1 if a.ndim == 1 else int(np.prod(a.shape[1:]))
        while len(self.data) % 4:
            self.data.append(0)
        view = {"buffer": 0, "byteOffset": len(self.data), "byteLength": a.nbytes}
        if target is not None:
            view["target"] = target
        self.data.extend(a.tobytes())
        self.views.append(view)
        acc = {"bufferView": len(self.views) - 1, "componentType": component, "count": count,
               "type": _TYPES[width]}
        if minmax:
            flat = a.reshape(count, width).astype(np.float64)
            acc["min"] = [float(v) for v in flat.min(axis=0)]
            acc["max"] = [float(v) for v in flat.max(axis=0)]
        self.accessors.append(acc)
        return len(self.accessors) - 1


def glb_bytes(doc: dict, binary: bytes) -> bytes:
    """A binary glTF (.glb): the 12-byte header, the JSON chunk (space-padded), the BIN chunk."""
    js = json.dumps(doc, separators=(",", ":")).encode("utf-8")
    js += b" " * (-len(js) % 4)
    binary = binary + b"\0" * (-len(binary) % 4)
    total = 12 + 8 + len(js) + 8 + len(binary)
    return (struct.pack("<III", _GLB_MAGIC, 2, total)
            + struct.pack("<II", len(js), _JSON_CHUNK) + js
            + struct.pack("<II", len(binary), _BIN_CHUNK) + binary)


def read_glb(data: bytes) -> tuple[dict, bytes]:
    """(JSON, BIN chunk) of a .glb's bytes; DataError if it is not a glTF 2.0 binary."""
    if len(data) < 20:
        raise DataError("not a glTF binary (too short)")
    magic, version, total = struct.unpack_from("<III", data, 0)
    if magic != _GLB_MAGIC or version != 2 or total != len(data):
        raise DataError("not a glTF 2.0 binary (bad header)")
    n_js, kind = struct.unpack_from("<II", data, 12)
    if kind != _JSON_CHUNK:
        raise DataError("not a glTF 2.0 binary (no JSON chunk)")
    doc = json.loads(data[20:20 + n_js].decode("utf-8"))
    binary = b""
    if 20 + n_js + 8 <= len(data):
        n_bin, kind = struct.unpack_from("<II", data, 20 + n_js)
        if kind == _BIN_CHUNK:
            binary = data[28 + n_js:28 + n_js + n_bin]
    return doc, binary
