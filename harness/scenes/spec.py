"""Scene records shared by both renderers.

A :class:`Scene` is fully resolved: world-space triangle meshes, materials,
emitters, camera and integrator settings.  Both renderers read exactly these arrays
(the Mitsuba adapter builds Mitsuba meshes from them), so geometry is identical by
construction.

Conventions shared by both renderers
------------------------------------
- Triangle meshes are in world space; the shading normal is the face normal from
  the winding, ``normalize(cross(v1 - v0, v2 - v0))``; there are no vertex normals.
- Diffuse BSDFs are two-sided (the normal is flipped toward the incoming ray).
- Area emitters are one-sided: they emit constant radiance on the side the face
  normal points to, and nothing on the back.
- Pixels use a box filter: pixel ``(x, y)`` integrates film coordinates
  ``[x, x+1) x [y, y+1)``, with ``y`` down from the top row.
"""
from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Diffuse:
    """Lambertian reflectance with a constant RGB albedo in [0, 1]."""

    albedo: tuple[float, float, float]
    type: str = field(default="diffuse", init=False)

    def to_dict(self) -> dict:
        return {"type": "diffuse", "albedo": list(self.albedo)}


@dataclass(frozen=True)
class Checkerboard:
    """Lambertian reflectance from Mitsuba 3's ``checkerboard`` texture.

    With ``(s, t) = (u * uv_scale[0], v * uv_scale[1])`` (Mitsuba's ``to_uv`` scale),
    the albedo is ``color0`` where ``frac(s) > 0.5`` and ``frac(t) > 0.5`` agree and
    ``color1`` where they differ (Mitsuba ``src/textures/checkerboard.cpp``).
    """

    color0: tuple[float, float, float]
    color1: tuple[float, float, float]
    uv_scale: tuple[float, float] = (1.0, 1.0)
    type: str = field(default="checkerboard", init=False)

    def to_dict(self) -> dict:
        return {"type": "checkerboard", "color0": list(self.color0),
                "color1": list(self.color1), "uv_scale": list(self.uv_scale)}

    def eval(self, uv: np.ndarray) -> np.ndarray:
        """Albedo (N, 3) float32 at texture coordinates ``uv`` (N, 2)."""
        st = np.asarray(uv, dtype=np.float32) * np.asarray(self.uv_scale, dtype=np.float32)
        mask = (st - np.floor(st)) > np.float32(0.5)
        same = mask[:, 0] == mask[:, 1]
        return np.where(same[:, None], np.asarray(self.color0, np.float32),
                        np.asarray(self.color1, np.float32)).astype(np.float32)


Material = Diffuse | Checkerboard


@dataclass
class Shape:
    """One world-space triangle mesh.

    Attributes
    ----------
    name : str
    vertices : float32 (V, 3)
    faces : int32 (F, 3)
        Counter-clockwise seen from the side the face normal points to.
    uv : float32 (V, 2) or None
    material : Diffuse or Checkerboard
    emitter : float32 (3,) RGB radiance, or None
    """

    name: str
    vertices: np.ndarray
    faces: np.ndarray
    uv: np.ndarray | None
    material: Material
    emitter: np.ndarray | None = None

    @property
    def face_normals(self) -> np.ndarray:
        v = self.vertices.astype(np.float64)
        f = self.faces
        n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
        return (n / np.linalg.norm(n, axis=1, keepdims=True)).astype(np.float32)

    @property
    def area(self) -> float:
        v = self.vertices.astype(np.float64)
        f = self.faces
        n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
        return float(0.5 * np.linalg.norm(n, axis=1).sum())

    def to_dict(self, arrays: bool = True) -> dict:
        d = {"name": self.name, "material": self.material.to_dict(),
             "emitter": None if self.emitter is None else [float(x) for x in self.emitter],
             "num_vertices": int(len(self.vertices)), "num_faces": int(len(self.faces))}
        if arrays:
            d["vertices"] = self.vertices.tolist()
            d["faces"] = self.faces.tolist()
            d["uv"] = None if self.uv is None else self.uv.tolist()
        return d


@dataclass(frozen=True)
class Camera:
    """Perspective pinhole camera with Mitsuba 3 ``perspective`` conventions.

    ``fov`` (degrees) is measured along ``fov_axis``: ``'x'``, ``'y'``, or Mitsuba's
    ``'smaller'`` / ``'larger'`` (the shorter / longer image side).  The image's left
    edge looks toward ``cross(up, target - origin)`` (no mirroring).
    """

    origin: tuple[float, float, float]
    target: tuple[float, float, float]
    up: tuple[float, float, float]
    fov: float
    fov_axis: str
    width: int
    height: int

    def x_fov(self) -> float:
        """Horizontal field of view in degrees (Mitsuba's ``m_x_fov``)."""
        aspect = self.width / self.height
        axis = self.fov_axis
        if axis == "smaller":
            axis = "y" if aspect > 1 else "x"
        elif axis == "larger":
            axis = "y" if aspect < 1 else "x"
        if axis == "x":
            return float(self.fov)
        return float(np.degrees(2 * np.arctan(np.tan(np.radians(self.fov) / 2) * aspect)))

    def frame(self) -> np.ndarray:
        """3x3 float64 matrix with columns (left, up, forward) of Mitsuba's look_at."""
        o, t, u = (np.asarray(a, dtype=np.float64) for a in (self.origin, self.target, self.up))
        fwd = t - o
        fwd /= np.linalg.norm(fwd)
        left = np.cross(u, fwd)
        left /= np.linalg.norm(left)
        new_up = np.cross(fwd, left)
        return np.stack([left, new_up, fwd], axis=1)

    def to_dict(self) -> dict:
        return {"origin": list(self.origin), "target": list(self.target), "up": list(self.up),
                "fov": float(self.fov), "fov_axis": self.fov_axis,
                "width": int(self.width), "height": int(self.height)}


@dataclass(frozen=True)
class Integrator:
    """Path tracer settings with Mitsuba 3 ``path`` semantics.

    ``max_depth``: longest path in segments; 1 = emitters seen directly only,
    2 = direct lighting, -1 = unbounded.  ``rr_depth``: Russian roulette starts at
    this depth.
    """

    max_depth: int = 8
    rr_depth: int = 5

    def to_dict(self) -> dict:
        return {"max_depth": int(self.max_depth), "rr_depth": int(self.rr_depth)}


@dataclass
class Scene:
    """A fully resolved scene (see module docstring for conventions)."""

    name: str
    source: str
    camera: Camera
    shapes: list[Shape]
    integrator: Integrator

    @property
    def emitters(self) -> list[Shape]:
        return [s for s in self.shapes if s.emitter is not None]

    def to_dict(self, arrays: bool = True) -> dict:
        """JSON-serializable description (``arrays=False`` omits mesh arrays)."""
        return {"name": self.name, "source": self.source, "camera": self.camera.to_dict(),
                "integrator": self.integrator.to_dict(),
                "shapes": [s.to_dict(arrays=arrays) for s in self.shapes]}

    def content_hash(self) -> str:
        """sha256 (hex) of everything that changes the rendered image.

        Name and source are excluded: the same content under another name renders the
        same picture.
        """
        h = hashlib.sha256()
        meta = {"camera": self.camera.to_dict(), "integrator": self.integrator.to_dict(),
                "shapes": [s.to_dict(arrays=False) for s in self.shapes]}
        for s in meta["shapes"]:
            s.pop("name")
        h.update(json.dumps(meta, sort_keys=True).encode())
        for s in self.shapes:
            h.update(np.ascontiguousarray(s.vertices, dtype="<f4").tobytes())
            h.update(np.ascontiguousarray(s.faces, dtype="<i4").tobytes())
            if s.uv is not None:
                h.update(np.ascontiguousarray(s.uv, dtype="<f4").tobytes())
        return h.hexdigest()
