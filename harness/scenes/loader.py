"""YAML scene files -> :class:`harness.scenes.spec.Scene`.

Format (every key except ``camera`` and ``shapes`` is optional)::

    name: my-scene
    camera:
      origin: [0, 1, 4]          # Mitsuba look_at(origin, target, up)
      target: [0, 0, 0]
      up: [0, 1, 0]
      fov: 40                    # degrees
      fov_axis: x                # x | y | smaller | larger | diagonal (Mitsuba's meaning)
      resolution: [256, 256]     # width, height (or one int: square)
      near_clip: 0.01            # rays start at this camera-space depth (Mitsuba's default)
      far_clip: 10000            # camera rays end at this camera-space depth (Mitsuba's default)
    integrator: {max_depth: 8, rr_depth: 5}   # Mitsuba path semantics ({type: direct}: Mitsuba's direct)
    materials:                   # named materials, referenced by shapes
      white: {type: diffuse, albedo: [0.8, 0.8, 0.8]}
      check: {type: checkerboard, color0: 0.8, color1: 0.1, uv_scale: 10}   # uv_offset: [0, 0]
      metal: {type: roughconductor, distribution: beckmann, alpha_u: 0.05, alpha_v: 0.3}
      coat: {type: roughplastic, diffuse_reflectance: [0.1, 0.3, 0.7], alpha: 0.1}
      tiles: {type: plastic, diffuse_reflectance: {type: bitmap, file: tiles.png}}    # a texture
      carbon: {type: roughconductor, alpha: {type: checkerboard, color0: 0.05, color1: 0.3}}
      paint: {type: mesh_attribute, name: vertex_color}   # a PLY mesh's attribute (scale: 1)
    shapes:
      - type: rectangle          # [-1,1]^2 at z=0, normal +z, uv in [0,1]^2
        to_world:                # applied in the order listed (first acts first)
          - scale: [2, 2, 1]
          - rotate: {axis: [1, 0, 0], angle: -90}
          - translate: [0, 0, 0]
        material: white          # a name from materials, or an inline material
      - type: cube               # [-1,1]^3, outward normals
        material: {type: diffuse, albedo: 0.5}
      - type: cylinder           # radius 1 about z from z = 0 to 1, open, outward normals
        material: {type: diffuse, albedo: 0.5}
      - type: mesh
        file: bunny.obj          # OBJ/PLY (trimesh) or Mitsuba .serialized, relative to this YAML file
        # flip_tex_coords: false # v -> 1 - v of the file's texture coordinates
        # mitsuba_obj: false     # read an OBJ with Mitsuba's own reader (its vertex order and triangles)
        # shape_index: 0         # .serialized only: which mesh of the file
        flip_normals: false
        material: white
        emitter: {type: area, radiance: [10, 10, 10]}

Materials take Mitsuba's parameter names and defaults (``plastic`` and
``roughplastic``: ``diffuse_reflectance`` 0.5, ``specular_reflectance`` 1,
``int_ior`` 1.49, ``ext_ior`` 1.000277, ``nonlinear`` false; ``roughplastic``
``distribution`` beckmann, ``alpha`` 0.1, ``sample_visible`` true; ``thindielectric``
and ``roughdielectric``: ``int_ior`` 1.5046, ``ext_ior`` 1.000277, ``specular_reflectance``
and ``specular_transmittance`` 1, ``roughdielectric`` as ``roughplastic``), except that
``roughconductor``'s ``distribution`` defaults to ``ggx`` (this format's original; the
XML import writes Mitsuba's ``beckmann`` default out).  Rough materials take ``alpha``
or, where anisotropic (``roughconductor``, ``roughdielectric``), both ``alpha_u`` and
``alpha_v``; those of ``roughconductor`` and ``roughdielectric`` may be textures
(``checkerboard``, ``bitmap``, ``mesh_attribute``: Mitsuba's scalar ``eval_1`` per hit),
as may a plastic's ``diffuse_reflectance`` (``checkerboard``, ``bitmap``).  A
``mesh_attribute`` texture reads its shape's attribute: the shape's mesh file is then
read by Mitsuba's own ``ply`` plugin, which names the attributes.  The opaque materials (``diffuse``, ``checkerboard``, ``bitmap``, the
conductors and plastics) are two-sided unless ``one_sided: true`` (Mitsuba's BSDF not
wrapped in ``twosided``: black when hit from the back).  ``normalmap`` (``bsdf``,
``normalmap``: a texture mapping ``{file, raw (default true), uv_scale, uv_offset}`` or a
constant RGB, default ``[0.5, 0.5, 1]``) and ``bumpmap`` (``bsdf``, ``height``: such a
texture mapping, ``scale`` default 1) wrap one of ``spec.PERTURBABLE`` (spec.NormalMap).
``blendbsdf`` (``weight``: a number in [0, 1], default 0.5, or a texture read as a
number and clipped to [0, 1]; ``bsdf_0``, ``bsdf_1``: two diffuse materials,
``spec.BLENDABLE``, or two of ``spec.BLEND_CHILDREN`` untextured) mixes them as
Mitsuba's plugin (spec.Blend).
Every bitmap (a material, a texture in a parameter, a mask's opacity, a normal or bump
map, a light's texture) takes Mitsuba's ``wrap_mode`` (``repeat``, the default,
``mirror``, ``clamp``) and ``filter_type`` (``bilinear``, the default, ``nearest``).

Emitters (``emitters:`` list): ``point`` (``position``, ``intensity``), ``spot``
(``position``, ``direction`` or ``target``, ``intensity``, ``cutoff_angle``,
``beam_width``; ``texture: {file: ...}`` with ``up``, the frame's y direction, which
orients it), ``directional`` (``direction``, ``irradiance``), ``projector``
(``to_world`` rotation and translation, ``fov``, ``irradiance`` RGB or ``{file: ...}``,
``scale``), ``constant`` (``radiance``), ``envmap`` (``file``, ``scale``, ``to_world``);
Mitsuba's parameter names, defaults and meaning.

``to_world`` entries are ``scale`` (number or 3-vector), ``rotate`` (``axis``,
``angle`` in degrees, right-handed), ``translate`` (3-vector) or ``matrix`` (4x4
row-major).  As in Mitsuba's ``rectangle``, a transform with negative determinant
keeps the transformed normal (the winding is flipped), and ``flip_normals`` flips it.
"""

from __future__ import annotations

import dataclasses
import hashlib
import numbers
import os
import warnings
from pathlib import Path

import numpy as np

from harness import SceneError
from harness.safeyaml import SCENE_LIMITS, load_bounded

from . import limits
from .primitives import (  # noqa: F401  (loader.disk_mesh etc. stay importable)
    CYLINDER_SEGMENTS,
    DISK_SEGMENTS,
    SPHERE_BANDS,
    cube_mesh,
    cylinder_mesh,
    disk_mesh,
    rectangle_mesh,
    sphere_mesh,
)
from .spec import (
    AIR_IOR,
    BLEND_ALLOWED,
    FAR_CLIP,
    FILTER_TYPES,
    MAX_DIRECT_SAMPLES,
    MICROFACET_DISTRIBUTIONS,
    NEAR_CLIP,
    PERTURBABLE,
    POLYPROPYLENE_IOR,
    WRAP_MODES,
    Bitmap,
    Blend,
    BumpMap,
    Camera,
    Checkerboard,
    Conductor,
    ConstantEnvironment,
    Dielectric,
    Diffuse,
    DirectionalLight,
    EnvironmentMap,
    Integrator,
    Mask,
    MeshAttribute,
    NormalMap,
    Plastic,
    PointLight,
    Projector,
    RoughConductor,
    RoughDielectric,
    RoughPlastic,
    Scene,
    Shape,
    SpotLight,
    ThinDielectric,
    blend_refusal,
    material_textured,
)
from .transforms import rotation

BUILTIN_DIR = Path(__file__).parent / "builtin"
SHAPE_TYPES = ("rectangle", "cube", "disk", "sphere", "cylinder", "mesh")
MATERIAL_TYPES = (
    "diffuse",
    "checkerboard",
    "bitmap",
    "mesh_attribute",
    "conductor",
    "roughconductor",
    "dielectric",
    "thindielectric",
    "roughdielectric",
    "plastic",
    "roughplastic",
    "mask",
    "normalmap",
    "bumpmap",
    "blendbsdf",
)
EMITTER_TYPES = ("point", "spot", "directional", "projector", "constant", "envmap")
CAMERA_TYPES = ("perspective", "thinlens", "orthographic")
FOV_AXES = ("x", "y", "smaller", "larger", "diagonal")
#: largest texture / environment map accepted (texels): 8192 x 4096 RGB float32 is 400 MB
MAX_TEXELS = 8192 * 4096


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
                raise self.error(f"{key}.{k}" if key else str(k), "unknown key", allowed=", ".join(sorted(allowed)))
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
        return tuple(
            self.number(v, f"{key}[{i}]", nonneg=nonneg, lo=0.0 if hi is not None else None, hi=hi)
            for i, v in enumerate(value)
        )


# -- transforms --------------------------------------------------------------------
_rotation = rotation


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
            raise ctx.error(
                k, "each step must be a mapping with exactly one key", allowed="scale, rotate, translate, matrix"
            )
        ((op, arg),) = step.items()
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
            raise ctx.error(f"{k}.{op}", "unknown transform step", allowed="scale, rotate, translate, matrix")
        m = t @ m
    return m


# -- textures ----------------------------------------------------------------------
def load_texture(ctx: _Ctx, path: Path, key: str, *, raw: bool = False, exr_only: bool = False):
    """Linear RGB (H, W, 3) float32 of an 8-bit PNG/JPEG/BMP/TGA (sRGB-decoded unless ``raw``) or EXR file.

    Refuses missing, unreadable and huge (> MAX_TEXELS) files with a SceneError naming them.
    """
    # a device, FIFO, symlink loop or oversized file is refused before it is opened
    limits.check_regular_file(path, "texture", limits.MAX_TEXTURE_BYTES, key=key, file=ctx.file)
    suffix = path.suffix.lower()
    allowed = (".exr",) if exr_only else (".png", ".jpg", ".jpeg", ".bmp", ".tga", ".exr")
    if suffix not in allowed:
        raise ctx.error(key, f"unsupported texture format {path.suffix!r}", allowed=", ".join(allowed))
    if suffix != ".exr":  # 8-bit formats (Pillow reads the header first, then decodes)
        import warnings

        from PIL import Image as PILImage

        # the size from the PNG's IHDR chunk (the first chunk, by the PNG spec) before
        # Pillow sees the file: Pillow's own decompression-bomb check words its refusal
        # differently and only warns below 2 x 89 M pixels
        with open(path, "rb") as fh:
            head = fh.read(24)
        if len(head) == 24 and head[:8] == b"\x89PNG\r\n\x1a\n" and head[12:16] == b"IHDR":
            w, h = int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")
            if w * h > MAX_TEXELS:
                raise ctx.error(
                    key, f"texture {path} is too large ({w} x {h} texels)", allowed=f"at most {MAX_TEXELS} texels"
                )
        try:
            with warnings.catch_warnings(), PILImage.open(path) as im:
                warnings.simplefilter("ignore", PILImage.DecompressionBombWarning)
                w, h = im.size
                if w * h > MAX_TEXELS:
                    raise ctx.error(
                        key, f"texture {path} is too large ({w} x {h} texels)", allowed=f"at most {MAX_TEXELS} texels"
                    )
                if im.mode not in ("RGB", "RGBA", "L", "LA", "P"):
                    raise ctx.error(
                        key,
                        f"texture {path} has unsupported mode {im.mode}",
                        allowed="8-bit RGB, RGBA, grey or palette images",
                    )
                arr = np.asarray(im.convert("RGB"), np.float64) / 255.0
        except SceneError:
            raise
        except Exception as exc:  # PIL raises many types on corrupt files
            raise ctx.error(key, f"cannot read texture {path}: {exc}") from None
        if not raw:
            # the sRGB EOTF (IEC 61966-2-1), as Mitsuba decodes 8-bit sRGB bitmaps
            arr = np.where(arr <= 0.04045, arr / 12.92, ((arr + 0.055) / 1.055) ** 2.4)
        data = arr.astype(np.float32)
    else:
        import OpenEXR

        try:
            # the header first: reading the pixels allocates what its data window declares
            with OpenEXR.File(str(path), header_only=True) as f:
                lo, hi = (np.asarray(c, np.int64) for c in f.header()["dataWindow"])
            w, h = (int(n) for n in hi - lo + 1)
            if w * h > MAX_TEXELS:
                raise ctx.error(
                    key, f"texture {path} is too large ({w} x {h} texels)", allowed=f"at most {MAX_TEXELS} texels"
                )
            with OpenEXR.File(str(path), separate_channels=True) as f:
                ch = f.channels()
                names = set(ch)
                if not {"R", "G", "B"} <= names:
                    raise ctx.error(key, f"EXR {path} has no R, G, B channels (has {sorted(names)})")
                data = np.stack([np.asarray(ch[c].pixels, np.float32) for c in "RGB"], axis=-1)
        except SceneError:
            raise
        except Exception as exc:
            raise ctx.error(key, f"cannot read texture {path}: {exc}") from None
    if data.ndim != 3 or data.shape[0] < 1 or data.shape[1] < 1:
        raise ctx.error(key, f"texture {path} has no pixels")
    if not np.isfinite(data).all() or (data < 0).any():
        raise ctx.error(key, f"texture {path} has NaN, infinite or negative values")
    return np.ascontiguousarray(data)


def _load_obj_as_mitsuba(ctx: _Ctx, path: Path, key: str, flip_tex_coords: bool):
    """(vertices, faces, uv) of an OBJ file read by Mitsuba's own ``obj`` plugin (``scalar_rgb``).

    Its vertex order, fan triangulation of polygons and texture coordinates (``v``
    flipped unless ``flip_tex_coords`` is false) are what Mitsuba renders from the file,
    so a converted XML scene samples its lights with the same triangles and corners.
    Called after :func:`limits.check_mesh_file`; Mitsuba refuses out-of-range indices
    and non-finite positions itself (one line).
    """
    from .mitsuba_parse import variant

    with variant() as mi:
        try:
            mesh = mi.load_dict({"type": "obj", "filename": str(path), "flip_tex_coords": bool(flip_tex_coords)})
        except Exception as exc:
            msg = " ".join(str(exc).split())
            msg = msg.split(": ", 2)[-1] if msg.startswith("[parser.cpp") else msg
            raise ctx.error(key, f"cannot read mesh {path}: {msg}") from None
        p = mi.traverse(mesh)
        v = np.array(p["vertex_positions"], dtype=np.float64).reshape(-1, 3)
        f = np.array(p["faces"], dtype=np.int64).reshape(-1, 3)
        uv = (
            np.array(p["vertex_texcoords"], dtype=np.float64).reshape(-1, 2) if "vertex_texcoords" in p.keys() else None
        )
    return v, f, (uv if uv is not None and len(uv) == len(v) else None)


def _load_mesh_file(
    ctx: _Ctx, path: Path, key: str, shape_index=None, mitsuba_obj: bool = False, flip_tex_coords: bool = True
):
    import trimesh

    if path.suffix.lower() == ".serialized":
        from .serialized import read_serialized

        return read_serialized(path, 0 if shape_index is None else shape_index, key=key, file=ctx.file)
    if shape_index is not None:
        raise ctx.error(key.replace(".file", ".shape_index"), "only .serialized meshes take a shape_index")
    # a device, FIFO, symlink loop or oversized file is refused before trimesh reads it
    limits.check_mesh_file(path, key=key, file=ctx.file)
    if path.suffix.lower() not in (".obj", ".ply"):
        raise ctx.error(key, f"unsupported mesh format {path.suffix!r}", allowed=".obj, .ply, .serialized")
    if mitsuba_obj and path.suffix.lower() == ".obj":
        v, f, uv = _load_obj_as_mitsuba(ctx, path, key, flip_tex_coords)
        limits.check_mesh_arrays(v, f, path, key=key, file=ctx.file)
        if len(f) == 0:
            raise ctx.error(key, f"mesh {path} has no triangles")
        return v, f.astype(np.int32), uv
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
_MATERIAL_KEYS = {
    "diffuse": ("albedo", "one_sided"),
    "checkerboard": ("color0", "color1", "uv_scale", "uv_offset", "one_sided"),
    "bitmap": ("file", "uv_scale", "uv_offset", "raw", "wrap_mode", "filter_type", "one_sided"),
    "mesh_attribute": ("name", "scale", "one_sided"),
    "conductor": ("eta", "k", "one_sided"),
    "roughconductor": ("alpha", "alpha_u", "alpha_v", "distribution", "sample_visible", "eta", "k", "one_sided"),
    "plastic": ("diffuse_reflectance", "specular_reflectance", "int_ior", "ext_ior", "nonlinear", "one_sided"),
    "mask": ("opacity", "bsdf"),
    "normalmap": ("bsdf", "normalmap"),
    "bumpmap": ("bsdf", "height", "scale"),
    "blendbsdf": ("weight", "bsdf_0", "bsdf_1"),
    "thindielectric": ("int_ior", "ext_ior", "specular_reflectance", "specular_transmittance"),
    "roughdielectric": (
        "int_ior",
        "ext_ior",
        "specular_reflectance",
        "specular_transmittance",
        "alpha",
        "alpha_u",
        "alpha_v",
        "distribution",
        "sample_visible",
    ),
    "roughplastic": (
        "diffuse_reflectance",
        "specular_reflectance",
        "int_ior",
        "ext_ior",
        "nonlinear",
        "alpha",
        "alpha_u",
        "alpha_v",
        "distribution",
        "sample_visible",
        "one_sided",
    ),
    "dielectric": ("int_ior", "ext_ior"),
}


def _flag(ctx: _Ctx, m: dict, key: str, name: str, default: bool) -> bool:
    v = m.get(name, default)
    if not isinstance(v, bool):
        raise ctx.error(f"{key}.{name}", f"expected true or false, got {v!r}")
    return v


def _distribution(ctx: _Ctx, m: dict, key: str, default: str = "ggx") -> str:
    d = m.get("distribution", default)
    if d not in MICROFACET_DISTRIBUTIONS:
        raise ctx.error(
            f"{key}.distribution", f"unknown microfacet distribution {d!r}", allowed=", ".join(MICROFACET_DISTRIBUTIONS)
        )
    return d


def _sampling(ctx: _Ctx, m: dict, key: str) -> dict:
    """A bitmap's ``wrap_mode`` and ``filter_type`` (Mitsuba's values and defaults)."""
    out = {}
    for name, allowed in (("wrap_mode", WRAP_MODES), ("filter_type", FILTER_TYPES)):
        v = m.get(name, allowed[0])
        if v not in allowed:
            raise ctx.error(f"{key}.{name}", f"unknown {name} {v!r}", allowed=", ".join(allowed))
        out[name] = v
    return out


#: textures a material parameter can take in place of a value
TEXTURE_TYPES = ("checkerboard", "bitmap", "mesh_attribute")


def _texture(ctx: _Ctx, value, key: str, base_dir: Path | None, scalar: bool = False):
    """A texture-valued material parameter (a mapping with a texture ``type``).

    ``scalar``: a roughness (Mitsuba's ``eval_1``): colours may exceed 1 but not be
    negative; else a reflectance in [0, 1].
    """
    typ = value.get("type")
    if typ not in TEXTURE_TYPES:
        raise ctx.error(f"{key}.type", f"unknown texture type {typ!r}", allowed=", ".join(TEXTURE_TYPES))
    if value.get("one_sided"):
        raise ctx.error(f"{key}.one_sided", "a texture inside a material has no sides", allowed="false")
    return _parse_material_body(ctx, value, key, base_dir, bounded=not scalar)


def _reflectance(ctx: _Ctx, m: dict, name: str, key: str, default, base_dir: Path | None):
    """An RGB reflectance parameter in [0, 1], or a texture."""
    v = m.get(name, default)
    if isinstance(v, dict):
        return _texture(ctx, v, f"{key}.{name}", base_dir)
    return ctx.vec(v, f"{key}.{name}", 3, allow_scalar=True, hi=1.0)


def _alpha(ctx: _Ctx, v, key: str, base_dir: Path | None):
    """A roughness: a positive number, or a texture (a negative texel cannot be checked
    here; Mitsuba clamps the value to >= 1e-4 per hit, and so does the tracer)."""
    if isinstance(v, dict):
        return _texture(ctx, v, key, base_dir, scalar=True)
    return ctx.number(v, key, positive=True)


def _roughness(
    ctx: _Ctx, m: dict, key: str, anisotropic: bool = True, base_dir: Path | None = None, textures: bool = False
) -> tuple:
    """(alpha or alpha_u, alpha_v or None) of a rough material: ``alpha``, or both of
    ``alpha_u`` and ``alpha_v`` (as Mitsuba's microfacet models take them); with
    ``textures`` each may be a texture."""
    if not textures:
        for name in ("alpha", "alpha_u", "alpha_v"):
            if isinstance(m.get(name), dict):
                raise ctx.error(
                    f"{key}.{name}",
                    "this roughness is a number (Mitsuba precomputes tables from it)",
                    allowed="a positive number",
                )
    has_uv = "alpha_u" in m or "alpha_v" in m
    if has_uv and not anisotropic:
        raise ctx.error(
            f"{key}.{'alpha_u' if 'alpha_u' in m else 'alpha_v'}",
            "this material is isotropic (Mitsuba refuses anisotropic roughness here)",
            allowed="alpha",
        )
    if has_uv:
        if "alpha" in m:
            raise ctx.error(f"{key}.alpha", "give either alpha or both alpha_u and alpha_v, not both")
        for name in ("alpha_u", "alpha_v"):
            if name not in m:
                raise ctx.error(f"{key}.{name}", "alpha_u and alpha_v go together: missing required key")
        return (
            _alpha(ctx, m["alpha_u"], f"{key}.alpha_u", base_dir),
            _alpha(ctx, m["alpha_v"], f"{key}.alpha_v", base_dir),
        )
    return _alpha(ctx, m.get("alpha", 0.1), f"{key}.alpha", base_dir), None


def _parse_material(ctx: _Ctx, value, key: str, base_dir: Path | None = None):
    material = _parse_material_body(ctx, value, key, base_dir)
    # one_sided: Mitsuba's BSDF without twosided (black from the back); default two-sided
    if isinstance(value, dict) and _flag(ctx, value, key, "one_sided", False):
        material = dataclasses.replace(material, one_sided=True)
    return material


def _parse_material_body(ctx: _Ctx, value, key: str, base_dir: Path | None = None, bounded: bool = True):
    """A material (or, nested in a parameter, a texture: ``bounded`` False for a
    roughness, whose colours need not be <= 1)."""
    hi = 1.0 if bounded else None
    if not isinstance(value, dict):
        raise ctx.error(key, f"expected a mapping, got {type(value).__name__}")
    typ = value.get("type")
    if typ not in _MATERIAL_KEYS:
        if "type" not in value:
            raise ctx.error(f"{key}.type", "missing required key")
        raise ctx.error(f"{key}.type", f"unknown material type {typ!r}", allowed=", ".join(MATERIAL_TYPES))
    m = ctx.mapping(value, key, required=("type",), optional=_MATERIAL_KEYS[typ])
    if typ == "diffuse":
        return Diffuse(ctx.vec(m.get("albedo", 0.5), f"{key}.albedo", 3, allow_scalar=True, hi=1.0))
    if typ == "checkerboard":
        # Mitsuba's defaults: color0 = 0.4, color1 = 0.2
        c0 = ctx.vec(m.get("color0", 0.4), f"{key}.color0", 3, allow_scalar=True, hi=hi, nonneg=not bounded)
        c1 = ctx.vec(m.get("color1", 0.2), f"{key}.color1", 3, allow_scalar=True, hi=hi, nonneg=not bounded)
        s = ctx.vec(m.get("uv_scale", 1.0), f"{key}.uv_scale", 2, allow_scalar=True)
        o = ctx.vec(m.get("uv_offset", 0.0), f"{key}.uv_offset", 2, allow_scalar=True)
        return Checkerboard(c0, c1, s, o)
    if typ == "bitmap":
        if "file" not in m:
            raise ctx.error(f"{key}.file", "missing required key for type bitmap")
        if not isinstance(m["file"], str):
            raise ctx.error(f"{key}.file", f"expected a file path, got {m['file']!r}")
        raw = m.get("raw", False)
        if not isinstance(raw, bool):
            raise ctx.error(f"{key}.raw", f"expected true or false, got {raw!r}")
        path = Path(os.path.abspath((base_dir or Path(".")) / m["file"]))  # resolve() raises on a loop
        data = load_texture(ctx, path, f"{key}.file", raw=raw)
        if bounded and data.max() > 1.0:
            raise ctx.error(f"{key}.file", f"texture {path} has values above 1 (a reflectance must be <= 1)")
        s = ctx.vec(m.get("uv_scale", 1.0), f"{key}.uv_scale", 2, allow_scalar=True)
        o = ctx.vec(m.get("uv_offset", 0.0), f"{key}.uv_offset", 2, allow_scalar=True)
        return Bitmap(str(m["file"]), data, s, raw, o, **_sampling(ctx, m, key))
    if typ == "mesh_attribute":
        name = m.get("name")
        if not isinstance(name, str) or not name.startswith(("vertex_", "face_")):
            raise ctx.error(
                f"{key}.name",
                f"expected a mesh attribute name, got {name!r}",
                allowed="a name starting with vertex_ or face_ (Mitsuba's)",
            )
        return MeshAttribute(name, ctx.number(m.get("scale", 1.0), f"{key}.scale", nonneg=True))
    if typ in ("conductor", "roughconductor"):
        # Mitsuba's material "none": eta = 0, k = 1 (a perfect mirror)
        eta = ctx.vec(m.get("eta", 0.0), f"{key}.eta", 3, allow_scalar=True, nonneg=True)
        k = ctx.vec(m.get("k", 1.0), f"{key}.k", 3, allow_scalar=True, nonneg=True)
        if typ == "conductor":
            return Conductor(eta, k)
        alpha, alpha_v = _roughness(ctx, m, key, base_dir=base_dir, textures=True)
        dist = _distribution(ctx, m, key)
        vis = _flag(ctx, m, key, "sample_visible", True)
        return RoughConductor(alpha, eta, k, dist, alpha_v, vis)
    if typ == "mask":
        if "bsdf" not in m:
            raise ctx.error(f"{key}.bsdf", "missing required key for type mask")
        base = _parse_material(ctx, m["bsdf"], f"{key}.bsdf", base_dir)
        if base.type not in ("diffuse", "checkerboard", "bitmap"):
            raise ctx.error(
                f"{key}.bsdf.type",
                f"a mask's base must be diffuse, not {base.type}",
                allowed="diffuse, checkerboard, bitmap",
            )
        op = m.get("opacity", 0.5)
        if isinstance(op, dict):
            t = ctx.mapping(
                op, f"{key}.opacity", required=("file",), optional=("uv_scale", "raw", "wrap_mode", "filter_type")
            )
            if not isinstance(t["file"], str):
                raise ctx.error(f"{key}.opacity.file", f"expected a file path, got {t['file']!r}")
            raw = _flag(ctx, t, f"{key}.opacity", "raw", False)
            path = Path(os.path.abspath((base_dir or Path(".")) / t["file"]))
            data = load_texture(ctx, path, f"{key}.opacity.file", raw=raw)
            if data.max() > 1.0:
                raise ctx.error(f"{key}.opacity.file", f"texture {path} has values above 1 (an opacity is <= 1)")
            sc = ctx.vec(t.get("uv_scale", 1.0), f"{key}.opacity.uv_scale", 2, allow_scalar=True)
            return Mask(base, 1.0, Bitmap(str(t["file"]), data, sc, raw, **_sampling(ctx, t, f"{key}.opacity")))
        return Mask(base, ctx.number(op, f"{key}.opacity", lo=0.0, hi=1.0))
    if typ == "blendbsdf":
        return _parse_blend(ctx, m, key, base_dir)
    if typ in ("normalmap", "bumpmap"):
        if "bsdf" not in m:
            raise ctx.error(f"{key}.bsdf", f"missing required key for type {typ}")
        base = _parse_material(ctx, m["bsdf"], f"{key}.bsdf", base_dir)
        if base.type not in PERTURBABLE:
            raise ctx.error(
                f"{key}.bsdf.type",
                f"a {typ}'s bsdf must be one of {', '.join(PERTURBABLE)}, not {base.type}",
                allowed=", ".join(PERTURBABLE),
            )
        name = "normalmap" if typ == "normalmap" else "height"
        tex = m.get(name, [0.5, 0.5, 1.0] if typ == "normalmap" else None)
        if typ == "normalmap" and not isinstance(tex, dict):
            return NormalMap(base, None, ctx.vec(tex, f"{key}.normalmap", 3, allow_scalar=True))
        if not isinstance(tex, dict):
            raise ctx.error(f"{key}.{name}", "expected a texture mapping {file, raw, uv_scale, uv_offset}")
        t = ctx.mapping(
            tex,
            f"{key}.{name}",
            required=("file",),
            optional=("uv_scale", "uv_offset", "raw", "wrap_mode", "filter_type"),
        )
        if not isinstance(t["file"], str):
            raise ctx.error(f"{key}.{name}.file", f"expected a file path, got {t['file']!r}")
        raw = _flag(ctx, t, f"{key}.{name}", "raw", True)
        path = Path(os.path.abspath((base_dir or Path(".")) / t["file"]))
        data = load_texture(ctx, path, f"{key}.{name}.file", raw=raw)
        sc = ctx.vec(t.get("uv_scale", 1.0), f"{key}.{name}.uv_scale", 2, allow_scalar=True)
        off = ctx.vec(t.get("uv_offset", 0.0), f"{key}.{name}.uv_offset", 2, allow_scalar=True)
        bm = Bitmap(str(t["file"]), data, sc, raw, off, **_sampling(ctx, t, f"{key}.{name}"))
        if typ == "normalmap":
            return NormalMap(base, bm)
        return BumpMap(base, bm, ctx.number(m.get("scale", 1.0), f"{key}.scale"))
    if typ in ("plastic", "roughplastic"):
        dr = _reflectance(ctx, m, "diffuse_reflectance", key, 0.5, base_dir)
        if isinstance(dr, MeshAttribute):
            raise ctx.error(
                f"{key}.diffuse_reflectance",
                "a plastic's diffuse_reflectance cannot be a mesh_attribute "
                "(Mitsuba's plastics need the texture's mean, which a mesh attribute lacks)",
                allowed="an RGB value, checkerboard, bitmap",
            )
        sr = ctx.vec(m.get("specular_reflectance", 1.0), f"{key}.specular_reflectance", 3, allow_scalar=True, hi=1.0)
        i = ctx.number(m.get("int_ior", POLYPROPYLENE_IOR), f"{key}.int_ior", positive=True)
        e = ctx.number(m.get("ext_ior", AIR_IOR), f"{key}.ext_ior", positive=True)
        nl = _flag(ctx, m, key, "nonlinear", False)
        if typ == "plastic":
            return Plastic(dr, sr, i, e, nl)
        if i == e:
            raise ctx.error(
                f"{key}.int_ior",
                f"int_ior and ext_ior must differ (both {i})",
                allowed="an int_ior other than ext_ior (Mitsuba's roughplastic refuses equal ones)",
            )
        alpha, _ = _roughness(ctx, m, key, anisotropic=False)
        return RoughPlastic(
            dr, sr, i, e, nl, alpha, _distribution(ctx, m, key, "beckmann"), _flag(ctx, m, key, "sample_visible", True)
        )
    i = ctx.number(m.get("int_ior", 1.5046), f"{key}.int_ior", positive=True)
    e = ctx.number(m.get("ext_ior", 1.000277), f"{key}.ext_ior", positive=True)
    if typ == "dielectric":
        return Dielectric(i, e)
    sr = ctx.vec(m.get("specular_reflectance", 1.0), f"{key}.specular_reflectance", 3, allow_scalar=True, hi=1.0)
    st = ctx.vec(m.get("specular_transmittance", 1.0), f"{key}.specular_transmittance", 3, allow_scalar=True, hi=1.0)
    if typ == "thindielectric":
        return ThinDielectric(i, e, sr, st)
    if i == e:
        raise ctx.error(
            f"{key}.int_ior",
            f"int_ior and ext_ior must differ (both {i})",
            allowed="an int_ior other than ext_ior (Mitsuba's roughdielectric refuses equal ones)",
        )
    alpha, alpha_v = _roughness(ctx, m, key, base_dir=base_dir, textures=True)
    return RoughDielectric(
        alpha, i, e, _distribution(ctx, m, key, "beckmann"), alpha_v, _flag(ctx, m, key, "sample_visible", True), sr, st
    )


def _parse_blend(ctx: _Ctx, m: dict, key: str, base_dir: Path | None) -> Blend:
    """Mitsuba's blendbsdf: ``weight`` (a number in [0, 1], Mitsuba's default 0.5, or a
    texture read with ``eval_1``) mixing ``bsdf_0`` and ``bsdf_1`` (spec.Blend)."""
    for name in ("bsdf_0", "bsdf_1"):
        if name not in m:
            raise ctx.error(f"{key}.{name}", "missing required key for type blendbsdf")
    c0 = _parse_material(ctx, m["bsdf_0"], f"{key}.bsdf_0", base_dir)
    c1 = _parse_material(ctx, m["bsdf_1"], f"{key}.bsdf_1", base_dir)
    why = blend_refusal((c0.type, c1.type), (material_textured(c0), material_textured(c1)))
    if why:
        raise ctx.error(key, why, allowed=BLEND_ALLOWED)
    if bool(getattr(c0, "one_sided", False)) != bool(getattr(c1, "one_sided", False)):
        raise ctx.error(
            f"{key}.bsdf_1.one_sided",
            "a blendbsdf's children are both one-sided or both two-sided",
            allowed=f"one_sided: {str(bool(getattr(c0, 'one_sided', False))).lower()} (as bsdf_0)",
        )
    w = m.get("weight", 0.5)
    if isinstance(w, dict):
        w = _texture(ctx, w, f"{key}.weight", base_dir, scalar=True)
    else:
        w = ctx.number(w, f"{key}.weight", lo=0.0, hi=1.0)
    names = {t.name for t in (w, c0, c1) if isinstance(t, MeshAttribute)}
    if len(names) > 1:
        raise ctx.error(
            key,
            f"a blendbsdf reading the mesh attributes {', '.join(sorted(names))} is not supported",
            allowed="one mesh attribute per blendbsdf",
        )
    return Blend(w, c0, c1)


def _parse_shape(ctx: _Ctx, value, key: str, materials: dict, base_dir: Path, index: int) -> Shape:
    s = ctx.mapping(
        value,
        key,
        required=("type", "material"),
        optional=(
            "name",
            "file",
            "shape_index",
            "to_world",
            "flip_normals",
            "emitter",
            "flip_tex_coords",
            "mitsuba_obj",
            "vertex_normals",
        ),
    )
    typ = s["type"]
    mat = s["material"]
    if isinstance(mat, str):
        if mat not in materials:
            raise ctx.error(
                f"{key}.material", f"unknown material {mat!r}", allowed=", ".join(sorted(materials)) or "none defined"
            )
        material = materials[mat]
    else:
        material = _parse_material(ctx, mat, f"{key}.material", base_dir)
    nested = material_textures(material)
    needs = sorted({t.name for t, _ in nested if isinstance(t, MeshAttribute)})
    attrs = None
    if needs and typ != "mesh":
        raise ctx.error(
            f"{key}.material",
            f"a mesh_attribute texture ({needs[0]}) needs a mesh file with that attribute, not a {typ}",
            allowed="a type: mesh shape (PLY)",
        )
    flipped_by_reader = False
    if typ == "rectangle":
        v, f, uv = rectangle_mesh()
    elif typ == "cube":
        v, f, uv = cube_mesh()
    elif typ == "disk":
        v, f, uv = disk_mesh()
    elif typ == "sphere":
        v, f, uv = sphere_mesh()
    elif typ == "cylinder":
        v, f, uv = cylinder_mesh()
    elif typ == "mesh":
        if "file" not in s:
            raise ctx.error(f"{key}.file", "missing required key for type mesh")
        if not isinstance(s["file"], str):
            raise ctx.error(f"{key}.file", f"expected a file path, got {s['file']!r}")
        # abspath, not resolve(): a symlink loop is the file check's one-line error
        flip_uv = s.get("flip_tex_coords", False)
        if not isinstance(flip_uv, bool):
            raise ctx.error(f"{key}.flip_tex_coords", f"expected true or false, got {flip_uv!r}")
        mitsuba_obj = s.get("mitsuba_obj", False)
        if not isinstance(mitsuba_obj, bool):
            raise ctx.error(f"{key}.mitsuba_obj", f"expected true or false, got {mitsuba_obj!r}")
        if needs:
            # the attributes as Mitsuba's own plugin reads them, with its vertices and faces
            v, f, uv, attrs = _load_mesh_with_attributes(
                ctx, Path(os.path.abspath(base_dir / s["file"])), f"{key}.file", flip_uv, needs
            )
            flipped_by_reader = s["file"].lower().endswith(".obj")
        else:
            v, f, uv = _load_mesh_file(
                ctx,
                Path(os.path.abspath(base_dir / s["file"])),
                f"{key}.file",
                s.get("shape_index"),
                mitsuba_obj=mitsuba_obj,
                flip_tex_coords=flip_uv,
            )
            flipped_by_reader = mitsuba_obj and s["file"].lower().endswith(".obj")
        if flip_uv and uv is not None and not flipped_by_reader:
            uv = np.column_stack([uv[:, 0], 1.0 - uv[:, 1]])  # v -> 1 - v (Mitsuba's obj default)
    else:
        raise ctx.error(f"{key}.type", f"unknown shape type {typ!r}", allowed=", ".join(SHAPE_TYPES))
    if typ != "mesh" and "file" in s:
        raise ctx.error(f"{key}.file", f"only shapes of type mesh take a file, not {typ}")
    m = _parse_transform(ctx, s.get("to_world"), f"{key}.to_world")
    v_local = v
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
    if attrs:
        attrs = {k: (a[keep] if k.startswith("face_") else a) for k, a in attrs.items()}
    normals = None
    smooth = s.get("vertex_normals", False)
    if not isinstance(smooth, bool):
        raise ctx.error(f"{key}.vertex_normals", f"expected true or false, got {smooth!r}")
    if smooth and typ == "sphere":
        # the sphere's own normal at each vertex (Mitsuba's analytic sphere shades with the
        # exact normal; interpolated over a facet it stays within ~0.1 degree of it):
        # the unit sphere's position, through the inverse transpose of to_world
        n = np.asarray(v_local, np.float64) @ np.linalg.inv(m[:3, :3])
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        normals = (-n if flip else n).astype(np.float32)
    elif smooth:
        if typ != "mesh":
            raise ctx.error(
                f"{key}.vertex_normals", f"only shapes of type mesh or sphere take vertex normals, not {typ}"
            )
        got = _mitsuba_vertex_normals(
            ctx, Path(os.path.abspath(base_dir / s["file"])), f"{key}.file", s.get("shape_index"), m, v
        )
        if got is not None:
            # Mitsuba's world-space vertices too: its plugin transforms them in float32,
            # which differs from this loader's float64 transform by an ulp or so, and a
            # ray grazing an edge then hits another triangle in the two scenes
            normals, v = got
            if flip:
                normals = -normals

    if (
        isinstance(material, Mask)
        and (material.opacity_texture is not None or isinstance(material.bsdf, (Checkerboard, Bitmap)))
        and uv is None
    ):
        raise ctx.error(f"{key}.material", "a textured mask needs texture coordinates; mesh has none")
    perturbed = material if isinstance(material, (NormalMap, BumpMap)) else None
    if perturbed is not None:
        if getattr(perturbed, "normalmap", None) is not None or isinstance(perturbed, BumpMap):
            if uv is None:
                raise ctx.error(
                    f"{key}.material", f"a {perturbed.type} texture needs texture coordinates; mesh has none"
                )
        material_inner = perturbed.bsdf
    else:
        material_inner = material
    if isinstance(material_inner, (Checkerboard, Bitmap)) and uv is None:
        raise ctx.error(f"{key}.material", f"a {material.type} texture needs texture coordinates; mesh has none")
    for t, scalar in nested:
        if isinstance(t, (Checkerboard, Bitmap)) and uv is None:
            raise ctx.error(f"{key}.material", f"a {t.type} texture needs texture coordinates; mesh has none")
        if isinstance(t, MeshAttribute) and scalar and attrs[t.name].shape[1] != 1:
            raise ctx.error(
                f"{key}.material",
                f"a roughness from the mesh attribute {t.name} needs one channel, it has {attrs[t.name].shape[1]} "
                "(Mitsuba's eval_1 refuses more)",
                allowed="a one-channel attribute",
            )

    emitter = None
    if s.get("emitter") is not None:
        e = ctx.mapping(s["emitter"], f"{key}.emitter", required=("radiance",), optional=("type",))
        if e.get("type", "area") != "area":
            raise ctx.error(f"{key}.emitter.type", f"unknown emitter type {e['type']!r}", allowed="area")
        emitter = np.asarray(
            ctx.vec(e["radiance"], f"{key}.emitter.radiance", 3, allow_scalar=True, nonneg=True), dtype=np.float32
        )
    name = s.get("name", f"shape{index}")
    if not isinstance(name, str):
        raise ctx.error(f"{key}.name", f"expected a string, got {name!r}")
    return Shape(
        name=name,
        vertices=v,
        faces=np.ascontiguousarray(f, dtype=np.int32),
        uv=None if uv is None else np.ascontiguousarray(uv, dtype=np.float32),
        material=material,
        emitter=emitter,
        normals=normals,
        attributes=attrs or None,
    )


def material_textures(material) -> list:
    """(texture, scalar) of every texture a material reads: the material itself where it
    is one (a diffuse texture; ``scalar`` False), a plastic's ``diffuse_reflectance``,
    a rough material's roughness (``scalar`` True: Mitsuba's ``eval_1``)."""
    from .spec import is_texture

    if isinstance(material, (NormalMap, BumpMap)):
        material = material.bsdf
    if isinstance(material, Mask):
        material = material.bsdf
    if isinstance(material, Blend):
        out = [(material.weight, True)] if is_texture(material.weight) else []
        return out + [(c, False) for c in (material.bsdf_0, material.bsdf_1) if is_texture(c)]
    if is_texture(material):
        return [(material, False)]
    out = []
    if material.type in ("plastic", "roughplastic") and is_texture(material.diffuse_reflectance):
        out.append((material.diffuse_reflectance, False))
    if material.type in ("roughconductor", "roughdielectric"):
        out += [(a, True) for a in (material.alpha, material.alpha_v) if is_texture(a)]
    return out


def _load_mesh_with_attributes(ctx: _Ctx, path: Path, key: str, flip_tex_coords: bool, names):
    """(vertices, faces, uv, {name: (N, C) float32}) of a mesh file read by Mitsuba's own
    ``ply`` (or ``obj``) plugin (``scalar_rgb``), with the mesh attributes ``names``
    (a PLY file's extra vertex and face properties as that plugin names them:
    ``vertex_color`` for ``r, g, b`` or ``color_0..2``, ``face_NAME`` for a face
    property).  Refuses an attribute the file does not have, or one of other than 1
    or 3 channels, in one line."""
    from .mitsuba_parse import variant

    limits.check_mesh_file(path, key=key, file=ctx.file)
    typ = path.suffix.lower().lstrip(".")
    if typ not in ("ply", "obj"):
        raise ctx.error(key, f"mesh attributes are read from PLY files, not {path.suffix!r}", allowed=".ply")
    d = {"type": typ, "filename": str(path)}
    if typ == "obj":
        d["flip_tex_coords"] = bool(flip_tex_coords)
    with variant() as mi:
        try:
            mesh = mi.load_dict(d)
        except Exception as exc:
            msg = " ".join(str(exc).split())
            raise ctx.error(key, f"cannot read mesh {path}: {msg.split(': ', 2)[-1]}") from None
        p = mi.traverse(mesh)
        v = np.array(p["vertex_positions"], dtype=np.float64).reshape(-1, 3)
        f = np.array(p["faces"], dtype=np.int64).reshape(-1, 3)
        uv = (
            np.array(p["vertex_texcoords"], dtype=np.float64).reshape(-1, 2) if "vertex_texcoords" in p.keys() else None
        )
        attrs = {}
        have = sorted(k for k in p.keys() if k.startswith(("vertex_", "face_")))
        for name in names:
            if name not in p.keys() or name in ("vertex_positions", "vertex_normals", "vertex_texcoords"):
                raise ctx.error(
                    key,
                    f"mesh {path} has no attribute {name!r}",
                    allowed=", ".join(
                        k for k in have if k not in ("vertex_positions", "vertex_normals", "vertex_texcoords")
                    )
                    or "none",
                )
            a = np.array(p[name], dtype=np.float32)
            count = len(v) if name.startswith("vertex_") else len(f)
            if count == 0 or len(a) % count or len(a) // count not in (1, 3):
                raise ctx.error(
                    key,
                    f"mesh attribute {name!r} of {path} has {len(a)} values for {count} elements",
                    allowed="1 or 3 channels",
                )
            if not np.isfinite(a).all():
                raise ctx.error(key, f"mesh attribute {name!r} of {path} has NaN or infinite values")
            attrs[name] = np.ascontiguousarray(a.reshape(count, -1))
    limits.check_mesh_arrays(v, f, path, key=key, file=ctx.file)
    if len(f) == 0:
        raise ctx.error(key, f"mesh {path} has no triangles")
    return v, f.astype(np.int32), (uv if uv is not None and len(uv) == len(v) else None), attrs


def _mitsuba_vertex_normals(
    ctx: _Ctx, path: Path, key: str, shape_index, m: np.ndarray, v: np.ndarray
) -> tuple[np.ndarray, np.ndarray] | None:
    """((V, 3) float32 world-space vertex normals, (V, 3) float32 world-space vertices)
    of a mesh file as Mitsuba's own ``obj``, ``ply`` or ``serialized`` plugin
    (``scalar_rgb``) loads it under ``to_world = m``: the file's normals transformed as
    normals, or where it has none, the ones Mitsuba computes from the world-space
    triangles, and the vertices as Mitsuba transformed them.  ``v``: the scene's
    world-space vertices of the same file; None (with a warning: face normals shade)
    where Mitsuba's vertices are not these, in number or place.
    """
    from .mitsuba_parse import variant

    typ = path.suffix.lower().lstrip(".")
    d = {"type": typ, "filename": str(path)}
    if typ == "serialized":
        d["shape_index"] = 0 if shape_index is None else int(shape_index)
    with variant() as mi:
        # in double precision, as Mitsuba's parser hands a to_world to the plugin (the
        # normals' inverse transpose then rounds from double, not from a float32 inverse)
        d["to_world"] = mi.ScalarTransform4d(np.asarray(m, dtype=np.float64).tolist())
        try:
            p = mi.traverse(mi.load_dict(d))
        except Exception as exc:
            msg = " ".join(str(exc).split())
            raise ctx.error(key, f"cannot read mesh {path}: {msg.split(': ', 2)[-1]}") from None
        pos = np.array(p["vertex_positions"], dtype=np.float32).reshape(-1, 3)
        n = np.array(p["vertex_normals"], dtype=np.float32).reshape(-1, 3) if "vertex_normals" in p.keys() else None
    scale = float(np.abs(v).max()) + 1.0
    if n is None or len(n) != len(v) or pos.shape != v.shape or not np.allclose(pos, v, rtol=0, atol=1e-5 * scale):
        warnings.warn(
            f"{ctx.file}: {key}: Mitsuba reads {path} with other vertices than this loader; "
            "its vertex normals are not used (face normals shade)",
            stacklevel=2,
        )
        return None
    return np.ascontiguousarray(n, dtype=np.float32), np.ascontiguousarray(pos, dtype=np.float32)


def _light_texture(ctx: _Ctx, value, key: str, base_dir: Path, emissive: bool = False) -> Bitmap:
    """A light's bitmap: ``{file, raw, uv_scale, uv_offset}`` (``type: bitmap`` optional)."""
    m = ctx.mapping(
        value, key, required=("file",), optional=("type", "raw", "uv_scale", "uv_offset", "wrap_mode", "filter_type")
    )
    if m.get("type", "bitmap") != "bitmap":
        raise ctx.error(f"{key}.type", f"expected bitmap, got {m['type']!r}")
    if not isinstance(m["file"], str):
        raise ctx.error(f"{key}.file", f"expected a file path, got {m['file']!r}")
    raw = m.get("raw", False)
    if not isinstance(raw, bool):
        raise ctx.error(f"{key}.raw", f"expected true or false, got {raw!r}")
    data = load_texture(ctx, Path(os.path.abspath(base_dir / m["file"])), f"{key}.file", raw=raw)
    if not emissive and data.max() > 1.0:
        raise ctx.error(f"{key}.file", "a spot's texture with values above 1 is not converted", allowed="values <= 1")
    s = ctx.vec(m.get("uv_scale", 1.0), f"{key}.uv_scale", 2, allow_scalar=True)
    o = ctx.vec(m.get("uv_offset", 0.0), f"{key}.uv_offset", 2, allow_scalar=True)
    return Bitmap(str(m["file"]), data, s, raw, o, **_sampling(ctx, m, key))


def _parse_emitter(ctx: _Ctx, value, key: str, base_dir: Path):
    if not isinstance(value, dict) or "type" not in value:
        raise ctx.error(f"{key}.type", "missing required key", allowed=", ".join(EMITTER_TYPES))
    typ = value["type"]
    if typ == "point":
        e = ctx.mapping(value, key, required=("type", "position", "intensity"))
        return PointLight(
            ctx.vec(e["position"], f"{key}.position", 3),
            ctx.vec(e["intensity"], f"{key}.intensity", 3, allow_scalar=True, nonneg=True),
        )
    if typ == "spot":
        e = ctx.mapping(
            value,
            key,
            required=("type", "position", "intensity"),
            optional=("direction", "target", "cutoff_angle", "beam_width", "texture", "up"),
        )
        pos = ctx.vec(e["position"], f"{key}.position", 3)
        if ("direction" in e) == ("target" in e):
            raise ctx.error(f"{key}.direction", "give exactly one of direction and target")
        d = (
            np.asarray(ctx.vec(e["direction"], f"{key}.direction", 3))
            if "direction" in e
            else np.subtract(ctx.vec(e["target"], f"{key}.target", 3), pos)
        )
        if not np.linalg.norm(d) > 0:
            raise ctx.error(f"{key}.{'direction' if 'direction' in e else 'target'}", "the spot's axis is zero")
        cutoff = ctx.number(e.get("cutoff_angle", 20.0), f"{key}.cutoff_angle")
        if not 0 < cutoff <= 90:
            raise ctx.error(f"{key}.cutoff_angle", f"must be in (0, 90] degrees, got {cutoff!r}")
        beam = ctx.number(e.get("beam_width", cutoff * 0.75), f"{key}.beam_width")
        if not 0 <= beam < cutoff:
            raise ctx.error(f"{key}.beam_width", f"must be in [0, cutoff_angle = {cutoff}) degrees, got {beam!r}")
        d = d / np.linalg.norm(d)
        tex, x_axis = None, None
        if "texture" in e:
            tex = _light_texture(ctx, e["texture"], f"{key}.texture", base_dir)
            if "up" not in e:
                raise ctx.error(f"{key}.up", "a textured spot needs up (the direction its texture's v runs against)")
            x = np.cross(np.asarray(ctx.vec(e["up"], f"{key}.up", 3), np.float64), d)  # Mitsuba's look_at
            if not np.linalg.norm(x) > 1e-9:
                raise ctx.error(f"{key}.up", "up is parallel to the spot's axis")
            x_axis = tuple(float(v) for v in x / np.linalg.norm(x))
        return SpotLight(
            pos,
            tuple(float(x) for x in d),
            ctx.vec(e["intensity"], f"{key}.intensity", 3, allow_scalar=True, nonneg=True),
            cutoff,
            beam,
            texture=tex,
            x_axis=x_axis,
        )
    if typ == "projector":
        e = ctx.mapping(value, key, required=("type", "to_world", "fov"), optional=("irradiance", "scale"))
        m = _parse_transform(ctx, e["to_world"], f"{key}.to_world")
        r = m[:3, :3]
        if not np.allclose(r @ r.T, np.eye(3), atol=1e-6) or np.linalg.det(r) < 0:
            raise ctx.error(f"{key}.to_world", "a projector's to_world must be a rotation and a translation")
        fov = ctx.number(e["fov"], f"{key}.fov")
        if not 0 < fov < 180:
            raise ctx.error(f"{key}.fov", f"must be in (0, 180) degrees, got {fov!r}")
        irr = e.get("irradiance", 1.0)
        tex = None
        if isinstance(irr, dict):
            tex, irr = _light_texture(ctx, irr, f"{key}.irradiance", base_dir, emissive=True), 1.0
        return Projector(
            tuple(float(x) for x in m[:3, 3]),
            r,
            fov,
            ctx.vec(irr, f"{key}.irradiance", 3, allow_scalar=True, nonneg=True),
            tex,
            ctx.number(e.get("scale", 1.0), f"{key}.scale", nonneg=True),
        )
    if typ == "directional":
        e = ctx.mapping(value, key, required=("type", "direction", "irradiance"))
        d = np.asarray(ctx.vec(e["direction"], f"{key}.direction", 3))
        if not np.linalg.norm(d) > 0:
            raise ctx.error(f"{key}.direction", "the direction is zero")
        return DirectionalLight(
            tuple(float(x) for x in d / np.linalg.norm(d)),
            ctx.vec(e["irradiance"], f"{key}.irradiance", 3, allow_scalar=True, nonneg=True),
        )
    if typ == "constant":
        e = ctx.mapping(value, key, required=("type", "radiance"))
        return ConstantEnvironment(ctx.vec(e["radiance"], f"{key}.radiance", 3, allow_scalar=True, nonneg=True))
    if typ == "envmap":
        e = ctx.mapping(value, key, required=("type", "file"), optional=("scale", "to_world"))
        if not isinstance(e["file"], str):
            raise ctx.error(f"{key}.file", f"expected a file path, got {e['file']!r}")
        data = load_texture(ctx, Path(os.path.abspath(base_dir / e["file"])), f"{key}.file", exr_only=True)
        m = _parse_transform(ctx, e.get("to_world"), f"{key}.to_world")
        r = m[:3, :3]
        if not np.allclose(r @ r.T, np.eye(3), atol=1e-6) or np.linalg.det(r) < 0:
            raise ctx.error(f"{key}.to_world", "an environment map's to_world must be a rotation")
        return EnvironmentMap(e["file"], data, r, ctx.number(e.get("scale", 1.0), f"{key}.scale", nonneg=True))
    raise ctx.error(f"{key}.type", f"unknown emitter type {typ!r}", allowed=", ".join(EMITTER_TYPES))


def _parse_resolution(ctx: _Ctx, value, key: str) -> tuple[int, int]:
    if isinstance(value, numbers.Integral) and not isinstance(value, bool):
        value = [value, value]
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise ctx.error(key, f"expected [width, height] or one integer, got {value!r}")
    w = ctx.integer(value[0], f"{key}[0]", lo=1)
    h = ctx.integer(value[1], f"{key}[1]", lo=1)
    return w, h


def parse_scene(data, source: str, base_dir: Path, *, resolution=None, max_depth=None, rr_depth=None) -> Scene:
    """Build a Scene from parsed YAML ``data`` (errors name ``source`` and the key)."""
    ctx = _Ctx(source)
    d = ctx.mapping(
        data,
        "",
        required=("camera", "shapes"),
        optional=("name", "integrator", "materials", "emitters", "environment_index"),
    )
    cam = ctx.mapping(
        d["camera"],
        "camera",
        required=("origin", "target"),
        optional=(
            "type",
            "fov",
            "up",
            "fov_axis",
            "resolution",
            "aperture_radius",
            "focus_distance",
            "near_clip",
            "far_clip",
            "scale",
            "to_world",
        ),
    )
    kind = cam.get("type", "perspective")
    if kind not in CAMERA_TYPES:
        raise ctx.error("camera.type", f"unknown camera type {kind!r}", allowed=", ".join(CAMERA_TYPES))
    ortho_scale = (1.0, 1.0)
    if kind == "orthographic":
        for k in ("fov", "fov_axis"):
            if k in cam:
                raise ctx.error(
                    f"camera.{k}",
                    "an orthographic camera has no field of view",
                    allowed="scale: half the view's width and height in world units",
                )
        ortho_scale = ctx.vec(cam.get("scale", 1.0), "camera.scale", 2, allow_scalar=True)
        if not all(x > 0 for x in ortho_scale):
            raise ctx.error("camera.scale", f"must be positive, got {cam['scale']!r}")
        cam = {**cam, "fov": 90.0}  # unused by the orthographic projection
    elif "scale" in cam:
        raise ctx.error("camera.scale", "only an orthographic camera takes this key")
    elif "fov" not in cam:
        raise ctx.error("camera.fov", "missing required key")
    aperture = focus = 0.0
    if kind == "thinlens":
        for k in ("aperture_radius", "focus_distance"):
            if k not in cam:
                raise ctx.error(f"camera.{k}", "missing required key for type thinlens")
        aperture = ctx.number(cam["aperture_radius"], "camera.aperture_radius", positive=True)
        focus = ctx.number(cam["focus_distance"], "camera.focus_distance", positive=True)
    else:
        for k in ("aperture_radius", "focus_distance"):
            if k in cam:
                raise ctx.error(f"camera.{k}", "only a thinlens camera takes this key")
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
    near_clip = ctx.number(cam["near_clip"], "camera.near_clip", positive=True) if "near_clip" in cam else NEAR_CLIP
    far_clip = ctx.number(cam["far_clip"], "camera.far_clip", positive=True) if "far_clip" in cam else FAR_CLIP
    if not far_clip > near_clip:
        raise ctx.error("camera.far_clip", f"must be greater than near_clip ({near_clip}), got {far_clip}")
    to_world = None
    if "to_world" in cam:
        # a sensor's exact matrix (Mitsuba XML): it must be the camera origin/target/up give
        tw = cam["to_world"]
        flat = [ctx.number(x, f"camera.to_world[{i}]") for i, x in enumerate(tw)] if isinstance(tw, list) else []
        if len(flat) != 16:
            raise ctx.error("camera.to_world", "expected 16 numbers (a row-major 4x4 matrix)")
        mt = np.array(flat, np.float64).reshape(4, 4)
        r = mt[:3, :3] / np.linalg.norm(mt[:3, :3], axis=0)
        fwd = np.subtract(target, origin) / np.linalg.norm(np.subtract(target, origin))
        if not (
            np.allclose(mt[:3, 3], origin, atol=1e-6 * (1 + np.abs(origin).max()))
            and np.allclose(r[:, 2], fwd, atol=1e-6)
        ):
            raise ctx.error("camera.to_world", "does not place the camera at origin looking at target")
        to_world = tuple(flat)
    w, h = _parse_resolution(ctx, cam.get("resolution", [256, 256]), "camera.resolution")
    if resolution is not None:
        w, h = _parse_resolution(_Ctx("resolution override"), resolution, "resolution")

    integ = ctx.mapping(
        d.get("integrator", {}) or {},
        "integrator",
        optional=("type", "max_depth", "rr_depth", "emitter_samples", "bsdf_samples"),
    )
    itype = integ.get("type", "path")
    if itype not in ("path", "direct"):
        raise ctx.error("integrator.type", f"expected path or direct, got {itype!r}")
    n_em = ctx.integer(integ.get("emitter_samples", 1), "integrator.emitter_samples", lo=0)
    n_bsdf = ctx.integer(integ.get("bsdf_samples", 1), "integrator.bsdf_samples", lo=0)
    for k, n in (("emitter_samples", n_em), ("bsdf_samples", n_bsdf)):
        if itype != "direct" and n != 1:
            raise ctx.error(f"integrator.{k}", f"got {n}", allowed="1 (other counts with type direct)")
        if n > MAX_DIRECT_SAMPLES or n_em + n_bsdf == 0:
            raise ctx.error(
                f"integrator.{k}",
                f"got {n} (emitter_samples {n_em}, bsdf_samples {n_bsdf})",
                allowed=f"0 to {MAX_DIRECT_SAMPLES}, not both 0",
            )
    md = ctx.integer(integ.get("max_depth", 2 if itype == "direct" else 8), "integrator.max_depth", lo=-1)
    rr = ctx.integer(integ.get("rr_depth", 5), "integrator.rr_depth", lo=1)
    if itype == "direct" and md != 2:
        raise ctx.error("integrator.max_depth", f"the direct integrator traces paths of 2 segments, got {md}")
    if max_depth is not None:
        md = _Ctx("max_depth override").integer(max_depth, "max_depth", lo=-1)
        # an override asks for paths of that depth: Mitsuba's path integrator
        itype, n_em, n_bsdf = "path", 1, 1
    if rr_depth is not None:
        rr = _Ctx("rr_depth override").integer(rr_depth, "rr_depth", lo=1)
    if md == 0:
        raise ctx.error("integrator.max_depth", "must be -1 (unbounded) or >= 1, got 0")

    materials = {}
    mats = d.get("materials", {}) or {}
    if not isinstance(mats, dict):
        raise ctx.error("materials", "expected a mapping of name -> material")
    for mname, mval in mats.items():
        materials[str(mname)] = _parse_material(ctx, mval, f"materials.{mname}", base_dir)
    emitters_in = d.get("emitters", []) or []
    if not isinstance(emitters_in, list):
        raise ctx.error("emitters", "expected a list of emitters")
    emitters = [_parse_emitter(ctx, e, f"emitters[{i}]", base_dir) for i, e in enumerate(emitters_in)]
    delta = (PointLight, SpotLight, DirectionalLight, Projector)
    points = [e for e in emitters if isinstance(e, delta)]
    envs = [e for e in emitters if not isinstance(e, delta)]
    if len(envs) > 1:
        raise ctx.error("emitters", "at most one environment emitter (constant or envmap)")
    env_index = None
    if "environment_index" in d:  # the environment's place among the point lights
        env_index = ctx.integer(d["environment_index"], "environment_index", lo=0)
        if not envs or env_index > len(points):
            raise ctx.error(
                "environment_index",
                f"must be at most {len(points)} (the point lights) and needs an environment emitter",
            )

    shapes_in = d["shapes"]
    if not isinstance(shapes_in, list) or not shapes_in:
        raise ctx.error("shapes", "expected a non-empty list of shapes")
    shapes = [_parse_shape(ctx, s, f"shapes[{i}]", materials, base_dir, i) for i, s in enumerate(shapes_in)]
    if not any(s.emitter is not None and np.any(s.emitter > 0) for s in shapes) and not emitters:
        raise ctx.error(
            "shapes",
            "scene has no emitter with positive radiance "
            "(add emitter: {radiance: [r, g, b]} to a shape, or an emitters: list)",
        )
    name = d.get("name", Path(source).stem)
    if not isinstance(name, str):
        raise ctx.error("name", f"expected a string, got {name!r}")
    camera = Camera(
        origin=origin,
        target=target,
        up=up,
        fov=fov,
        fov_axis=fov_axis,
        width=w,
        height=h,
        kind=kind,
        aperture_radius=aperture,
        focus_distance=focus,
        near_clip=near_clip,
        far_clip=far_clip,
        ortho_scale=ortho_scale,
        to_world=to_world,
    )
    return Scene(
        name=name,
        source=source,
        camera=camera,
        shapes=shapes,
        integrator=Integrator(max_depth=md, rr_depth=rr, type=itype, emitter_samples=n_em, bsdf_samples=n_bsdf),
        point_lights=points,
        environment=envs[0] if envs else None,
        environment_index=env_index,
    )


def load_scene(name_or_path, resolution=None, max_depth=None, rr_depth=None) -> Scene:
    """Load a built-in scene by name, a YAML scene file or a Mitsuba 3 XML scene by path.

    Parameters
    ----------
    name_or_path : str or Path
        One of :func:`builtin_names`, a path to a ``.yaml`` file or to a Mitsuba
        ``.xml`` file (:mod:`harness.scenes.mitsuba_xml`).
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
            raise SceneError(
                f"no such scene file or built-in scene {text!r}",
                allowed="a .yaml or Mitsuba .xml path or one of " + ", ".join(builtin_names()),
            )
        if path.suffix.lower() == ".xml":
            from .mitsuba_xml import read_xml

            data, relocate = read_xml(path, source)
            try:
                scene = parse_scene(
                    data, source, path.parent, resolution=resolution, max_depth=max_depth, rr_depth=rr_depth
                )
            except SceneError as exc:
                raise relocate(exc) from None
            scene.xml_sha256 = hashlib.sha256(path.read_bytes()).hexdigest()
            from .mitsuba_xml import emitter_order

            scene.emitter_order = emitter_order(path, scene)
            return scene
    # size, nesting, node and alias limits before anything is built (harness.safeyaml)
    data, _ = load_bounded(path, SCENE_LIMITS, SceneError, source=source)
    return parse_scene(data, source, path.parent, resolution=resolution, max_depth=max_depth, rr_depth=rr_depth)
