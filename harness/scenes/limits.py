"""Checks on the files a scene names (meshes, textures, XML) before and after reading them.

A scene file is small; the files it points to need not be.  These checks keep one bad
file from hanging the loader or exhausting memory, and turn every problem into one
:class:`harness.SceneError` line naming the file:

* :func:`check_regular_file`: the path is a regular file (not a folder, not a device
  such as ``/dev/zero`` that never ends, not a FIFO that blocks ``open``, not a symlink
  loop) of at most a given size;
* :func:`count_triangles_upper_bound`: a cheap count from the file's text (PLY header,
  OBJ face lines) so an oversized mesh is refused before the mesh library parses it;
* :func:`check_mesh_arrays`: after parsing, the triangle count, finite vertices and
  indices inside the vertex array;
* texture files get :func:`check_regular_file` with :data:`MAX_TEXTURE_BYTES`; the
  loader's ``load_texture`` then checks the texel count from the header and decodes
  the whole image (a truncated PNG fails there, not in a render);
* :func:`parse_xml`: XML with DTDs, entity expansion and external entities refused
  (defusedxml), for scene formats written in XML (Mitsuba's).

Limits (documented in docs/RELIABILITY.md):

================================  =================
mesh file size                    :data:`MAX_MESH_BYTES` (1 GiB)
triangles per mesh                :data:`MAX_TRIANGLES` (8,000,000)
texture file size                 :data:`MAX_TEXTURE_BYTES` (1 GiB)
texture texels (width x height)   ``loader.MAX_TEXELS`` (8192 x 4096)
XML scene file size               :data:`MAX_XML_BYTES` (16 MiB)
flattened instances (triangles)   :data:`MAX_FLATTENED_TRIANGLES` (8,000,000)
================================  =================

8 M triangles keep one mesh's tracer arrays (float32 vertices, int32 faces, Embree's BVH
at roughly 100 bytes a triangle) under about 1.5 GB.

Mitsuba XML ``instance`` shapes are flattened at load (each instance gets its own copy
of its ``shapegroup``'s triangles, moved by the instance's ``to_world``).
:func:`check_flattened` refuses a scene whose instances would add more than
:data:`MAX_FLATTENED_TRIANGLES` triangles (estimated at
:data:`FLATTENED_BYTES_PER_TRIANGLE` bytes each, about 1.5 GB: the budget of one
mesh of :data:`MAX_TRIANGLES`) before any mesh is built.
"""

from __future__ import annotations

import codecs
import os
import re
import stat
from pathlib import Path

import numpy as np

from harness import SceneError

GiB = 1 << 30
MiB = 1 << 20
MAX_MESH_BYTES = 1 * GiB
MAX_TRIANGLES = 8_000_000
MAX_TEXTURE_BYTES = 1 * GiB
MAX_XML_BYTES = 16 * MiB
MAX_FLATTENED_TRIANGLES = 8_000_000
#: bytes a flattened triangle costs the tracer: 3 unshared float32 positions (36) and
#: uv (24), one int32 face (12), tracer per-triangle arrays (about 20) and Embree's BVH
#: (about 100)
FLATTENED_BYTES_PER_TRIANGLE = 192


def _size(n: int) -> str:
    if n % GiB == 0:
        return f"{n // GiB} GiB"
    if n % MiB == 0:
        return f"{n // MiB} MiB"
    return f"{n:,} bytes"


def check_regular_file(path, what: str, max_bytes: int, *, key: str | None = None, file: str | None = None) -> int:
    """Refuse anything but a regular file of at most ``max_bytes``; return its size.

    Parameters
    ----------
    path : str or Path
        The file to check (symlinks are followed; a loop is refused).
    what : str
        Its kind for messages ("mesh", "texture").
    max_bytes : int
        Largest accepted size.
    key, file : str, optional
        Scene key path and scene file the error should name (default: the path itself).

    Raises
    ------
    harness.SceneError
        Missing, a folder, a device/FIFO/socket, a symlink loop, unreadable, too large.
    """
    p = str(path)

    def err(msg):
        return SceneError(f"{what} {p}: {msg}" if file else msg, file=file or p, key=key)

    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise SceneError(
            f"{what} file not found: {p}" if file else f"{what} file not found", file=file or p, key=key
        ) from None
    except OSError as exc:  # ELOOP for a symlink loop, EACCES, ENAMETOOLONG
        raise err(f"cannot read {what}: {exc.strerror}") from None
    except ValueError:  # a NUL byte in the path
        raise err(f"invalid {what} path") from None
    if stat.S_ISDIR(st.st_mode):
        raise err(f"{what} path is a folder")
    if not stat.S_ISREG(st.st_mode):
        raise err(f"{what} path is not a regular file (a device, FIFO or socket)")
    if st.st_size > max_bytes:
        raise err(f"{what} file is {st.st_size:,} bytes, over the limit of {_size(max_bytes)}")
    if not os.access(path, os.R_OK):
        raise err(f"cannot read {what}: permission denied")
    return st.st_size


_PLY_FACES = re.compile(rb"^element\s+face\s+(\d+)\s*$", re.M)


def count_triangles_upper_bound(path) -> int | None:
    """Triangles a mesh file declares, read cheaply (no mesh is built).

    PLY: the ``element face N`` header line (faces of k vertices become k - 2
    triangles, so this is exact for triangle meshes and a lower bound otherwise).
    OBJ: the number of ``f`` lines (same caveat).  The post-parse
    :func:`check_mesh_arrays` is exact; this refuses the gross cases before parsing.
    Returns None for other formats.
    """
    suffix = Path(path).suffix.lower()
    with open(path, "rb") as fh:
        if suffix == ".ply":
            head = fh.read(64 * 1024)
            end = head.find(b"end_header")
            m = _PLY_FACES.search(head if end < 0 else head[:end])
            return int(m.group(1)) if m else 0
        if suffix == ".obj":
            n, prev = 0, b"\n"  # a face on the first line counts like one after a newline
            for chunk in iter(lambda: fh.read(16 * MiB), b""):
                buf = prev + chunk  # the 2 bytes kept catch a match across chunks once
                n += buf.count(b"\nf ") + buf.count(b"\nf\t")
                prev = buf[-2:]
            return n
    return None


def check_flattened(triangles: int, instances: int, *, file: str | None = None) -> None:
    """Refuse instancing whose flattened copies would exceed :data:`MAX_FLATTENED_TRIANGLES`."""
    if triangles > MAX_FLATTENED_TRIANGLES:
        raise SceneError(
            f"flattening {instances} instances would make {triangles:,} triangles "
            f"(about {triangles * FLATTENED_BYTES_PER_TRIANGLE / GiB:.1f} GiB)",
            file=file,
            allowed=f"at most {MAX_FLATTENED_TRIANGLES:,} triangles of instances",
        )


def check_mesh_file(path, *, key: str | None = None, file: str | None = None) -> None:
    """File checks and the cheap triangle count for a mesh, before parsing it."""
    where = dict(file=file or str(path), key=key)
    size = check_regular_file(path, "mesh", MAX_MESH_BYTES, key=key, file=file)
    if size == 0:
        raise SceneError(f"mesh {path}: mesh file is empty", **where)
    if Path(path).suffix.lower() == ".obj":
        # OBJ is text; trimesh would guess a binary file's encoding (needing optional
        # packages) and then find no triangles
        with open(path, "rb") as fh:
            head = fh.read(64 * 1024)
        try:
            codecs.getincrementaldecoder("utf-8")().decode(head, final=False)
            text = b"\0" not in head
        except UnicodeDecodeError:
            text = False
        if not text:
            raise SceneError(f"mesh {path}: not a text OBJ file (binary bytes in its first 64 KiB)", **where)
    n = count_triangles_upper_bound(path)
    if n is not None and n > MAX_TRIANGLES:
        raise SceneError(f"mesh {path} declares {n:,} faces, over the limit of {MAX_TRIANGLES:,} triangles", **where)


def check_mesh_arrays(vertices, faces, path, *, key: str | None = None, file: str | None = None) -> None:
    """Triangle count, finite vertex coordinates and in-range indices of a parsed mesh.

    Raises
    ------
    harness.SceneError
        Naming the mesh file, the first offending vertex or face, and the limit.
    """
    where = dict(file=file or str(path), key=key)
    v = np.asarray(vertices)
    f = np.asarray(faces)
    if f.ndim != 2 or f.shape[1] != 3 or v.ndim != 2 or v.shape[1] != 3:
        raise SceneError(
            f"mesh {path}: expected triangles and 3D vertices, got faces of shape "
            f"{f.shape} and vertices of shape {v.shape}",
            **where,
        )
    if len(f) > MAX_TRIANGLES:
        raise SceneError(f"mesh {path} has {len(f):,} triangles, over the limit of {MAX_TRIANGLES:,}", **where)
    bad = ~np.isfinite(v).all(axis=1)
    if bad.any():
        i = int(np.argmax(bad))
        raise SceneError(
            f"mesh {path}: vertex {i} is not finite ({v[i].tolist()}); "
            f"{int(bad.sum())} of {len(v)} vertices have NaN or Inf coordinates",
            **where,
        )
    if len(f):
        out = (f < 0) | (f >= len(v))
        if out.any():
            i = int(np.argmax(out.any(axis=1)))
            raise SceneError(
                f"mesh {path}: face {i} has vertex index out of range "
                f"({f[i].tolist()}; the mesh has {len(v)} vertices)",
                **where,
            )


def parse_xml(path, *, file: str | None = None):
    """Parse an XML scene file with DTDs and entities refused: an ``ElementTree`` root.

    Entity expansion (the "billion laughs"), external entities (reading local files or
    URLs) and DTDs are refused by defusedxml; the file is size-checked first.

    Raises
    ------
    harness.SceneError
        ``file:line`` and what was refused, or the XML syntax error.
    """
    from xml.etree.ElementTree import ParseError

    import defusedxml
    import defusedxml.ElementTree as DET

    src = file or str(path)
    check_regular_file(path, "XML scene", MAX_XML_BYTES, file=file)
    data = Path(path).read_bytes()
    try:
        return DET.fromstring(data, forbid_dtd=True, forbid_entities=True, forbid_external=True)
    except defusedxml.DTDForbidden:
        raise SceneError("XML DTDs (<!DOCTYPE ...>) are not allowed in scene files", file=src) from None
    except defusedxml.EntitiesForbidden as exc:
        raise SceneError(f"XML entity declarations are not allowed in scene files ({exc.name!r})", file=src) from None
    except defusedxml.ExternalReferenceForbidden:
        raise SceneError("XML external references are not allowed in scene files", file=src) from None
    except ParseError as exc:
        line = exc.position[0] if getattr(exc, "position", None) else None
        raise SceneError(
            f"invalid XML: {exc.msg if hasattr(exc, 'msg') else exc}", file=f"{src}:{line}" if line else src
        ) from None
