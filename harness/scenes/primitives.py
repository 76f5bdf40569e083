"""Triangle meshes of the analytic shapes (``rectangle``, ``cube``, ``disk``, ``sphere``,
``cylinder``) in their object space, as the scene loader and the Mitsuba XML import
(which counts a flattened scene's triangles before building it) both build them."""

from __future__ import annotations

import numpy as np

#: tessellation of ``disk`` (segments) and ``sphere`` (latitude bands; twice as many
#: longitude segments): see :func:`disk_mesh` and :func:`sphere_mesh` for the error
DISK_SEGMENTS = 128
SPHERE_BANDS = 48
#: tessellation of ``cylinder`` (quads around the axis; see :func:`cylinder_mesh`)
CYLINDER_SEGMENTS = 96


def rectangle_mesh():
    """Mitsuba's ``rectangle``: [-1,1]^2 at z=0, normal +z, uv = (p + 1) / 2."""
    v = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], dtype=np.float64)
    f = np.array([[0, 1, 2], [0, 2, 3]], dtype=np.int32)
    uv = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=np.float64)
    return v, f, uv


def cube_mesh():
    """[-1,1]^3 with outward normals: 6 faces x 4 vertices (own uv per face), 12 triangles."""
    verts, faces, uvs = [], [], []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            # (a, b) span the face so that cross(a, b) = sign * e_axis (outward)
            a = np.zeros(3)
            b = np.zeros(3)
            a[(axis + 1) % 3] = 1.0
            b[(axis + 2) % 3] = sign
            c = np.zeros(3)
            c[axis] = sign
            base = len(verts)
            for s, t in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                verts.append(c + s * a + t * b)
                uvs.append(((s + 1) / 2, (t + 1) / 2))
            faces += [[base, base + 1, base + 2], [base, base + 2, base + 3]]
    return np.array(verts), np.array(faces, dtype=np.int32), np.array(uvs)


def disk_mesh(segments: int = DISK_SEGMENTS):
    """Mitsuba's ``disk`` (unit disk at z=0, normal +z) as a fan of ``segments`` triangles.

    The vertices lie on the unit circle, so the polygon's area is
    ``(segments / 2) sin(2 pi / segments)``: 0.04 % below pi at 128 segments (as
    emitter, the disk's power is lower by that much).  uv is Mitsuba's polar
    ``(r, phi / 2 pi)``, each triangle with its own center vertex (at its mid angle).
    """
    phi = 2 * np.pi * np.arange(segments + 1) / segments
    rim = np.stack([np.cos(phi), np.sin(phi), np.zeros_like(phi)], axis=1)
    mid = (phi[:-1] + phi[1:]) / 2
    v = np.concatenate([rim, np.zeros((segments, 3))])
    uv = np.concatenate(
        [
            np.stack([np.ones_like(phi), phi / (2 * np.pi)], axis=1),
            np.stack([np.zeros_like(mid), mid / (2 * np.pi)], axis=1),
        ]
    )
    i = np.arange(segments)
    f = np.stack([segments + 1 + i, i, i + 1], axis=1).astype(np.int32)
    return v, f, uv


def sphere_mesh(bands: int = SPHERE_BANDS):
    """Mitsuba's ``sphere`` (unit sphere at the origin, outward normals) as a uv sphere.

    ``bands`` latitude bands x ``2 bands`` longitude segments, vertices on the sphere
    (flat-shaded: the shading normal is each face's normal, unlike Mitsuba's analytic
    sphere).  At 48 bands the surface area is 0.09 % below 4 pi, and a facet's normal
    deviates by up to 2.7 degrees from the sphere's normal at its corners.
    uv = ``(phi / 2 pi, theta / pi)`` as Mitsuba's sphere.
    """
    th = np.pi * np.arange(bands + 1) / bands
    ph = 2 * np.pi * np.arange(2 * bands + 1) / (2 * bands)
    T, P = np.meshgrid(th, ph, indexing="ij")
    v = np.stack([np.sin(T) * np.cos(P), np.sin(T) * np.sin(P), np.cos(T)], axis=-1).reshape(-1, 3)
    uv = np.stack([P / (2 * np.pi), T / np.pi], axis=-1).reshape(-1, 2)
    cols = 2 * bands + 1
    faces = []
    for a in range(bands):
        for b in range(2 * bands):
            p, q, r, s = a * cols + b, a * cols + b + 1, (a + 1) * cols + b, (a + 1) * cols + b + 1
            if a > 0:
                faces.append([p, r, q])  # counter-clockwise seen from outside
            if a < bands - 1:
                faces.append([q, r, s])
    return v, np.asarray(faces, np.int32), uv


def cylinder_mesh(segments: int = CYLINDER_SEGMENTS):
    """Mitsuba's ``cylinder`` (radius 1 about the z axis from z = 0 to 1, open ends,
    outward normals) as ``segments`` flat quads.

    The vertices lie on the circle, so the area is ``segments sin(pi / segments) / pi``
    of Mitsuba's (0.018 % less at 96 segments) and the flat facets' normals deviate up to
    ``pi / segments`` (1.9 degrees) from the analytic one.  uv is Mitsuba's
    ``(phi / 2 pi, z)``.
    """
    phi = 2 * np.pi * np.arange(segments + 1) / segments
    ring = np.stack([np.cos(phi), np.sin(phi)], axis=1)
    v = np.concatenate([np.c_[ring, np.zeros(segments + 1)], np.c_[ring, np.ones(segments + 1)]])
    uv = np.concatenate(
        [np.c_[phi / (2 * np.pi), np.zeros(segments + 1)], np.c_[phi / (2 * np.pi), np.ones(segments + 1)]]
    )
    j = np.arange(segments)
    a, b, c, d = j, j + 1, segments + 2 + j, segments + 1 + j
    f = np.concatenate([np.stack([a, b, c], axis=1), np.stack([a, c, d], axis=1)]).astype(np.int32)
    return v, f, uv
