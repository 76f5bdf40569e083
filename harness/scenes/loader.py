"""YAML scene files -> :class:`harness.scenes.spec.Scene`.

Format (every key except ``camera`` and ``shapes`` is optional)::

    name: my-scene
    camera:
      origin: [0, 1, 4]          # Mitsuba look_at(origin, target, up)
      target: [0, 0, 0]
      up: [0, 1, 0]
      fov: 40                    # degrees
      fov_axis: x                # x | y | smaller | larger (Mitsuba's meaning)
      resolution: [256, 256]     # width, height (or one int: square)
    integrator: {max_depth: 8, rr_depth: 5}   # Mitsuba path semantics
    materials:                   # named materials, referenced by shapes
      white: {type: diffuse, albedo: [0.8, 0.8, 0.8]}
      check: {type: checkerboard, color0: 0.8, color1: 0.1, uv_scale: 10}
    shapes:
      - type: rectangle          # [-1,1]^2 at z=0, normal +z, uv in [0,1]^2
        to_world:                # applied in the order listed (first acts first)
          - scale: [2, 2, 1]
          - rotate: {axis: [1, 0, 0], angle: -90}
          - translate: [0, 0, 0]
        material: white          # a name from materials, or an inline material
      - type: cube               # [-1,1]^3, outward normals
        material: {type: diffuse, albedo: 0.5}
      - type: mesh
        file: bunny.obj          # OBJ/PLY (trimesh), relative to this YAML file
        flip_normals: false
        material: white
        emitter: {type: area, radiance: [10, 10, 10]}

``to_world`` entries are ``scale`` (number or 3-vector), ``rotate`` (``axis``,
``angle`` in degrees, right-handed), ``translate`` (3-vector) or ``matrix`` (4x4
row-major).  As in Mitsuba's ``rectangle``, a transform with negative determinant
keeps the transformed normal (the winding is flipped), and ``flip_normals`` flips it.
"""
from __future__ import annotations

import numbers
import os
from pathlib import Path

import numpy as np
import yaml

from harness import SceneError
from harness.safeyaml import SCENE_LIMITS, load_bounded

from . import limits

from .spec import Camera, Checkerboard, Diffuse, Integrator, Scene, Shape

BUILTIN_DIR = Path(__file__).parent / "builtin"
SHAPE_TYPES = ("rectangle", "cube", "mesh")
MATERIAL_TYPES = ("diffuse", "checkerboard")
FOV_AXES = ("x", "y", "smaller", "larger")


def builtin_names() -> list[str]:
    """Names of the built-in scenes (``harness/scenes/builtin/*.yaml``)."""
    return sorted(p.stem for p in BUILTIN_DIR.glob("*.yaml"))


# -- validation helpers ------------------------------------------------------------
class _Ctx:
    def __init__(self, file: str):
        self.file = file

    def error(self, key: str, message: str, allowed: str | None = None) -> SceneError:
        return SceneError(message, file=self.file, key=key or None, allowed=allowed)

    def mapping(self, value, key: str, required: tuple = (), optional: tuple = ()) -> dict:
        if not isinstance(value, dict):
            raise self.error(key, f"expected a mapping, got {type(value).__name__}")
        for k in required:
            if k not in value:
                raise self.error(f"{key}.{k}" if key else k, "missing required key")
        allowed = set(required) | set(optional)
        for k in value:
            if k not in allowed:
                raise self.error(f"{key}.{k}" if key else str(k), "unknown key",
                                 allowed=", ".join(sorted(allowed)))
        return value

    def number(self, value, key: str, *, positive=False, nonneg=False, lo=None, hi=None) -> float:
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            raise self.error(key, f"expected a number, got {value!r}")
        x = float(value)
        if not np.isfinite(x):
            raise self.error(key, f"expected a finite number, got {value!r}")
        if positive and not x > 0:
            raise self.error(key, f"must be positive, got {value!r}")
        if nonneg and x < 0:
            raise self.error(key, f"must be non-negative, got {value!r}")
        if lo is not None and x < lo or hi is not None and x > hi:
            raise self.error(key, f"must be in [{lo}, {hi}], got {value!r}")
        return x

    def integer(self, value, key: str, *, lo=None) -> int:
        if isinstance(value, bool) or not isinstance(value, numbers.Integral):
            raise self.error(key, f"expected an integer, got {value!r}")
        if lo is not None and value < lo:
            raise self.error(key, f"must be >= {lo}, got {value!r}")
        return int(value)

    def vec(self, value, key: str, n: int, *, allow_scalar=False, nonneg=False, hi=None):
        if allow_scalar and isinstance(value, numbers.Real) and not isinstance(value, bool):
            value = [value] * n
        if not isinstance(value, (list, tuple)) or len(value) != n:
            what = f"a number or a list of {n} numbers" if allow_scalar else f"a list of {n} numbers"
            raise self.error(key, f"expected {what}, got {value!r}")
        return tuple(self.number(v, f"{key}[{i}]", nonneg=nonneg, lo=0.0 if hi is not None else None,
                                 hi=hi) for i, v in enumerate(value))


# -- transforms --------------------------------------------------------------------
def _rotation(axis, angle_deg) -> np.ndarray:
    a = np.asarray(axis, dtype=np.float64)
    a = a / np.linalg.norm(a)
    t = np.radians(angle_deg)
    c, s = np.cos(t), np.sin(t)
    x, y, z = a
    # Rodrigues' formula: right-handed rotation by angle t about axis a
    r = np.array([[c + x * x * (1 - c), x * y * (1 - c) - z * s, x * z * (1 - c) + y * s],
                  [y * x * (1 - c) + z * s, c + y * y * (1 - c), y * z * (1 - c) - x * s],
                  [z * x * (1 - c) - y * s, z * y * (1 - c) + x * s, c + z * z * (1 - c)]])
    m = np.eye(4)
    m[:3, :3] = r
    return m


def _parse_transform(ctx: _Ctx, value, key: str) -> np.ndarray:
    if value is None:
        return np.eye(4)
    if isinstance(value, dict):
        value = [value]
    if not isinstance(value, list):
        raise ctx.error(key, "expected a list of transform steps")
    m = np.eye(4)
    for i, step in enumerate(value):
        k = f"{key}[{i}]"
        if not isinstance(step, dict) or len(step) != 1:
            raise ctx.error(k, "each step must be a mapping with exactly one key",
                            allowed="scale, rotate, translate, matrix")
        (op, arg), = step.items()
        if op == "scale":
            s = ctx.vec(arg, f"{k}.scale", 3, allow_scalar=True)
            if any(x == 0 for x in s):
                raise ctx.error(f"{k}.scale", f"scale must be non-zero, got {arg!r}")
            t = np.diag([*s, 1.0])
        elif op == "translate":
            t = np.eye(4)
            t[:3, 3] = ctx.vec(arg, f"{k}.translate", 3)
        elif op == "rotate":
            r = ctx.mapping(arg, f"{k}.rotate", required=("axis", "angle"))
            axis = ctx.vec(r["axis"], f"{k}.rotate.axis", 3)
            if np.linalg.norm(axis) == 0:
                raise ctx.error(f"{k}.rotate.axis", "axis must be non-zero")
            t = _rotation(axis, ctx.number(r["angle"], f"{k}.rotate.angle"))
        elif op == "matrix":
            if not isinstance(arg, list) or len(arg) != 4:
                raise ctx.error(f"{k}.matrix", "expected 4 rows of 4 numbers")
            t = np.array([ctx.vec(row, f"{k}.matrix[{j}]", 4) for j, row in enumerate(arg)])
            if abs(np.linalg.det(t[:3, :3])) < 1e-12:
                raise ctx.error(f"{k}.matrix", "matrix is singular")
        else:
            raise ctx.error(f"{k}.{op}", "unknown transform step",
                            allowed="scale, rotate, translate, matrix")
        m = t @ m
    return m


# -- primitives --------------------------------------------------------------------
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
            for (s, t) in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                verts.append(c + s * a + t * b)
                uvs.append(((s + 1) / 2, (t + 1) / 2))
            faces += [[base, base + 1, base + 2], [base, base + 2, base + 3]]
    return np.array(verts), np.array(faces, dtype=np.int32), np.array(uvs)


def _load_mesh_file(ctx: _Ctx, path: Path, key: str):
    import trimesh

    # a device, FIFO, symlink loop or oversized file is refused before trimesh reads it
    limits.check_mesh_file(path, key=key, file=ctx.file)
    if path.suffix.lower() not in (".obj", ".ply"):
        raise ctx.error(key, f"unsupported mesh format {path.suffix!r}", allowed=".obj, .ply")
    try:
        mesh = trimesh.load(str(path), force="mesh", process=False)
    except Exception as exc:  # trimesh raises many types on malformed files
        raise ctx.error(key, f"cannot read mesh {path}: {exc}") from None
    if len(mesh.faces):
        limits.check_mesh_arrays(mesh.vertices, mesh.faces, path, key=key, file=ctx.file)
    v = np.asarray(mesh.vertices, dtype=np.float64)
    f = np.asarray(mesh.faces, dtype=np.int32)
    if len(f) == 0:
        raise ctx.error(key, f"mesh {path} has no triangles")
    uv = getattr(getattr(mesh, "visual", None), "uv", None)
    uv = None if uv is None or len(uv) != len(v) else np.asarray(uv, dtype=np.float64)
    return v, f, uv


# -- sections ----------------------------------------------------------------------
def _parse_material(ctx: _Ctx, value, key: str):
    m = ctx.mapping(value, key, required=("type",),
                    optional=("albedo", "color0", "color1", "uv_scale"))
    typ = m["type"]
    if typ == "diffuse":
        ctx.mapping(value, key, required=("type",), optional=("albedo",))
        return Diffuse(ctx.vec(m.get("albedo", 0.5), f"{key}.albedo", 3, allow_scalar=True, hi=1.0))
    if typ == "checkerboard":
        ctx.mapping(value, key, required=("type",), optional=("color0", "color1", "uv_scale"))
        # Mitsuba's defaults: color0 = 0.4, color1 = 0.2
        c0 = ctx.vec(m.get("color0", 0.4), f"{key}.color0", 3, allow_scalar=True, hi=1.0)
        c1 = ctx.vec(m.get("color1", 0.2), f"{key}.color1", 3, allow_scalar=True, hi=1.0)
        s = ctx.vec(m.get("uv_scale", 1.0), f"{key}.uv_scale", 2, allow_scalar=True)
        return Checkerboard(c0, c1, s)
    raise ctx.error(f"{key}.type", f"unknown material type {typ!r}", allowed=", ".join(MATERIAL_TYPES))


def _parse_shape(ctx: _Ctx, value, key: str, materials: dict, base_dir: Path, index: int) -> Shape:
    s = ctx.mapping(value, key, required=("type", "material"),
                    optional=("name", "file", "to_world", "flip_normals", "emitter"))
    typ = s["type"]
    if typ == "rectangle":
        v, f, uv = rectangle_mesh()
    elif typ == "cube":
        v, f, uv = cube_mesh()
    elif typ == "mesh":
        if "file" not in s:
            raise ctx.error(f"{key}.file", "missing required key for type mesh")
        if not isinstance(s["file"], str):
            raise ctx.error(f"{key}.file", f"expected a file path, got {s['file']!r}")
        # abspath, not resolve(): a symlink loop is the file check's one-line error
        v, f, uv = _load_mesh_file(ctx, Path(os.path.abspath(base_dir / s["file"])), f"{key}.file")
    else:
        raise ctx.error(f"{key}.type", f"unknown shape type {typ!r}", allowed=", ".join(SHAPE_TYPES))
    if typ != "mesh" and "file" in s:
        raise ctx.error(f"{key}.file", f"only shapes of type mesh take a file, not {typ}")
    m = _parse_transform(ctx, s.get("to_world"), f"{key}.to_world")
    v = v @ m[:3, :3].T + m[:3, 3]
    flip = s.get("flip_normals", False)
    if not isinstance(flip, bool):
        raise ctx.error(f"{key}.flip_normals", f"expected true or false, got {flip!r}")
    if (np.linalg.det(m[:3, :3]) < 0) != flip:
        f = f[:, ::-1].copy()
    # degenerate triangles would give NaN normals and zero-area light sampling; test
    # them in float32, the precision both renderers get, since a sliver with non-zero
    # area in float64 can collapse when cast
    v = np.ascontiguousarray(v, dtype=np.float32)
    e = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    keep = np.linalg.norm(e, axis=1) > 0
    if not keep.any():
        raise ctx.error(key, "shape has no triangle of non-zero area")
    f = f[keep]

    mat = s["material"]
    if isinstance(mat, str):
        if mat not in materials:
            raise ctx.error(f"{key}.material", f"unknown material {mat!r}",
                            allowed=", ".join(sorted(materials)) or "none defined")
        material = materials[mat]
    else:
        material = _parse_material(ctx, mat, f"{key}.material")
    if isinstance(material, Checkerboard) and uv is None:
        raise ctx.error(f"{key}.material", "a checkerboard needs texture coordinates; mesh has none")

    emitter = None
    if s.get("emitter") is not None:
        e = ctx.mapping(s["emitter"], f"{key}.emitter", required=("radiance",), optional=("type",))
        if e.get("type", "area") != "area":
            raise ctx.error(f"{key}.emitter.type", f"unknown emitter type {e['type']!r}", allowed="area")
        emitter = np.asarray(ctx.vec(e["radiance"], f"{key}.emitter.radiance", 3,
                                     allow_scalar=True, nonneg=True), dtype=np.float32)
    name = s.get("name", f"shape{index}")
    if not isinstance(name, str):
        raise ctx.error(f"{key}.name", f"expected a string, got {name!r}")
    return Shape(name=name, vertices=v,
                 faces=np.ascontiguousarray(f, dtype=np.int32),
                 uv=None if uv is None else np.ascontiguousarray(uv, dtype=np.float32),
                 material=material, emitter=emitter)


def _parse_resolution(ctx: _Ctx, value, key: str) -> tuple[int, int]:
    if isinstance(value, numbers.Integral) and not isinstance(value, bool):
        value = [value, value]
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise ctx.error(key, f"expected [width, height] or one integer, got {value!r}")
    w = ctx.integer(value[0], f"{key}[0]", lo=1)
    h = ctx.integer(value[1], f"{key}[1]", lo=1)
    return w, h


def parse_scene(data, source: str, base_dir: Path, *, resolution=None, max_depth=None,
                rr_depth=None) -> Scene:
    """Build a Scene from parsed YAML ``data`` (errors name ``source`` and the key)."""
    ctx = _Ctx(source)
    d = ctx.mapping(data, "", required=("camera", "shapes"),
                    optional=("name", "integrator", "materials"))
    cam = ctx.mapping(d["camera"], "camera", required=("origin", "target", "fov"),
                      optional=("up", "fov_axis", "resolution"))
    origin = ctx.vec(cam["origin"], "camera.origin", 3)
    target = ctx.vec(cam["target"], "camera.target", 3)
    up = ctx.vec(cam.get("up", [0, 1, 0]), "camera.up", 3)
    if np.allclose(origin, target):
        raise ctx.error("camera.target", "target must differ from origin")
    fwd = np.subtract(target, origin)
    if np.linalg.norm(np.cross(up, fwd)) < 1e-9 * np.linalg.norm(fwd) * (np.linalg.norm(up) + 1e-300):
        raise ctx.error("camera.up", "up must not be parallel to target - origin")
    fov = ctx.number(cam["fov"], "camera.fov")
    if not 0 < fov < 180:
        raise ctx.error("camera.fov", f"must be in (0, 180) degrees, got {cam['fov']!r}")
    fov_axis = cam.get("fov_axis", "x")
    if fov_axis not in FOV_AXES:
        raise ctx.error("camera.fov_axis", f"unknown fov axis {fov_axis!r}", allowed=", ".join(FOV_AXES))
    w, h = _parse_resolution(ctx, cam.get("resolution", [256, 256]), "camera.resolution")
    if resolution is not None:
        w, h = _parse_resolution(_Ctx("resolution override"), resolution, "resolution")

    integ = ctx.mapping(d.get("integrator", {}) or {}, "integrator", optional=("max_depth", "rr_depth"))
    md = ctx.integer(integ.get("max_depth", 8), "integrator.max_depth", lo=-1)
    rr = ctx.integer(integ.get("rr_depth", 5), "integrator.rr_depth", lo=1)
    if max_depth is not None:
        md = _Ctx("max_depth override").integer(max_depth, "max_depth", lo=-1)
    if rr_depth is not None:
        rr = _Ctx("rr_depth override").integer(rr_depth, "rr_depth", lo=1)
    if md == 0:
        raise ctx.error("integrator.max_depth", "must be -1 (unbounded) or >= 1, got 0")

    materials = {}
    mats = d.get("materials", {}) or {}
    if not isinstance(mats, dict):
        raise ctx.error("materials", "expected a mapping of name -> material")
    for mname, mval in mats.items():
        materials[str(mname)] = _parse_material(ctx, mval, f"materials.{mname}")

    shapes_in = d["shapes"]
    if not isinstance(shapes_in, list) or not shapes_in:
        raise ctx.error("shapes", "expected a non-empty list of shapes")
    shapes = [_parse_shape(ctx, s, f"shapes[{i}]", materials, base_dir, i)
              for i, s in enumerate(shapes_in)]
    if not any(s.emitter is not None and np.any(s.emitter > 0) for s in shapes):
        raise ctx.error("shapes", "scene has no emitter with positive radiance "
                        "(add emitter: {radiance: [r, g, b]} to a shape)")
    name = d.get("name", Path(source).stem)
    if not isinstance(name, str):
        raise ctx.error("name", f"expected a string, got {name!r}")
    camera = Camera(origin=origin, target=target, up=up, fov=fov, fov_axis=fov_axis, width=w, height=h)
    return Scene(name=name, source=source, camera=camera, shapes=shapes,
                 integrator=Integrator(max_depth=md, rr_depth=rr))


def load_scene(name_or_path, resolution=None, max_depth=None, rr_depth=None) -> Scene:
    """Load a built-in scene by name or a YAML scene file by path.

    Parameters
    ----------
    name_or_path : str or Path
        One of :func:`builtin_names` or a path to a ``.yaml`` file.
    resolution : int or (int, int), optional
        Override ``camera.resolution`` (one int: square).
    max_depth, rr_depth : int, optional
        Override the integrator settings.

    Raises
    ------
    harness.SceneError
        Unknown name, missing file, invalid key (one line naming the file and key).
    """
    text = str(name_or_path)
    if text in builtin_names():
        path = BUILTIN_DIR / f"{text}.yaml"
        source = f"builtin:{text}"
    else:
        path = Path(text)
        source = text
        if not os.path.lexists(path):  # a device or a symlink loop: load_bounded names it
            raise SceneError(f"no such scene file or built-in scene {text!r}",
                             allowed="a .yaml path or one of " + ", ".join(builtin_names()))
    # size, nesting, node and alias limits before anything is built (harness.safeyaml)
    data, _ = load_bounded(path, SCENE_LIMITS, SceneError, source=source)
    return parse_scene(data, source, path.parent, resolution=resolution,
                       max_depth=max_depth, rr_depth=rr_depth)
