"""Scene records shared by both renderers.

A :class:`Scene` is fully resolved: world-space triangle meshes, materials,
emitters, camera and integrator settings.  Both renderers read exactly these arrays
(the Mitsuba adapter builds Mitsuba meshes from them), so geometry is identical by
construction.

Conventions shared by both renderers
------------------------------------
- Triangle meshes are in world space; the shading normal is the face normal from
  the winding, ``normalize(cross(v1 - v0, v2 - v0))``, or where a mesh has vertex
  normals (``Shape.normals``) their interpolation.
- Diffuse and conductor BSDFs are two-sided (the normal is flipped toward the
  incoming ray, Mitsuba's ``twosided`` wrapper); ``dielectric`` is an interface whose
  outside is the side the face normal points to.  A diffuse, checkerboard, bitmap,
  (rough) conductor or (rough) plastic material with ``one_sided`` set is Mitsuba's
  BSDF without the wrapper: hit from the back (the side opposite the shading normal:
  the interpolated vertex normal where a mesh has them, else the face normal) it
  reflects nothing, and the path ends there.
- Area emitters are one-sided: they emit constant radiance on the side the shading
  normal points to, and nothing on the back.
- Pixels use a box filter: pixel ``(x, y)`` integrates film coordinates
  ``[x, x+1) x [y, y+1)``, with ``y`` down from the top row.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field

import numpy as np


def _sided(material, d: dict) -> dict:
    """``d`` with ``one_sided: true`` where the material is one-sided (only then, so that
    two-sided scenes keep their content hash)."""
    if getattr(material, "one_sided", False):
        d["one_sided"] = True
    return d


@dataclass(frozen=True)
class Diffuse:
    """Lambertian reflectance with a constant RGB albedo in [0, 1]."""

    albedo: tuple[float, float, float]
    type: str = field(default="diffuse", init=False)
    #: Mitsuba's BSDF without ``twosided``: black when hit from the back (see module docstring)
    one_sided: bool = field(default=False, kw_only=True)

    def to_dict(self) -> dict:
        return _sided(self, {"type": "diffuse", "albedo": list(self.albedo)})


@dataclass(frozen=True)
class Checkerboard:
    """Lambertian reflectance from Mitsuba 3's ``checkerboard`` texture.

    With ``(s, t) = (u * uv_scale[0] + uv_offset[0], v * uv_scale[1] + uv_offset[1])``
    (Mitsuba's ``to_uv``, a scale and a translation of u and v), the albedo is ``color0`` where ``frac(s) > 0.5`` and ``frac(t) > 0.5`` agree and
    ``color1`` where they differ (Mitsuba ``src/textures/checkerboard.cpp``).
    """

    color0: tuple[float, float, float]
    color1: tuple[float, float, float]
    uv_scale: tuple[float, float] = (1.0, 1.0)
    uv_offset: tuple[float, float] = (0.0, 0.0)
    type: str = field(default="checkerboard", init=False)
    #: Mitsuba's BSDF without ``twosided``: black when hit from the back (see module docstring)
    one_sided: bool = field(default=False, kw_only=True)

    def to_dict(self) -> dict:
        d = {
            "type": "checkerboard",
            "color0": list(self.color0),
            "color1": list(self.color1),
            "uv_scale": list(self.uv_scale),
        }
        if any(self.uv_offset):  # only when set: other scenes keep their content hash
            d["uv_offset"] = list(self.uv_offset)
        return _sided(self, d)

    def eval(self, uv: np.ndarray) -> np.ndarray:
        """Albedo (N, 3) float32 at texture coordinates ``uv`` (N, 2)."""
        st = np.asarray(uv, dtype=np.float32) * np.asarray(self.uv_scale, dtype=np.float32)
        if any(self.uv_offset):
            st = st + np.asarray(self.uv_offset, dtype=np.float32)
        mask = (st - np.floor(st)) > np.float32(0.5)
        same = mask[:, 0] == mask[:, 1]
        return np.where(same[:, None], np.asarray(self.color0, np.float32), np.asarray(self.color1, np.float32)).astype(
            np.float32
        )


#: a bitmap's ``wrap_mode`` values (Mitsuba 3's; the first is its default)
WRAP_MODES = ("repeat", "mirror", "clamp")
#: a bitmap's ``filter_type`` values (Mitsuba 3's; the first is its default)
FILTER_TYPES = ("bilinear", "nearest")


def wrap_texel(i: np.ndarray, n: int, mode: str) -> np.ndarray:
    """Integer texel indices ``i`` mapped into ``[0, n)`` by ``mode`` (see :class:`Bitmap`)."""
    if mode == "clamp":
        return np.clip(i, 0, n - 1)
    r = np.mod(i, n)  # floor modulo: in [0, n) for negative i too
    if mode == "mirror":
        return np.where(np.floor_divide(i, n) % 2 == 1, n - 1 - r, r)
    return r


@dataclass(frozen=True, eq=False)
class Bitmap:
    """Lambertian reflectance from Mitsuba 3's ``bitmap`` texture.

    ``data`` holds linear RGB (H, W, 3) float32, row 0 at ``v = 0`` (Mitsuba's
    orientation): 8-bit sRGB images are decoded with the exact sRGB curve per texel
    (as Mitsuba does unless ``raw``), EXR is taken as linear.  A lookup at
    ``(s, t) = uv * uv_scale + uv_offset``:

    - ``filter_type`` ``bilinear`` (Mitsuba's default) interpolates the texels whose
      centers are at ``((i + 0.5) / W, (j + 0.5) / H)``: the four around
      ``(x, y) = (s W - 1/2, t H - 1/2)``, weights in float64; ``nearest`` takes the
      texel ``(floor(s W), floor(t H))``, with ``s`` and ``s W`` rounded to float32
      as Mitsuba computes them (so a lookup on a texel border picks Mitsuba's texel).
    - ``wrap_mode`` maps each integer texel index ``i`` outside ``[0, W)`` (per axis,
      each bilinear neighbour on its own), as Dr.Jit's textures do: ``repeat``
      (Mitsuba's default) ``i mod W``; ``mirror`` ``i mod W`` in even periods
      ``floor(i / W)`` and ``W - 1 - (i mod W)`` in odd ones (the texture reflected
      about each border, the border texel repeated once); ``clamp`` the nearest index
      in ``[0, W - 1]``.
    """

    filename: str
    data: np.ndarray
    uv_scale: tuple[float, float] = (1.0, 1.0)
    raw: bool = False
    uv_offset: tuple[float, float] = (0.0, 0.0)
    type: str = field(default="bitmap", init=False)
    #: Mitsuba's BSDF without ``twosided``: black when hit from the back (see module docstring)
    one_sided: bool = field(default=False, kw_only=True)
    #: one of :data:`WRAP_MODES`
    wrap_mode: str = field(default="repeat", kw_only=True)
    #: one of :data:`FILTER_TYPES`
    filter_type: str = field(default="bilinear", kw_only=True)

    def __post_init__(self):
        if self.wrap_mode not in WRAP_MODES:
            raise ValueError(f"bitmap {self.filename}: wrap_mode {self.wrap_mode!r} (allowed: {', '.join(WRAP_MODES)})")
        if self.filter_type not in FILTER_TYPES:
            raise ValueError(
                f"bitmap {self.filename}: filter_type {self.filter_type!r} (allowed: {', '.join(FILTER_TYPES)})"
            )

    def to_dict(self) -> dict:
        digest = hashlib.sha256(np.ascontiguousarray(self.data, "<f4").tobytes()).hexdigest()
        d = {
            "type": "bitmap",
            "filename": self.filename,
            "uv_scale": list(self.uv_scale),
            "raw": self.raw,
            "shape": list(self.data.shape),
            "sha256": digest,
        }
        if any(self.uv_offset):  # only when set: other scenes keep their content hash
            d["uv_offset"] = list(self.uv_offset)
        if self.wrap_mode != "repeat":  # likewise
            d["wrap_mode"] = self.wrap_mode
        if self.filter_type != "bilinear":
            d["filter_type"] = self.filter_type
        return _sided(self, d)

    def eval(self, uv: np.ndarray) -> np.ndarray:
        """Albedo (N, 3) float32 at texture coordinates ``uv`` (N, 2)."""
        h, w = self.data.shape[:2]
        d = self.data
        uv = np.asarray(uv)
        if self.filter_type == "nearest":
            # Mitsuba's float32: s = fma(u, scale, offset), then s W (no half-texel shift)
            sc = np.asarray(self.uv_scale, np.float32).astype(np.float64)
            of = np.asarray(self.uv_offset, np.float32).astype(np.float64)
            st = (uv.astype(np.float32).astype(np.float64) * sc + of).astype(np.float32)
            xi = wrap_texel(np.floor(st[:, 0] * np.float32(w)).astype(np.int64), w, self.wrap_mode)
            yi = wrap_texel(np.floor(st[:, 1] * np.float32(h)).astype(np.int64), h, self.wrap_mode)
            return np.array(d[yi, xi], np.float32)
        st = np.asarray(uv, dtype=np.float64) * np.asarray(self.uv_scale, dtype=np.float64)
        st = st + np.asarray(self.uv_offset, dtype=np.float64)
        x = st[:, 0] * w - 0.5
        y = st[:, 1] * h - 0.5
        x0, y0 = np.floor(x), np.floor(y)
        fx, fy = (x - x0)[:, None], (y - y0)[:, None]
        x0, y0 = x0.astype(np.int64), y0.astype(np.int64)
        xi, yi = wrap_texel(x0, w, self.wrap_mode), wrap_texel(y0, h, self.wrap_mode)
        xj, yj = wrap_texel(x0 + 1, w, self.wrap_mode), wrap_texel(y0 + 1, h, self.wrap_mode)
        top = d[yi, xi] * (1 - fx) + d[yi, xj] * fx
        bot = d[yj, xi] * (1 - fx) + d[yj, xj] * fx
        return (top * (1 - fy) + bot * fy).astype(np.float32)


@dataclass(frozen=True)
class MeshAttribute:
    """Mitsuba 3's ``mesh_attribute`` texture: the hit shape's attribute ``name`` times ``scale``.

    ``vertex_*`` attributes (:attr:`Shape.attributes`, (V, C) float32) are interpolated
    with the hit's barycentrics (``v0 b0 + v1 b1 + v2 b2``), ``face_*`` attributes (F, C)
    are constant per triangle (Mitsuba ``src/textures/mesh_attribute.cpp``, the mesh's
    ``interpolate_attribute``).  One channel gives grey, three give RGB; as a scalar
    (a roughness) only a one-channel attribute is allowed, as in Mitsuba.
    """

    name: str
    scale: float = 1.0
    type: str = field(default="mesh_attribute", init=False)
    #: Mitsuba's BSDF without ``twosided``: black when hit from the back (see module docstring)
    one_sided: bool = field(default=False, kw_only=True)

    def to_dict(self) -> dict:
        d = {"type": "mesh_attribute", "name": self.name}
        if self.scale != 1.0:
            d["scale"] = float(self.scale)
        return _sided(self, d)


#: the textures a material parameter can take (a spec record in place of a value)
TEXTURES = (Checkerboard, Bitmap, MeshAttribute)


def is_texture(value) -> bool:
    """Whether a material parameter is a texture (else a number or an RGB value)."""
    return isinstance(value, TEXTURES)


def texture_dict(tex) -> dict:
    """The spec dict of a texture nested in a material parameter (its own ``one_sided`` dropped)."""
    d = tex.to_dict()
    d.pop("one_sided", None)
    return d


def _color_mean(c) -> np.float32:
    """Mitsuba's ``mean()`` of a constant colour (RGB variants): the value itself where
    the three channels are equal (a ``<float>`` is a uniform texture), else their mean."""
    c = np.asarray(c, np.float32)
    if c[0] == c[1] == c[2]:
        return c[0]
    return np.float32((c[0] + c[1] + c[2]) / np.float32(3))


def texture_mean(tex) -> np.float32:
    """Mitsuba's ``Texture::mean()`` (RGB variants), in float32.

    A checkerboard: the mean of its two colours' means; a bitmap: the mean of its
    texels' luminance (0.212671 r + 0.715160 g + 0.072169 b), summed texel by texel in
    float32 as ``bitmap.cpp`` accumulates it.  A mesh attribute has no mean of its
    own in Mitsuba (the base class's, which throws): refused where one is needed.
    """
    if isinstance(tex, Checkerboard):
        return np.float32(np.float32(0.5) * (_color_mean(tex.color0) + _color_mean(tex.color1)))
    if isinstance(tex, Bitmap):
        d = np.asarray(tex.data, np.float32).reshape(-1, 3)
        lum = d[:, 0] * np.float32(0.212671) + d[:, 1] * np.float32(0.715160) + d[:, 2] * np.float32(0.072169)
        return np.float32(np.cumsum(lum, dtype=np.float32)[-1] / np.float32(len(lum)))
    raise TypeError(f"no mean of a {type(tex).__name__} texture")


def _scalar_param(value):
    """A scalar material parameter for ``to_dict``: a number, or a texture's dict."""
    return texture_dict(value) if is_texture(value) else float(value)


def value_mean(value) -> np.float32:
    """Mitsuba's ``mean()`` of a material parameter: a texture's, or an RGB value's."""
    if is_texture(value):
        return texture_mean(value)
    return np.mean(np.asarray(value, np.float32), dtype=np.float32)


@dataclass(frozen=True)
class Conductor:
    """Mitsuba 3's smooth ``conductor``: mirror reflection weighted by the exact
    conductor Fresnel term with complex IOR ``eta + i k`` (RGB)."""

    eta: tuple[float, float, float] = (0.0, 0.0, 0.0)
    k: tuple[float, float, float] = (1.0, 1.0, 1.0)
    type: str = field(default="conductor", init=False)
    #: Mitsuba's BSDF without ``twosided``: black when hit from the back (see module docstring)
    one_sided: bool = field(default=False, kw_only=True)

    def to_dict(self) -> dict:
        return _sided(self, {"type": "conductor", "eta": list(self.eta), "k": list(self.k)})


#: microfacet distributions of the rough materials (Mitsuba's names)
MICROFACET_DISTRIBUTIONS = ("beckmann", "ggx")


@dataclass(frozen=True)
class RoughConductor:
    """Mitsuba 3's ``roughconductor``: a microfacet reflector with the exact conductor
    Fresnel term, Smith's separable shadowing-masking and (``sample_visible``)
    visible-normal sampling.

    ``distribution``: ``ggx`` (this format's default) or ``beckmann`` (Mitsuba's
    default, which its XML import writes out).  Roughness ``alpha``, or anisotropic
    with ``alpha_v`` set: ``alpha`` is then ``alpha_u`` (along the shading frame's
    tangent, Mitsuba's dp/du direction) and ``alpha_v`` along the bitangent.  Either
    may be a texture (:data:`TEXTURES`): Mitsuba builds the microfacet distribution per
    hit from the texture's scalar value there (``eval_1``: a checkerboard's colour
    value, a bitmap's luminance, a one-channel mesh attribute), clamped to >= 1e-4.
    """

    alpha: float = 0.1
    eta: tuple[float, float, float] = (0.0, 0.0, 0.0)
    k: tuple[float, float, float] = (1.0, 1.0, 1.0)
    distribution: str = "ggx"
    alpha_v: float | None = None
    sample_visible: bool = True
    type: str = field(default="roughconductor", init=False)
    #: Mitsuba's BSDF without ``twosided``: black when hit from the back (see module docstring)
    one_sided: bool = field(default=False, kw_only=True)

    @property
    def alpha_u(self):
        return self.alpha if is_texture(self.alpha) else float(self.alpha)

    @property
    def anisotropic(self) -> bool:
        return self.alpha_v is not None and self.alpha_v != self.alpha

    @property
    def textured(self) -> bool:
        """Whether a roughness is a texture (evaluated per hit, as Mitsuba's ``eval_1``)."""
        return is_texture(self.alpha) or is_texture(self.alpha_v)

    def to_dict(self) -> dict:
        d = {"type": "roughconductor", "alpha": _scalar_param(self.alpha), "eta": list(self.eta), "k": list(self.k)}
        # keys only where they differ from the defaults: other scenes keep their content hash
        if self.distribution != "ggx":
            d["distribution"] = self.distribution
        if self.alpha_v is not None:
            d["alpha_v"] = _scalar_param(self.alpha_v)
        if not self.sample_visible:
            d["sample_visible"] = False
        return _sided(self, d)


@dataclass(frozen=True)
class Dielectric:
    """Mitsuba 3's smooth ``dielectric``: Fresnel-weighted choice between specular
    reflection and refraction; ``int_ior`` inside (against the face normal), ``ext_ior`` outside."""

    int_ior: float = 1.5046
    ext_ior: float = 1.000277
    type: str = field(default="dielectric", init=False)

    def to_dict(self) -> dict:
        return {"type": "dielectric", "int_ior": float(self.int_ior), "ext_ior": float(self.ext_ior)}


@dataclass(frozen=True)
class ThinDielectric:
    """Mitsuba 3's ``thindielectric``: a thin slab of relative IOR ``int_ior / ext_ior``.

    Light is reflected (delta) with the slab's total reflectance ``R' = 2R / (1 + R)``
    (R the interface's Fresnel reflectance, all internal bounces summed) or passes
    straight through with ``1 - R'`` (Mitsuba's null transmission: no refraction).
    ``specular_reflectance`` / ``specular_transmittance`` scale the two lobes.
    """

    int_ior: float = 1.5046
    ext_ior: float = 1.000277
    specular_reflectance: tuple[float, float, float] = (1.0, 1.0, 1.0)
    specular_transmittance: tuple[float, float, float] = (1.0, 1.0, 1.0)
    type: str = field(default="thindielectric", init=False)

    def to_dict(self) -> dict:
        return {
            "type": self.type,
            "int_ior": float(self.int_ior),
            "ext_ior": float(self.ext_ior),
            "specular_reflectance": list(self.specular_reflectance),
            "specular_transmittance": list(self.specular_transmittance),
        }


@dataclass(frozen=True)
class RoughDielectric:
    """Mitsuba 3's ``roughdielectric``: a microfacet interface (Walter et al. 2007) whose
    outside is the side the face normal points to; reflection and refraction through
    a sampled microfacet normal, chosen by its Fresnel term.

    ``distribution`` ``beckmann`` (Mitsuba's default) or ``ggx``; ``alpha``, or
    anisotropic with ``alpha_v`` (``alpha`` is then ``alpha_u``), oriented in Mitsuba's
    shading frame; ``sample_visible`` as Mitsuba (where off, sampling widens the lobe by
    ``1.2 - 0.2 sqrt|cos theta_i|``, Walter et al.'s trick).  ``alpha`` and ``alpha_v``
    may be textures, as :class:`RoughConductor`'s.
    """

    alpha: float = 0.1
    int_ior: float = 1.5046
    ext_ior: float = 1.000277
    distribution: str = "beckmann"
    alpha_v: float | None = None
    sample_visible: bool = True
    specular_reflectance: tuple[float, float, float] = (1.0, 1.0, 1.0)
    specular_transmittance: tuple[float, float, float] = (1.0, 1.0, 1.0)
    type: str = field(default="roughdielectric", init=False)

    @property
    def textured(self) -> bool:
        """Whether a roughness is a texture (see :class:`RoughConductor`)."""
        return is_texture(self.alpha) or is_texture(self.alpha_v)

    def to_dict(self) -> dict:
        d = {
            "type": self.type,
            "alpha": _scalar_param(self.alpha),
            "int_ior": float(self.int_ior),
            "ext_ior": float(self.ext_ior),
            "distribution": self.distribution,
            "sample_visible": bool(self.sample_visible),
            "specular_reflectance": list(self.specular_reflectance),
            "specular_transmittance": list(self.specular_transmittance),
        }
        if self.alpha_v is not None:
            d["alpha_v"] = _scalar_param(self.alpha_v)
        return d


@dataclass(frozen=True, eq=False)
class Mask:
    """Mitsuba 3's ``mask`` around a diffuse base (``bsdf``: diffuse, checkerboard or bitmap).

    With probability ``1 - opacity`` light passes straight through (Mitsuba's null
    transmission, a delta event that counts as a path vertex); otherwise the base
    scatters; the base's value and density are scaled by the opacity.  ``opacity`` is a
    number in [0, 1] or, with ``opacity_texture`` (a :class:`Bitmap`), the luminance of
    that texture at the hit (Mitsuba's ``eval_1``).  Shadow rays are blocked by the
    surface whatever its opacity, as in Mitsuba's ``path`` integrator.  As there, a
    path whose every vertex so far passed straight through (no environment, no emitter
    met) counts 0, light samples taken at those vertices included (``valid_ray``; at
    the last vertex, where Mitsuba's vectorized variants still draw the mask's choice,
    the tracer weights the path by the opacity there).
    """

    bsdf: Diffuse | Checkerboard | Bitmap
    opacity: float = 0.5
    opacity_texture: Bitmap | None = None
    type: str = field(default="mask", init=False)

    @property
    def albedo(self):
        return getattr(self.bsdf, "albedo", (0.0, 0.0, 0.0))

    def to_dict(self) -> dict:
        return {
            "type": "mask",
            "bsdf": self.bsdf.to_dict(),
            "opacity": self.opacity_texture.to_dict() if self.opacity_texture is not None else float(self.opacity),
        }


#: the BSDFs a normal or bump map may wrap (the tracer perturbs their shading frame)
PERTURBABLE = ("diffuse", "checkerboard", "bitmap", "roughconductor", "plastic", "roughplastic")


@dataclass(frozen=True, eq=False)
class NormalMap:
    """Mitsuba 3's ``normalmap`` around an opaque BSDF (``bsdf``: diffuse, checkerboard,
    bitmap, roughconductor, plastic or roughplastic).

    The tangent-space normal is ``2 c - 1`` of the raw RGB ``normalmap`` texture (a
    :class:`Bitmap` with ``raw``) at the hit, or of the constant ``value`` where there is
    none (Mitsuba's ``rawconstant``), relative to Mitsuba's shading frame (s along
    dp/du, n the shading normal).  Where the incident direction lies below the
    perturbed normal, its tangential part is mirrored (``flip_invalid_normals``); a
    direction on different sides of the shading and the perturbed normal gets nothing,
    and the value is scaled by Estevez et al.'s shadow-terminator term
    (``use_shadowing_function``), as ``src/bsdfs/normalmap.cpp``.  A two-sided ``bsdf``
    is Mitsuba's ``twosided`` around the normal-mapped one-sided BSDF.
    """

    bsdf: Material
    normalmap: Bitmap | None = None
    value: tuple[float, float, float] = (0.5, 0.5, 1.0)
    type: str = field(default="normalmap", init=False)

    @property
    def one_sided(self) -> bool:
        return bool(getattr(self.bsdf, "one_sided", False))

    def to_dict(self) -> dict:
        return {
            "type": "normalmap",
            "bsdf": self.bsdf.to_dict(),
            "normalmap": self.normalmap.to_dict() if self.normalmap is not None else list(self.value),
        }


@dataclass(frozen=True, eq=False)
class BumpMap:
    """Mitsuba 3's ``bumpmap`` around an opaque BSDF (as :class:`NormalMap`'s).

    ``height``: a :class:`Bitmap` whose luminance, times ``scale``, displaces the
    surface along the shading normal; the shading frame comes from dp/du and dp/dv
    perturbed by the gradient of the bilinear interpolant (Mitsuba's ``eval_1_grad``),
    as ``src/bsdfs/bumpmap.cpp`` builds it (including where that code mixes the world
    dp/du into the local frame's tangent), with the same invalid-normal flip and
    shadow-terminator term.
    """

    bsdf: Material
    height: Bitmap
    scale: float = 1.0
    type: str = field(default="bumpmap", init=False)

    @property
    def one_sided(self) -> bool:
        return bool(getattr(self.bsdf, "one_sided", False))

    def to_dict(self) -> dict:
        return {"type": "bumpmap", "bsdf": self.bsdf.to_dict(), "height": self.height.to_dict(), "scale": self.scale}


#: Mitsuba's named IORs of the plastics' defaults ("polypropylene", "air")
POLYPROPYLENE_IOR = 1.49
AIR_IOR = 1.000277


@dataclass(frozen=True)
class Plastic:
    """Mitsuba 3's ``plastic``: a diffuse base (``diffuse_reflectance``) under a smooth
    dielectric coating of relative IOR ``int_ior / ext_ior``.

    ``diffuse_reflectance`` is an RGB value or a texture (:class:`Checkerboard`,
    :class:`Bitmap`, :class:`MeshAttribute`) evaluated at the hit; the lobe-sampling
    weight uses the texture's Mitsuba ``mean()`` (:func:`texture_mean`).

    A delta specular lobe weighted by the Fresnel reflectance (times
    ``specular_reflectance``) and a diffuse lobe with the coating's transmission in
    and out and its internal reflections (``fresnel_diffuse_reflectance(1 / eta)``; with
    ``nonlinear`` the albedo-dependent series of Mitsuba).  Two-sided here, like
    the other opaque materials.
    """

    diffuse_reflectance: tuple[float, float, float] = (0.5, 0.5, 0.5)
    specular_reflectance: tuple[float, float, float] = (1.0, 1.0, 1.0)
    int_ior: float = POLYPROPYLENE_IOR
    ext_ior: float = AIR_IOR
    nonlinear: bool = False
    type: str = field(default="plastic", init=False)
    #: Mitsuba's BSDF without ``twosided``: black when hit from the back (see module docstring)
    one_sided: bool = field(default=False, kw_only=True)

    @property
    def albedo(self) -> tuple[float, float, float]:
        """The diffuse base (the tracer's per-triangle albedo table; 0 where it is a texture)."""
        if is_texture(self.diffuse_reflectance):
            return (0.0, 0.0, 0.0)
        return self.diffuse_reflectance

    def to_dict(self) -> dict:
        dr = self.diffuse_reflectance
        return _sided(
            self,
            {
                "type": self.type,
                "diffuse_reflectance": texture_dict(dr) if is_texture(dr) else list(dr),
                "specular_reflectance": list(self.specular_reflectance),
                "int_ior": float(self.int_ior),
                "ext_ior": float(self.ext_ior),
                "nonlinear": bool(self.nonlinear),
            },
        )


@dataclass(frozen=True)
class RoughPlastic(Plastic):
    """Mitsuba 3's ``roughplastic``: :class:`Plastic` with a microfacet coating of
    isotropic roughness ``alpha`` (``distribution`` ``beckmann``, Mitsuba's default, or
    ``ggx``).  The coating's external transmittance (a 64-entry table over the
    incident cosine) and its internal diffuse reflectance are the integrals Mitsuba
    precomputes over visible normals (Gauss-Legendre quadrature, 32^2 / 128^2 nodes).
    """

    alpha: float = 0.1
    distribution: str = "beckmann"
    sample_visible: bool = True
    type: str = field(default="roughplastic", init=False)

    def to_dict(self) -> dict:
        return {
            **super().to_dict(),
            "alpha": float(self.alpha),
            "distribution": self.distribution,
            "sample_visible": bool(self.sample_visible),
        }


#: the diffuse materials: a :class:`Blend` of two of them is exactly a diffuse BSDF with
#: the blended reflectance (textures allowed)
BLENDABLE = ("diffuse", "checkerboard", "bitmap", "mesh_attribute")
#: the opaque reflectors a :class:`Blend` may mix otherwise (parameters untextured)
BLEND_CHILDREN = ("diffuse", "conductor", "roughconductor", "plastic", "roughplastic")
#: what :func:`blend_refusal` allows
BLEND_ALLOWED = (
    "two diffuse children (reflectance an RGB value, checkerboard, bitmap or mesh_attribute), "
    "or two of diffuse, conductor, roughconductor, plastic, roughplastic with untextured parameters"
)


def blend_refusal(types, textured=(False, False)) -> str | None:
    """Why a ``blendbsdf`` of children of these spec ``types`` (``textured``: whether each
    reads a texture) is not rendered, or None."""
    if all(t in BLENDABLE for t in types):
        return None
    if not all(t in BLEND_CHILDREN or t in BLENDABLE for t in types):
        return f"blendbsdf: children {' + '.join(types)} are not supported"
    for t, tx in zip(types, textured):
        if tx or t not in BLEND_CHILDREN:  # a texture, or a diffuse one
            return f"blendbsdf: a textured {t} child is supported only beside another diffuse one"
    return None


def material_textured(material) -> bool:
    """Whether a material reads a texture (is one, or has a textured parameter)."""
    if is_texture(material):
        return True
    if getattr(material, "type", None) in ("plastic", "roughplastic"):
        return is_texture(material.diffuse_reflectance)
    return bool(getattr(material, "textured", False))


@dataclass(frozen=True, eq=False)
class Blend:
    """Mitsuba 3's ``blendbsdf``: ``(1 - w) f_0 + w f_1`` with ``w`` the ``weight`` (a
    number in [0, 1] or a texture read with Mitsuba's ``eval_1`` and clipped to [0, 1]
    per hit, ``src/bsdfs/blendbsdf.cpp``).  Both children have the same sidedness.

    Mitsuba's ``sample`` picks ``bsdf_1`` where the lobe sample is ``<= w`` (else
    ``bsdf_0``) and returns the mixture's density and value; ``eval`` and ``pdf`` are the
    weighted sums.  Where both children are diffuse (:data:`BLENDABLE`, textures allowed)
    the blend is exactly a diffuse BSDF whose reflectance is ``(1 - w) r_0 + w r_1``
    (a diffuse child ignores the lobe sample, so even the sample dimensions read are
    the same), which is how the tracer renders it.  Otherwise the children are two of
    :data:`BLEND_CHILDREN` with untextured parameters, which the tracer mixes as the
    plugin does (``kernels.blend_sample``).
    """

    weight: float | Checkerboard | Bitmap | MeshAttribute
    bsdf_0: Material
    bsdf_1: Material
    type: str = field(default="blendbsdf", init=False)

    @property
    def one_sided(self) -> bool:
        return bool(getattr(self.bsdf_0, "one_sided", False))

    @property
    def albedo(self) -> tuple[float, float, float]:
        """The blended reflectance where nothing is textured (float32, Mitsuba's
        ``r_0 (1 - w) + r_1 w``), else 0 (the tracer's texture slot gives it per hit)."""
        if self.textured or not self.diffuse_only:
            return (0.0, 0.0, 0.0)
        w = np.clip(np.float32(self.weight), np.float32(0), np.float32(1))
        r = (
            np.asarray(self.bsdf_0.albedo, np.float32) * (np.float32(1) - w)
            + np.asarray(self.bsdf_1.albedo, np.float32) * w
        )
        return tuple(float(x) for x in r.astype(np.float32))

    @property
    def textured(self) -> bool:
        return is_texture(self.weight) or is_texture(self.bsdf_0) or is_texture(self.bsdf_1)

    @property
    def diffuse_only(self) -> bool:
        """Both children diffuse: the blend is a diffuse BSDF (:attr:`albedo`)."""
        return self.bsdf_0.type in BLENDABLE and self.bsdf_1.type in BLENDABLE

    def to_dict(self) -> dict:
        return {
            "type": "blendbsdf",
            "weight": _scalar_param(self.weight),
            "bsdf_0": self.bsdf_0.to_dict(),
            "bsdf_1": self.bsdf_1.to_dict(),
        }


Material = (
    Diffuse
    | Checkerboard
    | Bitmap
    | MeshAttribute
    | Conductor
    | RoughConductor
    | Dielectric
    | ThinDielectric
    | RoughDielectric
    | Plastic
    | RoughPlastic
    | Mask
    | NormalMap
    | BumpMap
    | Blend
)


@dataclass(frozen=True)
class PointLight:
    """Mitsuba 3's ``point`` emitter: radiant ``intensity`` (RGB, W/sr) at ``position``."""

    position: tuple[float, float, float]
    intensity: tuple[float, float, float]
    type: str = field(default="point", init=False)

    def to_dict(self) -> dict:
        return {"type": "point", "position": list(self.position), "intensity": list(self.intensity)}


@dataclass(frozen=True)
class SpotLight:
    """Mitsuba 3's ``spot`` emitter: radiant ``intensity`` (RGB, W/sr) at ``position``
    toward unit ``direction``, full inside ``beam_width`` degrees of the axis, falling
    linearly in angle to 0 at ``cutoff_angle`` (Mitsuba's defaults: 20 and 3/4 of it)."""

    position: tuple[float, float, float]
    direction: tuple[float, float, float]
    intensity: tuple[float, float, float]
    cutoff_angle: float = 20.0
    beam_width: float = 15.0
    #: Mitsuba's ``texture``: a :class:`Bitmap` multiplying the intensity, looked up at
    #: ``uv = 1/2 + (x, y) / (2 z tan(cutoff_angle))`` for the direction (x, y, z) in the
    #: light's frame (``x_axis``, ``direction x x_axis``, ``direction``)
    texture: Bitmap | None = None
    #: the frame's unit x axis (Mitsuba's ``to_world`` first column), orthogonal to
    #: ``direction``; set with ``texture``
    x_axis: tuple[float, float, float] | None = None
    type: str = field(default="spot", init=False)

    def frame(self) -> np.ndarray:
        """(3, 3) float64 rotation whose columns are the light frame's x, y, z axes."""
        z = np.asarray(self.direction, np.float64)
        x = np.asarray(self.x_axis, np.float64)
        return np.stack([x, np.cross(z, x), z], axis=1)

    def to_dict(self) -> dict:
        d = {
            "type": "spot",
            "position": list(self.position),
            "direction": list(self.direction),
            "intensity": list(self.intensity),
            "cutoff_angle": float(self.cutoff_angle),
            "beam_width": float(self.beam_width),
        }
        if self.texture is not None:  # only when set: other scenes keep their content hash
            d["texture"] = self.texture.to_dict()
            d["x_axis"] = list(self.x_axis)
        return d


@dataclass(frozen=True, eq=False)
class Projector:
    """Mitsuba 3's ``projector`` emitter: a pinhole at ``position`` projecting the
    ``texture`` (a :class:`Bitmap`; else the constant RGB ``irradiance``) times
    ``scale`` along its frame's +z, ``fov`` degrees wide along the frame's x axis.

    ``to_world``: (3, 3) rotation, columns the frame's x, y, z axes.  A point ``p``
    with ``(x, y, z) = to_world^T (p - position)``, ``z > 0``, is lit at
    ``uv = (1/2 - x cot / (2 z), 1/2 - a y cot / (2 z))`` (``cot`` of half the fov,
    ``a`` the texture's width / height, 1 for a constant) inside [0, 1]^2, with the
    value ``irradiance(uv) pi scale / (z^2 cos)``, ``cos`` between the frame's z and
    the direction from the light to ``p`` (Mitsuba's ``sample_direction``).
    """

    position: tuple[float, float, float]
    to_world: np.ndarray
    fov: float
    irradiance: tuple[float, float, float] = (1.0, 1.0, 1.0)
    texture: Bitmap | None = None
    scale: float = 1.0
    type: str = field(default="projector", init=False)

    def aspect(self) -> float:
        return 1.0 if self.texture is None else self.texture.data.shape[1] / self.texture.data.shape[0]

    def to_dict(self) -> dict:
        d = {
            "type": "projector",
            "position": list(self.position),
            "to_world": np.asarray(self.to_world, float).round(12).tolist(),
            "fov": float(self.fov),
            "irradiance": list(self.irradiance),
            "scale": float(self.scale),
        }
        if self.texture is not None:
            d["texture"] = self.texture.to_dict()
        return d


@dataclass(frozen=True)
class DirectionalLight:
    """Mitsuba 3's ``directional`` emitter: ``irradiance`` (RGB, W/m^2) arriving along
    the unit ``direction`` the light travels (from infinitely far)."""

    direction: tuple[float, float, float]
    irradiance: tuple[float, float, float]
    type: str = field(default="directional", init=False)

    def to_dict(self) -> dict:
        return {"type": "directional", "direction": list(self.direction), "irradiance": list(self.irradiance)}


#: the delta emitters (``Scene.point_lights``)
DeltaLight = PointLight | SpotLight | DirectionalLight | Projector


@dataclass(frozen=True)
class ConstantEnvironment:
    """Mitsuba 3's ``constant`` emitter: the same ``radiance`` from every direction."""

    radiance: tuple[float, float, float]
    type: str = field(default="constant", init=False)

    def to_dict(self) -> dict:
        return {"type": "constant", "radiance": list(self.radiance)}


@dataclass(frozen=True, eq=False)
class EnvironmentMap:
    """Mitsuba 3's ``envmap``: a lat-long RGB image (linear, (H, W, 3) float32) times ``scale``.

    A world direction ``d`` is looked up at ``v = R^-1 d`` (``R`` = ``to_world``'s
    rotation): ``u = atan2(v_x, -v_z) / 2 pi`` (periodic), ``t = acos(v_y) / pi``;
    bilinear over texel ``x = u W - 1/2`` (columns wrap) and ``y = t (H - 1)``
    (rows clamp), as Mitsuba 3.9's ``envmap`` evaluates it.
    """

    filename: str
    data: np.ndarray
    to_world: np.ndarray  # (3, 3) float64 rotation
    scale: float = 1.0
    type: str = field(default="envmap", init=False)

    def to_dict(self) -> dict:
        digest = hashlib.sha256(np.ascontiguousarray(self.data, "<f4").tobytes()).hexdigest()
        return {
            "type": "envmap",
            "filename": self.filename,
            "scale": float(self.scale),
            "to_world": np.asarray(self.to_world, float).round(12).tolist(),
            "shape": list(self.data.shape),
            "sha256": digest,
        }

    def eval(self, d: np.ndarray) -> np.ndarray:
        """Radiance (N, 3) float64 arriving from world directions ``d`` (N, 3) (unit)."""
        v = np.asarray(d, np.float64) @ np.asarray(self.to_world, np.float64)  # R^T d = R^-1 d
        h, w = self.data.shape[:2]
        u = np.arctan2(v[:, 0], -v[:, 2]) / (2 * np.pi)
        u -= np.floor(u)
        t = np.arccos(np.clip(v[:, 1], -1, 1)) / np.pi
        x = u * w - 0.5
        y = t * (h - 1)
        x0 = np.floor(x)
        y0 = np.minimum(np.floor(y), h - 2)
        fx, fy = (x - x0)[:, None], (y - y0)[:, None]
        xi = x0.astype(np.int64) % w
        xj = (xi + 1) % w
        yi = y0.astype(np.int64)
        dd = self.data.astype(np.float64)
        top = dd[yi, xi] * (1 - fx) + dd[yi, xj] * fx
        bot = dd[yi + 1, xi] * (1 - fx) + dd[yi + 1, xj] * fx
        return (top * (1 - fy) + bot * fy) * self.scale


Environment = ConstantEnvironment | EnvironmentMap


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
    material : one of the ``Material`` records
    emitter : float32 (3,) RGB radiance, or None
    normals : float32 (V, 3) unit world-space vertex normals, or None
        Smooth shading as Mitsuba's meshes do it: the shading normal at a hit is the
        normalized barycentric interpolation of the corners' normals, for every
        material: a dielectric's inside and outside are the sides of the interpolated
        normal, and an area emitter emits on its side (Mitsuba's area emitter and mesh
        sampling); the face normal (:attr:`face_normals`) still decides ray offsets.
        None: face normals shade.
    attributes : dict or None
        Mitsuba's mesh attributes the ``mesh_attribute`` texture reads: ``vertex_NAME``
        (V, C) or ``face_NAME`` (F, C) float32 arrays, C = 1 or 3 (a PLY file's extra
        vertex and face properties, as Mitsuba's ``ply`` plugin names them).
    """

    name: str
    vertices: np.ndarray
    faces: np.ndarray
    uv: np.ndarray | None
    material: Material
    emitter: np.ndarray | None = None
    normals: np.ndarray | None = None
    attributes: dict | None = None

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
        d = {
            "name": self.name,
            "material": self.material.to_dict(),
            "emitter": None if self.emitter is None else [float(x) for x in self.emitter],
            "num_vertices": int(len(self.vertices)),
            "num_faces": int(len(self.faces)),
        }
        if arrays:
            d["vertices"] = self.vertices.tolist()
            d["faces"] = self.faces.tolist()
            d["uv"] = None if self.uv is None else self.uv.tolist()
        if self.normals is not None:  # only when present, so other scenes keep their content hash
            d["vertex_normals"] = True
            if arrays:
                d["normals"] = self.normals.tolist()
        if self.attributes:  # only when present, so other scenes keep their content hash
            d["attributes"] = {k: list(np.shape(a)) for k, a in sorted(self.attributes.items())}
            if arrays:
                d["attribute_values"] = {k: np.asarray(a).tolist() for k, a in sorted(self.attributes.items())}
        return d


#: Mitsuba 3's default ``near_clip`` of its perspective and thinlens sensors
NEAR_CLIP = 1e-2
#: Mitsuba 3's default ``far_clip`` of its perspective and thinlens sensors
FAR_CLIP = 1e4


@dataclass(frozen=True)
class Camera:
    """Camera with Mitsuba 3 ``perspective`` (pinhole), ``thinlens`` or ``orthographic`` conventions.

    ``thinlens``: a ray through film position p leaves a uniform point of the disk of
    radius ``aperture_radius`` (concentric map of the lens sample) toward the point
    where the pinhole ray through p meets the plane ``z = focus_distance`` (camera
    space, Mitsuba ``src/sensors/thinlens.cpp``).

    ``fov`` (degrees) is measured along ``fov_axis``: ``'x'``, ``'y'``, Mitsuba's
    ``'smaller'`` / ``'larger'`` (the shorter / longer image side) or ``'diagonal'``
    (the film's diagonal: what Mitsuba's ``focal_length`` gives, 50 mm by default).  The image's left
    edge looks toward ``cross(up, target - origin)`` (no mirroring).

    ``near_clip``: camera rays start on the plane ``z = near_clip`` (camera space), as
    Mitsuba's sensors start them (default 1e-2, Mitsuba's); geometry nearer than that
    plane is not seen.  ``far_clip``: camera rays end on the plane ``z = far_clip``
    (default 1e4, Mitsuba's); what lies beyond is not seen (the ray misses).
    """

    origin: tuple[float, float, float]
    target: tuple[float, float, float]
    up: tuple[float, float, float]
    fov: float
    fov_axis: str
    width: int
    height: int
    kind: str = "perspective"  # or "thinlens"
    aperture_radius: float = 0.0  # thinlens: lens radius (world units)
    focus_distance: float = 0.0  # thinlens: distance of the plane in focus along the view axis
    near_clip: float = NEAR_CLIP  # rays start at camera-space depth near_clip
    far_clip: float = FAR_CLIP  # camera rays end at camera-space depth far_clip
    #: orthographic: half the view's (width, height) in world units; camera rays are
    #: parallel to the view axis from film point p, as Mitsuba's ``orthographic`` with
    #: ``to_world = look_at * scale(sx, sy, 1)`` (x: ``sx (1 - 2 p_x)``, y:
    #: ``sy (1 - 2 p_y) / aspect``), starting on the near-clip plane
    ortho_scale: tuple[float, float] = (1.0, 1.0)
    #: the exact 4x4 row-major ``to_world`` of a Mitsuba XML sensor (the orthographic's
    #: with its scale), or None.  The Mitsuba conversion hands it over as it is; a
    #: look_at rebuilt from origin/target/up differs from it by float rounding (~1e-7),
    #: enough for a ray grazing an edge to hit another triangle.  The tracer uses the
    #: look_at (the same camera)
    to_world: tuple[float, ...] | None = None

    @property
    def has_lens(self) -> bool:
        """Whether the sensor draws an aperture sample (Mitsuba's ``needs_aperture_sample``)."""
        return self.kind == "thinlens"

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
        if axis == "diagonal":
            # the film's diagonal spans fov: its width is diagonal / sqrt(1 + 1 / aspect^2)
            half = np.tan(np.radians(self.fov) / 2) / np.sqrt(1 + 1 / aspect**2)
            return float(np.degrees(2 * np.arctan(half)))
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
        d = {
            "origin": list(self.origin),
            "target": list(self.target),
            "up": list(self.up),
            "fov": float(self.fov),
            "fov_axis": self.fov_axis,
            "width": int(self.width),
            "height": int(self.height),
        }
        if self.has_lens:
            d.update(
                kind=self.kind, aperture_radius=float(self.aperture_radius), focus_distance=float(self.focus_distance)
            )
        if self.near_clip != NEAR_CLIP:  # only when set, so other scenes keep their content hash
            d["near_clip"] = float(self.near_clip)
        if self.far_clip != FAR_CLIP:
            d["far_clip"] = float(self.far_clip)
        if self.kind == "orthographic":
            d.update(kind=self.kind, scale=[float(x) for x in self.ortho_scale])
        if self.to_world is not None:
            d["to_world"] = [float(x) for x in self.to_world]
        return d


#: most light or BSDF samples Mitsuba's ``direct`` may take at a hit here: Mitsuba's
#: vectorized variants trace each of them into the render kernel (its loops over the
#: counts run while the kernel is traced), so the kernel and its compile time grow with
#: the count, and the tracer shades the hit once per sample; no corpus scene takes more
#: than 4
MAX_DIRECT_SAMPLES = 64


@dataclass(frozen=True)
class Integrator:
    """Path tracer settings with Mitsuba 3 ``path`` semantics.

    ``max_depth``: longest path in segments; 1 = emitters seen directly only,
    2 = direct lighting, -1 = unbounded.  ``rr_depth``: Russian roulette starts at
    this depth.

    ``type``: ``path``, or ``direct``: Mitsuba 3's ``direct`` integrator (a Mitsuba XML
    file's ``<integrator type="direct">``): emitted radiance at the camera hit, then
    ``emitter_samples`` light samples and ``bsdf_samples`` BSDF samples there (each
    0 to :data:`MAX_DIRECT_SAMPLES`, not both 0), no Russian roulette, ``max_depth`` 2,
    ``rr_depth`` unused.  Mitsuba's weights: with ``n_e`` light and ``n_b`` BSDF
    samples of densities ``p_l``, ``p_b``, a light sample weighs
    mis(n_e p_l, n_b p_b) / n_e and a BSDF sample that meets an emitter
    mis(n_b p_b, n_e p_l) / n_b (the power heuristic of the densities times the sample
    fractions; 1 / n_b after a delta lobe, 1 / n_e with no BSDF samples, 1 / n_b with
    no light samples); a sample of a delta light (point, spot, directional, projector)
    weighs 1 whatever ``n_e``, as Mitsuba 3.9's ``direct`` weights it, so with ``n_e``
    above 1 such a light counts ``n_e`` times (Mitsuba's own result, kept for the
    comparison).  One of each (the default) is the estimate of ``path`` with
    ``max_depth`` 2 (the fractions cancel in the power heuristic) with two differences:
    the BSDF sample's direction is drawn before its lobe choice (the order the Mitsuba
    build evaluates the arguments of its ``bsdf->sample(ctx, si, next_1d(), next_2d())``),
    and a path through a mask is never zeroed (``direct`` returns its sum unmasked,
    where ``path``'s ``valid_ray`` drops a path that met only masks).  The dimensions:
    all light samples (2D each), then each BSDF sample's direction (2D) and lobe (1D),
    as Mitsuba draws them (``layout.direct_offsets``).
    """

    max_depth: int = 8
    rr_depth: int = 5
    type: str = "path"
    #: ``direct`` only: light samples at the first vertex (0 to MAX_DIRECT_SAMPLES)
    emitter_samples: int = 1
    #: ``direct`` only: BSDF samples at the first vertex (0 to MAX_DIRECT_SAMPLES)
    bsdf_samples: int = 1

    def to_dict(self) -> dict:
        d = {"max_depth": int(self.max_depth), "rr_depth": int(self.rr_depth)}
        if self.type != "path":  # only when set: path scenes keep their content hash
            d["type"] = self.type
        if self.emitter_samples != 1:
            d["emitter_samples"] = int(self.emitter_samples)
        if self.bsdf_samples != 1:
            d["bsdf_samples"] = int(self.bsdf_samples)
        return d


@dataclass
class Scene:
    """A fully resolved scene (see module docstring for conventions)."""

    name: str
    source: str
    camera: Camera
    shapes: list[Shape]
    integrator: Integrator
    #: the delta emitters: point, spot, directional lights and projectors
    point_lights: list[DeltaLight] = field(default_factory=list)
    environment: Environment | None = None
    #: sha256 of the Mitsuba XML file the scene was converted from (None otherwise):
    #: Mitsuba can render the file itself (``scene_source: xml``), which then sees
    #: what the conversion drops (a one-sided BSDF, the sampler)
    xml_sha256: str | None = None
    #: where the environment stands among ``point_lights`` in Mitsuba's emitter list
    #: (a Mitsuba XML file's order of its emitters; None: after them).  The order
    #: decides which emitter a light sample picks, so Mitsuba rendering the converted
    #: scene traces the file's paths only in the file's order
    environment_index: int | None = None
    #: Mitsuba's emitter list of the XML file it was converted from (None: the order
    #: above), as indices into (:attr:`emitters`, then :attr:`point_lights`, then the
    #: environment); overrides :attr:`environment_index`.  Mitsuba's default load merges
    #: a file's meshes (its ``merge`` shape) and lists their area lights in the order of a
    #: pointer-keyed hash table, another in each load; every Mitsuba load of a file here is
    #: unmerged (``optimize=False``: the file's order), which
    #: :func:`harness.scenes.mitsuba_xml.emitter_order` reads; the Mitsuba conversion lists
    #: the emitters in this order
    emitter_order: tuple[int, ...] | None = None

    @property
    def emitters(self) -> list[Shape]:
        return [s for s in self.shapes if s.emitter is not None]

    def _emitter_dict(self) -> dict:
        # only present when used, so scenes without them keep their content hash
        d = {}
        if self.point_lights:
            d["point_lights"] = [p.to_dict() for p in self.point_lights]
        if self.environment is not None:
            d["environment"] = self.environment.to_dict()
        if self.environment_index is not None:
            d["environment_index"] = int(self.environment_index)
        if self.emitter_order is not None:
            d["emitter_order"] = [int(k) for k in self.emitter_order]
        return d

    def to_dict(self, arrays: bool = True) -> dict:
        """JSON-serializable description (``arrays=False`` omits mesh arrays)."""
        return {
            "name": self.name,
            "source": self.source,
            "camera": self.camera.to_dict(),
            "integrator": self.integrator.to_dict(),
            "shapes": [s.to_dict(arrays=arrays) for s in self.shapes],
            **self._emitter_dict(),
        }

    def content_hash(self) -> str:
        """sha256 (hex) of everything that changes the rendered image.

        Name and source are excluded: the same content under another name renders the
        same picture.  A scene converted from Mitsuba XML includes the file's sha256
        (:attr:`xml_sha256`): rendered from the file itself, an edit the conversion
        does not carry over changes the picture.
        """
        h = hashlib.sha256()
        meta = {
            "camera": self.camera.to_dict(),
            "integrator": self.integrator.to_dict(),
            "shapes": [s.to_dict(arrays=False) for s in self.shapes],
            **self._emitter_dict(),
        }
        for s in meta["shapes"]:
            s.pop("name")
        if self.xml_sha256 is not None:
            meta["xml_sha256"] = self.xml_sha256
        h.update(json.dumps(meta, sort_keys=True).encode())
        for s in self.shapes:
            h.update(np.ascontiguousarray(s.vertices, dtype="<f4").tobytes())
            h.update(np.ascontiguousarray(s.faces, dtype="<i4").tobytes())
            if s.uv is not None:
                h.update(np.ascontiguousarray(s.uv, dtype="<f4").tobytes())
            if s.normals is not None:
                h.update(np.ascontiguousarray(s.normals, dtype="<f4").tobytes())
            for k in sorted(s.attributes or ()):
                h.update(np.ascontiguousarray(s.attributes[k], dtype="<f4").tobytes())
        return h.hexdigest()
