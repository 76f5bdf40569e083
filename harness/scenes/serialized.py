"""Mitsuba's ``.serialized`` triangle meshes (read only).

The format, as Mitsuba 3's ``serialized`` shape plugin documents and reads it
(``src/shapes/serialized.cpp``): little-endian; per mesh a ``uint16`` identifier
``0x041C`` and a ``uint16`` version (3 or 4), then a zlib stream holding ``uint32``
flags, (version 4) a NUL-terminated name, ``uint64`` vertex and triangle counts, the
positions, vertex normals (flag ``0x0001``), texture coordinates (``0x0002``) and
vertex colours (``0x0008``) in single (``0x1000``) or double (``0x2000``) precision,
and ``uint32`` triangle indices.  The file ends with the meshes' byte offsets
(``uint64``; ``uint32`` in version 3) and their ``uint32`` count, which
``shape_index`` selects from.

Written out with :mod:`struct` and :mod:`zlib` (no maintained Python reader of this
format exists); the decompressed size is bounded by the counts the stream declares,
which are checked against :data:`harness.scenes.limits.MAX_TRIANGLES` before any array
is read, so a small file cannot expand into an arbitrarily large one.
"""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import numpy as np

from harness import SceneError

from . import limits

HEADER = 0x041C
VERSIONS = (3, 4)
HAS_NORMALS, HAS_TEXCOORDS, HAS_COLORS = 0x0001, 0x0002, 0x0008
SINGLE, DOUBLE = 0x1000, 0x2000


def read_serialized(path, shape_index: int = 0, *, key: str | None = None, file: str | None = None):
    """(vertices (V, 3) float64, faces (F, 3) int32, uv (V, 2) float64 or None) of one mesh.

    Vertex normals and colours in the file are skipped here (the loader takes the
    normals from Mitsuba's own plugin, see ``loader._mitsuba_vertex_normals``).

    Raises
    ------
    harness.SceneError
        One line naming the file: a bad header or version, ``shape_index`` out of range,
        a truncated or corrupt stream, counts over the limits.
    """
    path = Path(path)
    where = dict(file=file or str(path), key=key)

    def fail(msg):
        return SceneError(f"serialized mesh {path}: {msg}", **where)

    limits.check_mesh_file(path, key=key, file=file)
    data = path.read_bytes()
    if len(data) < 8:
        raise fail("file too short")
    fmt, version = struct.unpack_from("<HH", data, 0)
    if fmt != HEADER:
        raise fail(f"not a Mitsuba serialized file (identifier {fmt:#06x}, expected {HEADER:#06x})")
    if version not in VERSIONS:
        raise fail(
            f"unsupported version {version}",
        )
    if not isinstance(shape_index, int) or isinstance(shape_index, bool) or shape_index < 0:
        raise fail(f"shape_index must be a non-negative integer, got {shape_index!r}")
    start = 0
    if shape_index:
        (count,) = struct.unpack_from("<I", data, len(data) - 4)
        if shape_index >= count:
            raise fail(f"shape_index {shape_index} out of range (the file holds {count} meshes: 0..{count - 1})")
        width = 8 if version == 4 else 4
        pos = len(data) - 4 - width * (count - shape_index)
        if pos < 4:
            raise fail("corrupt end-of-file dictionary")
        (start,) = struct.unpack_from("<Q" if width == 8 else "<I", data, pos)
        if start + 4 > len(data) or struct.unpack_from("<HH", data, start) != (HEADER, version):
            raise fail(f"corrupt end-of-file dictionary (mesh {shape_index} at byte {start})")
    stream = _Inflated(data, start + 4, fail)
    flags = stream.unpack("<I")
    if version == 4:
        stream.name()
    n_v, n_f = stream.unpack("<Q"), stream.unpack("<Q")
    if n_f > limits.MAX_TRIANGLES or n_v > 3 * limits.MAX_TRIANGLES:
        raise fail(
            f"declares {n_v:,} vertices and {n_f:,} triangles, over the limit of {limits.MAX_TRIANGLES:,} triangles"
        )
    real = np.dtype("<f8" if flags & DOUBLE else "<f4")
    v = stream.array(real, n_v * 3).reshape(n_v, 3)
    if flags & HAS_NORMALS:
        stream.array(real, n_v * 3)
    uv = stream.array(real, n_v * 2).reshape(n_v, 2).astype(np.float64) if flags & HAS_TEXCOORDS else None
    if flags & HAS_COLORS:
        stream.array(real, n_v * 3)
    f = stream.array(np.dtype("<u4"), n_f * 3).reshape(n_f, 3)
    if n_f == 0:
        raise fail("the mesh has no triangles")
    limits.check_mesh_arrays(v, f, path, key=key, file=file)
    return v.astype(np.float64), f.astype(np.int32), uv


class _Inflated:
    """Reads the zlib stream of one mesh on demand (never more than asked for)."""

    def __init__(self, data: bytes, offset: int, fail):
        self.z = zlib.decompressobj()
        self.pending = memoryview(data)[offset:]
        self.buf = b""
        self.fail = fail

    def read(self, n: int) -> bytes:
        while len(self.buf) < n:
            if self.z.unconsumed_tail:
                src = self.z.unconsumed_tail
            elif len(self.pending):
                src, self.pending = bytes(self.pending[: 1 << 20]), self.pending[1 << 20 :]
            else:
                raise self.fail("truncated mesh data")
            try:
                self.buf += self.z.decompress(src, n - len(self.buf))
            except zlib.error as exc:
                raise self.fail(f"corrupt compressed data ({exc})") from None
            if self.z.eof and len(self.buf) < n:
                raise self.fail("truncated mesh data")
        out, self.buf = self.buf[:n], self.buf[n:]
        return out

    def unpack(self, fmt: str) -> int:
        return struct.unpack(fmt, self.read(struct.calcsize(fmt)))[0]

    def name(self) -> str:
        out = bytearray()
        while (c := self.read(1)) != b"\0":
            out += c
            if len(out) > 4096:
                raise self.fail("mesh name longer than 4096 bytes (corrupt file?)")
        return out.decode("utf-8", "replace")

    def array(self, dtype: np.dtype, n: int) -> np.ndarray:
        return np.frombuffer(self.read(int(n) * dtype.itemsize), dtype=dtype)
