"""Mitsuba 3 renderer adapter, native samplers, and the shared-sampler bridge plugin.

The adapter converts a :class:`harness.scenes.spec.Scene` into Mitsuba objects
(meshes built from the scene's exact vertex/face/uv arrays; two-sided diffuse
(RGB, checkerboard or bitmap texture), conductor and GGX roughconductor BSDFs and
the smooth dielectric; one-sided area, point, constant and envmap emitters; a
``perspective`` or ``thinlens`` sensor with an ``hdrfilm`` and a **box**
reconstruction filter, and the ``path`` integrator with the
scene's ``max_depth``/``rr_depth``) and renders it in a JIT variant
(``llvm_ad_rgb`` by default, ``cuda_ad_rgb`` where a GPU exists).

Two kinds of samplers are supported:

* the shared samplers of :mod:`samplers` (``random``, ``halton``, ...), evaluated on
  Dr.Jit arrays inside Mitsuba's kernels by :class:`the bridge plugin
  <bridge_class>` registered as ``samplerbench``;
* Mitsuba's own samplers as comparison rows, named ``mitsuba:<plugin>``
  (:data:`NATIVE_SAMPLERS`); they exist only for this renderer.

Mitsuba is imported lazily (inside functions), so importing this module is cheap
and never touches the LLVM library.

Dimensions.  Mitsuba's ``path`` integrator draws, per sample, the pixel position
(2D, dims 0-1) and then per bounce the emitter sample (2D), the BSDF lobe (1D), the
BSDF direction (2D) and Russian roulette (1D): 6 dimensions a bounce, unconditionally
(masked lanes draw too), which is the block the embree tracer's fixed layout
(:mod:`harness.renderers.embree.layout`) was built to match (the order is pinned by
``tests/test_mitsuba.py``).  Both renderers compute the same expectation; they do not
use sampler dimensions for identical decisions everywhere (Mitsuba reuses the emitter
sample for the light choice), so images agree in distribution, not sample by sample.

References
----------
.. [1] W. Jakob, S. Speierer, N. Roussel, M. Nimier-David, D. Vicini, T. Zeltner,
   B. Nicolet, M. Crespo, V. Leroy, Z. Zhang, "Mitsuba 3 renderer", 2022,
   https://mitsuba-renderer.org
.. [2] W. Jakob, S. Speierer, N. Roussel, D. Vicini, "Dr.Jit: A Just-In-Time
   Compiler for Differentiable Rendering", ACM TOG 41(4), 2022 (symbolic loops whose
   state includes the sampler's Dr.Jit arrays).
"""
from __future__ import annotations

import hashlib
import json
import math
import time
from pathlib import Path

import numpy as np

from harness import RendererError

#: Mitsuba's sampler plugins usable as comparison rows, with the parameters each
#: accepts besides ``sample_count``/``seed`` and the rule its ``sample_count`` obeys
#: (Mitsuba rounds other counts up, which would silently change spp; we refuse).
NATIVE_SAMPLERS: dict[str, dict] = {
    "independent": {"params": (), "rule": "any spp"},
    "stratified": {"params": ("jitter",), "rule": "spp a perfect square (1, 4, 9, 16, ...)"},
    "multijitter": {"params": ("jitter",),
                    "rule": "spp = k*k, k*(k+1) or k*(k+2) (1, 2, 3, 4, 6, 8, 9, 12, 15, 16, ...)"},
    "orthogonal": {"params": ("jitter", "strength"),
                   "rule": "spp the square of a prime (4, 9, 25, 49, 121, ...)"},
    "ldsampler": {"params": (), "rule": "spp a power of 4 (4, 16, 64, 256, ...)"},
}
NATIVE_PREFIX = "mitsuba:"

#: Name under which the bridge plugin is registered with ``mi.register_sampler``.
BRIDGE_PLUGIN = "samplerbench"

DEFAULT_VARIANT = "llvm_ad_rgb"

#: Lanes (pixels x samples) per kernel launch; more samples are rendered in passes.
#: Mitsuba's path tracer runs as one megakernel, so memory per lane is small (the
#: bridge's three UInt32 state arrays, 12 bytes; measured 140 MB peak RSS for a
#: 4.2M-lane render): 2**24 lanes stay well under 1 GB.
DEFAULT_MAX_LANES = 1 << 24


def _shared_sampler_known(name: str) -> bool:
    """Whether ``name`` resolves to a shared sampler: built-in, entry point or reference."""
    import samplers

    return samplers.is_known(name)


def native_sampler_names() -> list[str]:
    """``mitsuba:<plugin>`` names of the native samplers (no Mitsuba import)."""
    return [NATIVE_PREFIX + n for n in NATIVE_SAMPLERS]


def native_spp_ok(plugin: str, spp: int) -> bool:
    """Whether Mitsuba's ``plugin`` keeps ``sample_count = spp`` (else it rounds up).

    Pure Python, no Mitsuba import: the rules of Mitsuba 3's sampler constructors,
    checked against the plugins for spp 1..300 in ``tests/test_mitsuba.py``.
    """
    plugin = plugin[len(NATIVE_PREFIX):] if plugin.startswith(NATIVE_PREFIX) else plugin
    if spp < 1:
        return False
    r = math.isqrt(spp)
    if plugin == "independent":
        return True
    if plugin == "stratified":
        return r * r == spp
    if plugin == "multijitter":
        return r * (-(-spp // r)) == spp
    if plugin == "orthogonal":
        return r * r == spp and r >= 2 and all(r % p for p in range(2, math.isqrt(r) + 1))
    if plugin == "ldsampler":
        return spp >= 4 and spp & (spp - 1) == 0 and (spp.bit_length() - 1) % 2 == 0
    raise KeyError(plugin)


def is_native(sampler_name: str) -> bool:
    return isinstance(sampler_name, str) and sampler_name.startswith(NATIVE_PREFIX)


# ---------------------------------------------------------------------------
# Importing Mitsuba in a chosen variant
# ---------------------------------------------------------------------------

def load_mitsuba(variant: str = DEFAULT_VARIANT):
    """Import Mitsuba, set ``variant`` and return the ``mitsuba`` module.

    For LLVM variants the LLVM shared library is located first
    (:func:`harness.llvm.ensure_llvm`); for CUDA variants a GPU must be present.

    Raises
    ------
    RendererError
        Unknown/unavailable variant, no LLVM library, or no CUDA device.
    """
    if not isinstance(variant, str) or not variant.endswith("_rgb"):
        raise RendererError(f"Mitsuba variant {variant!r} is not an RGB variant; scenes are RGB",
                            key="variant", allowed="llvm_ad_rgb, cuda_ad_rgb, scalar_rgb")
    from harness.llvm import ensure_llvm

    if variant.startswith("llvm"):
        ensure_llvm()
    else:
        # ``import drjit`` loads LLVM whatever the variant; point it at a good one
        # when there is one, but CUDA/scalar variants do not need it.
        try:
            ensure_llvm()
        except RendererError:
            pass
    try:
        import drjit as dr
        import mitsuba as mi
    except ImportError as e:  # pragma: no cover - mitsuba is a dependency
        raise RendererError(f"Mitsuba 3 is not importable ({e})", allowed="pip install mitsuba") from None
    if variant not in mi.variants():
        raise RendererError(f"Mitsuba variant {variant!r} is not compiled into this Mitsuba",
                            key="variant",
                            allowed=", ".join(v for v in mi.variants() if v.endswith("_rgb")))
    if variant.startswith("cuda") and not dr.has_backend(dr.JitBackend.CUDA):
        raise RendererError(f"Mitsuba variant {variant!r} needs an NVIDIA GPU with a CUDA driver; "
                            "none was found", key="variant", allowed="llvm_ad_rgb")
    if variant.startswith("llvm") and not dr.has_backend(dr.JitBackend.LLVM):
        from harness.llvm import INSTALL_HINT, ENV
        import os

        raise RendererError(f"Dr.Jit's LLVM backend did not start with {ENV}="
                            f"{os.environ.get(ENV)!r}", key="variant", allowed=INSTALL_HINT)
    if mi.variant() != variant:
        mi.set_variant(variant)
    return mi


# ---------------------------------------------------------------------------
# The bridge plugin
# ---------------------------------------------------------------------------

_BRIDGE_CLASSES: dict[str, type] = {}


def bridge_class(mi):
    """The bridge ``mi.Sampler`` subclass for the current variant (registered once).

    The plugin (``{'type': 'samplerbench', ...}``) takes the properties

    ``shared`` (str)
        shared sampler name (:func:`samplers.names`);
    ``params`` (str)
        JSON object of the shared sampler's parameters (default ``{}``);
    ``seed`` (int)
        seed of the shared sampler (Mitsuba's own ``seed`` argument is ignored: the
        shared sampler's seed is an opaque Dr.Jit value, so a new seed reuses the
        compiled kernel);
    ``sample_count`` (int)
        samples per pixel of this render call;
    ``total_spp`` (int)
        samples per pixel of the whole estimate, given to the shared sampler as
        ``spp`` (stratifying samplers need it); default ``sample_offset +
        sample_count``;
    ``sample_offset`` (int)
        index of this call's first sample (default 0), so that an estimate rendered
        in several calls uses indices ``[0, total_spp)`` exactly once;
    ``pixel_count`` (int)
        film width x height; the lane layout is derived from it (default: one pass,
        i.e. ``sample_count`` lanes per pixel).
    ``bounce_blocks`` (int)
        number of bounce blocks of the path layout whose dimensions get specialised
        code (default 0: none); see "Specialised dimensions" below.
    ``pairs`` (bool)
        draw dimensions two at a time (default true; false: one ``sample`` call per
        dimension, the plain reference the tests compare against).

    Pairs.  Each call draws its dimension ``d`` and ``d + 1`` in one trace scope and
    keeps the second for the next call, which takes it when the counter is still the
    very variable the first call left (no loop boundary or other scope came between:
    Mitsuba's loops replace their state variables).  Traced together, the two share
    their common operations through Dr.Jit's value numbering (the seed's hash prefix;
    with constant dimensions, ``stratified``'s permutation of an even-odd pair), and
    Mitsuba's calls (2, 1, 2, 1 dimensions a bounce) line up with the pairs.

    Lane layout.  Mitsuba's ``SamplingIntegrator::render`` launches
    ``pixels x spp_per_pass`` lanes and gives lane ``l`` the pixel
    ``l // spp_per_pass`` (``y * width + x``), so the bridge sets
    ``pixel = l // spp_per_pass`` and ``index = sample_offset + l % spp_per_pass``,
    and :meth:`advance` (called between Mitsuba's own passes) adds
    ``spp_per_pass`` to the index.

    State.  The dimension counter, pixel and sample ids are per-lane Dr.Jit
    ``UInt32`` arrays stored on the object.  Mitsuba's symbolic loops traverse them
    as loop state, so each bounce reads the current counter; a Python ``int``
    counter would be traced once and give every bounce the same numbers.

    Specialised dimensions.  A shared sampler traced with a per-lane dimension must
    handle any dimension at run time (``halton``: gathered bases and magic divisors, a
    digit loop of per-lane length); with a Python ``int`` dimension it traces constant
    arithmetic instead (``halton``: 126 instead of 238 traced operations a call, 45
    instead of 165 CPU ns per lane for a bounce's 6 calls on the development machine).
    The counter is the same in every lane of a call, so the bridge traces, per call, a
    chain of symbolic conditionals ``if dim == g: sample(..., g)`` over the dimensions
    ``g`` this call can have, with the per-lane code as the final fallback.  A
    conditional whose condition holds in no lane of a SIMD packet is skipped (measured:
    ~1 ns per lane for a skipped 250 ns body), so a call costs the specialised code plus
    a few comparisons.  The candidates come from the path layout
    (:mod:`harness.renderers.embree.layout`): after the two pixel dimensions, call
    number ``c`` of a trace is at offset ``(c - BOUNCE_BASE) % BOUNCE_STRIDE`` of some
    bounce block ``k < bounce_blocks``.  The values never depend on that guess: each
    branch is taken only where the run-time ``dim`` equals its constant, so a wrong
    guess only costs speed.  A literal counter (outside loops, e.g. the pixel
    dimensions) is passed to the sampler as its constant directly.
    """
    key = mi.variant()
    if key in _BRIDGE_CLASSES:
        return _BRIDGE_CLASSES[key]
    import drjit as dr
    import samplers

    from harness.renderers.embree import layout as _layout

    # This variant's types, captured now: ``mi.Float`` etc. follow the global
    # variant, which another renderer instance may switch later.
    UInt32, Float, Point2f = mi.UInt32, mi.Float, mi.Point2f

    class SharedSamplerBridge(mi.Sampler):
        """A shared :mod:`samplers` sampler evaluated on Dr.Jit arrays (see :func:`bridge_class`)."""

        def __init__(self, props):
            super().__init__(props)
            self._config = {
                "shared": props.get("shared", "random"),
                "params": props.get("params", "{}"),
                "seed": int(props.get("seed", 0)),
                "sample_offset": int(props.get("sample_offset", 0)),
                "pixel_count": int(props.get("pixel_count", 0)),
                "total_spp": int(props.get("total_spp", 0)),
                "bounce_blocks": int(props.get("bounce_blocks", 0)),
                "pairs": bool(props.get("pairs", True)),
            }
            try:
                self._params = json.loads(self._config["params"])
            except json.JSONDecodeError as e:
                raise RendererError(f"bridge sampler: params is not JSON ({e})", key="params") from None
            self._built_for = None
            self._build()
            self.dim = UInt32(0)
            self.pixel = UInt32(0)
            self.index = UInt32(0)
            self.spw = 1
            self._calls = 0   # next_1d calls traced since seed()/advance(): the layout guess
            self._ahead = None  # (dim variable, value there) drawn with the previous call

        def _total_spp(self) -> int:
            return self._config["total_spp"] or (self._config["sample_offset"] + self.sample_count())

        def _build(self):
            spp = self._total_spp()
            if self._built_for != spp:
                self.shared = samplers.create(self._config["shared"], seed=self._config["seed"],
                                              spp=spp, **self._params)
                self._built_for = spp

        def seed(self, seed, wavefront_size=0xFFFFFFFF):
            # Mitsuba's seed is ignored on purpose (see the plugin docs).
            self._build()
            npix = self._config["pixel_count"]
            spw = wavefront_size // npix if npix and wavefront_size >= npix else self.sample_count()
            spw = max(int(spw), 1)
            self.spw = spw
            lane = dr.arange(UInt32, wavefront_size)
            spw_o = dr.opaque(UInt32, spw)
            self.pixel = lane // spw_o
            self.index = lane - self.pixel * spw_o + dr.opaque(UInt32, self._config["sample_offset"])
            self.dim = dr.zeros(UInt32, wavefront_size)
            self._calls = 0
            self._ahead = None

        def _candidates(self) -> list[int]:
            """Constant dimensions this call may have (see "Specialised dimensions")."""
            blocks = self._config["bounce_blocks"]
            c = self._calls
            if blocks <= 0 or c < _layout.BOUNCE_BASE:
                return []
            # every dimension >= BOUNCE_BASE congruent to c modulo the block size: the
            # offset is the same whatever the first block's base (lens dimensions) and
            # however often Dr.Jit traces a loop body
            r = _layout.BOUNCE_BASE + (c - _layout.BOUNCE_BASE) % _layout.BOUNCE_STRIDE
            return [r + _layout.BOUNCE_STRIDE * k for k in range(blocks + 1)]

        def _pair(self, pixel, index, d, candidates):
            """Values at dimensions ``d`` and ``d + 1`` (per-lane ``d``), specialised."""
            if not candidates:
                return (Float(self.shared.sample(pixel, index, d)),
                        Float(self.shared.sample(pixel, index, d + 1)))
            g, rest = candidates[0], candidates[1:]
            return dr.if_stmt(
                args=(pixel, index, d), cond=d == g,
                true_fn=lambda p, i, _d: self._constant_pair(p, i, g),
                false_fn=lambda p, i, dd: self._pair(p, i, dd, rest),
                label=f"samplerbench_dim_{g}")

        def _constant_pair(self, pixel, index, g):
            # one scope: Dr.Jit's value numbering shares the work the two dimensions have
            # in common (stratified: the pair's permutation when g is even)
            return (Float(self.shared.sample(pixel, index, g)),
                    Float(self.shared.sample(pixel, index, g + 1)))

        def next_1d(self, active=True):
            d = self.dim
            if not self._config["pairs"]:
                self.dim = d + 1
                return Float(self.shared.sample(self.pixel, self.index, d))
            ahead = self._ahead
            self._ahead = None
            if ahead is not None and ahead[0].index == d.index:
                # dimension d was drawn with the previous call's (same variable, so the
                # same value in every lane): no other trace scope came in between
                u = ahead[1]
            else:
                if d.state == dr.VarState.Literal:
                    # the same constant in every lane and execution: constant code
                    u, nxt = self._constant_pair(self.pixel, self.index, int(d[0]))
                else:
                    u, nxt = self._pair(self.pixel, self.index, d, self._candidates())
                self._ahead = (d + 1, nxt)
            self._calls += 1
            self.dim = self._ahead[0] if self._ahead is not None else d + 1
            return u

        def next_2d(self, active=True):
            a = self.next_1d(active)
            b = self.next_1d(active)
            return Point2f(a, b)

        def advance(self):
            # opaque: the pass size must not become a literal of the kernel
            self.index = self.index + dr.opaque(UInt32, self.spw)
            self.dim = dr.zeros(UInt32, dr.width(self.index))
            self._calls = 0
            self._ahead = None

        def schedule_state(self):
            dr.schedule(self.dim, self.pixel, self.index)

        def clone(self):
            props = mi.Properties(BRIDGE_PLUGIN)
            for k, v in self._config.items():
                props[k] = v
            props["sample_count"] = self.sample_count()
            other = SharedSamplerBridge(props)
            other.dim = UInt32(self.dim)
            other.pixel = UInt32(self.pixel)
            other.index = UInt32(self.index)
            other.spw = self.spw
            other._calls = self._calls
            return other

        def to_string(self):
            return f"SharedSamplerBridge[{self.shared!r}]"

    mi.register_sampler(BRIDGE_PLUGIN, lambda props: SharedSamplerBridge(props))
    _BRIDGE_CLASSES[key] = SharedSamplerBridge
    return SharedSamplerBridge


# ---------------------------------------------------------------------------
# Scene conversion
# ---------------------------------------------------------------------------

def _rgb(value) -> dict:
    return {"type": "rgb", "value": [float(x) for x in value]}


def _texture_bitmap(mi, data):
    """A ``mi.Bitmap`` of linear float32 RGB texels (no sRGB conversion on load)."""
    return mi.Bitmap(np.ascontiguousarray(data, dtype=np.float32), mi.Bitmap.PixelFormat.RGB)


def bsdf_dict(material) -> dict:
    """Mitsuba BSDF dict for a scene material.

    Diffuse and conductor BSDFs are wrapped in ``twosided`` (our convention); the
    dielectric is a two-sided interface by itself.  Textures are handed over as
    in-memory bitmaps of the spec's linear texels (``raw``: Mitsuba converts nothing).
    """
    import mitsuba as mi

    kind = getattr(material, "type", None)
    if kind == "diffuse":
        reflectance = _rgb(material.albedo)
    elif kind == "checkerboard":
        sx, sy = (float(s) for s in material.uv_scale)
        reflectance = {"type": "checkerboard", "color0": _rgb(material.color0),
                       "color1": _rgb(material.color1),
                       "to_uv": mi.ScalarTransform4f().scale([sx, sy, 1.0])}
    elif kind == "bitmap":
        sx, sy = (float(s) for s in material.uv_scale)
        reflectance = {"type": "bitmap", "bitmap": _texture_bitmap(mi, material.data), "raw": True,
                       "filter_type": "bilinear", "wrap_mode": "repeat",
                       "to_uv": mi.ScalarTransform4f().scale([sx, sy, 1.0])}
    elif kind == "conductor":
        return {"type": "twosided", "bsdf": {"type": "conductor", "eta": _rgb(material.eta),
                                             "k": _rgb(material.k)}}
    elif kind == "roughconductor":
        return {"type": "twosided", "bsdf": {
            "type": "roughconductor", "distribution": "ggx", "alpha": float(material.alpha),
            "sample_visible": True, "eta": _rgb(material.eta), "k": _rgb(material.k)}}
    elif kind == "dielectric":
        return {"type": "dielectric", "int_ior": float(material.int_ior),
                "ext_ior": float(material.ext_ior)}
    else:
        raise RendererError(f"Mitsuba adapter: unsupported material {material!r}",
                            allowed="diffuse, checkerboard, bitmap, conductor, roughconductor, dielectric")
    return {"type": "twosided", "bsdf": {"type": "diffuse", "reflectance": reflectance}}


def emitter_dicts(mi, scene) -> dict:
    """Mitsuba dicts of the scene's point lights and environment emitter (by scene key)."""
    out = {}
    for i, p in enumerate(scene.point_lights):
        out[f"point_{i:03d}"] = {"type": "point", "position": [float(x) for x in p.position],
                                 "intensity": _rgb(p.intensity)}
    env = scene.environment
    if env is not None and env.type == "constant":
        out["environment"] = {"type": "constant", "radiance": _rgb(env.radiance)}
    elif env is not None:
        m = np.eye(4)
        m[:3, :3] = env.to_world
        out["environment"] = {"type": "envmap", "bitmap": _texture_bitmap(mi, env.data),
                              "scale": float(env.scale), "to_world": mi.ScalarTransform4f(m)}
    return out


def mesh_from_shape(mi, shape):
    """A ``mi.Mesh`` with the shape's exact world-space arrays (face normals only)."""
    import drjit as dr

    v = np.ascontiguousarray(shape.vertices, dtype=np.float32)
    f = np.ascontiguousarray(shape.faces, dtype=np.uint32)
    has_uv = shape.uv is not None
    props = mi.Properties()
    props["bsdf"] = mi.load_dict(bsdf_dict(shape.material))
    if shape.emitter is not None:
        props["emitter"] = mi.load_dict({"type": "area", "radiance": _rgb(shape.emitter)})
    mesh = mi.Mesh(shape.name, len(v), len(f), props=props,
                   has_vertex_normals=False, has_vertex_texcoords=has_uv)
    params = mi.traverse(mesh)
    params["vertex_positions"] = dr.ravel(mi.TensorXf(v))
    params["faces"] = dr.ravel(mi.TensorXu(f))
    if has_uv:
        params["vertex_texcoords"] = dr.ravel(mi.TensorXf(np.ascontiguousarray(shape.uv, np.float32)))
    params.update()
    return mesh


def sensor_dict(mi, camera, sampler: dict | None = None) -> dict:
    """``perspective`` or ``thinlens`` sensor + ``hdrfilm`` (box filter, float32 RGB)."""
    d = {
        "type": "thinlens" if camera.has_lens else "perspective",
        "fov": float(camera.fov),
        "fov_axis": camera.fov_axis,
        "near_clip": float(camera.near_clip),
        "to_world": mi.ScalarTransform4f().look_at(origin=[float(x) for x in camera.origin],
                                                   target=[float(x) for x in camera.target],
                                                   up=[float(x) for x in camera.up]),
        "film": {
            "type": "hdrfilm",
            "width": int(camera.width),
            "height": int(camera.height),
            "rfilter": {"type": "box"},
            "pixel_format": "rgb",
            "component_format": "float32",
        },
    }
    if camera.has_lens:
        d["aperture_radius"] = float(camera.aperture_radius)
        d["focus_distance"] = float(camera.focus_distance)
    if sampler is not None:
        d["sampler"] = sampler
    return d


def integrator_dict(integrator, samples_per_pass: int | None = None) -> dict:
    d = {"type": "path", "max_depth": int(integrator.max_depth),
         "rr_depth": int(integrator.rr_depth), "hide_emitters": False}
    if samples_per_pass is not None:
        d["samples_per_pass"] = int(samples_per_pass)
    return d


def scene_dict(mi, scene, sampler: dict | None = None) -> dict:
    """Full Mitsuba scene dict for ``scene`` (meshes are ready ``mi.Mesh`` objects)."""
    d = {"type": "scene", "integrator": integrator_dict(scene.integrator),
         "sensor": sensor_dict(mi, scene.camera, sampler)}
    for i, shape in enumerate(scene.shapes):
        d[f"shape_{i:03d}_{shape.name}"] = mesh_from_shape(mi, shape)
    d.update(emitter_dicts(mi, scene))
    return d


# ---------------------------------------------------------------------------
# The renderer
# ---------------------------------------------------------------------------

class _quiet_log:
    """Raise Mitsuba's log level to Error inside a ``with`` block."""

    def __init__(self, mi):
        self.logger = mi.logger() if hasattr(mi, "logger") else mi.Thread.thread().logger()
        self.mi = mi

    def __enter__(self):
        self.level = self.logger.log_level()
        self.logger.set_log_level(self.mi.LogLevel.Error)

    def __exit__(self, *exc):
        self.logger.set_log_level(self.level)
        return False


#: Shared samplers whose constant-dimension code is much smaller than their per-lane
#: code; the bridge specialises their dimensions (bridge_class, "Specialised
#: dimensions").  Measured for a bounce's 6 calls (traced operations, per-lane dimension
#: vs constant; CPU ns per lane on the development machine): halton owen 1426 vs 756,
#: 165 vs 45 ns; sobol 1013 vs 660, 67 vs 69 ns; stratified 2401 vs 2313, 174 vs 146 ns
#: (and its specialised render was slower: a 15k-operation kernel).  Others trace
#: about the same code either way; specialising would only grow their kernels.
SPECIALISED_SAMPLERS = frozenset({"halton", "halton_fixed"})
#: The bridge's ``pairs`` property for renders (False only to compare against in tests).
BRIDGE_PAIRS = True
#: Largest number of bounce blocks specialised (longer paths fall back to per-lane code).
MAX_SPECIALISED_BLOCKS = 16
#: Smallest render (pixels x samples) specialised: the specialised ``halton`` kernel
#: (7.5k instead of 2.8k traced operations for the Cornell box) took ~5 s longer to
#: compile on the loaded development machine and saves ~0.4 us of CPU per lane, so it
#: pays for itself from a few million lanes, or from the second render when Dr.Jit's
#: on-disk kernel cache (``~/.drjit``, shared by processes) already holds it.
SPECIALISE_MIN_LANES = 1 << 20


def bounce_blocks(sampler_name: str, integrator, lanes: int) -> int:
    """Bounce blocks the bridge specialises for ``sampler_name`` (0: none)."""
    if sampler_name not in SPECIALISED_SAMPLERS or lanes < SPECIALISE_MIN_LANES:
        return 0
    depth = int(integrator.max_depth)
    return MAX_SPECIALISED_BLOCKS if depth < 0 else min(depth, MAX_SPECIALISED_BLOCKS)


def _largest_divisor_at_most(n: int, limit: int) -> int:
    limit = max(1, min(n, limit))
    for d in range(limit, 0, -1):
        if n % d == 0:
            return d
    return 1


#: where the Mitsuba renderer's scene comes from (MitsubaRenderer's ``scene_source``)
SCENE_SOURCES = ("converted", "xml")


class MitsubaRenderer:
    """Mitsuba 3 behind the :class:`harness.renderers.Renderer` protocol.

    Parameters
    ----------
    variant : str
        ``llvm_ad_rgb`` (default, CPU), ``cuda_ad_rgb`` (NVIDIA GPU) or
        ``scalar_rgb`` (native samplers only: a Python sampler in a scalar variant
        would be called from C++ once per sample).
    threads : int, optional
        Dr.Jit worker threads (``dr.set_thread_count``); default: all cores.
    max_lanes : int
        Largest ``pixels x samples`` per kernel launch; higher spp renders in
        passes.  Shared samplers: one ``mi.render`` call per chunk of samples, each
        given its sample offset (any spp).  Native samplers: Mitsuba's own
        equal-sized passes (``samples_per_pass``, the largest divisor of spp that
        fits), in which the sampler keeps its bookkeeping.
    scene_source : {"converted", "xml"}
        ``converted`` (default): Mitsuba renders the common scene spec, as the embree
        tracer does.  ``xml``: a scene read from a Mitsuba XML file is rendered from
        that file, parsed by Mitsuba itself (``mitsuba.load_string`` of the document;
        :func:`harness.scenes.mitsuba_xml.original_scene_text`); only the sensor's film
        size, box filter and sampler are the harness's
        (:func:`~harness.scenes.mitsuba_xml.original_sensor_text`).  Compared with the
        embree render of the converted scene, this tests the conversion itself.

    Notes
    -----
    ``Image.nan_count`` counts *pixels* whose value is NaN/Inf (such pixels are set
    to 0): Mitsuba accumulates samples inside its kernels and does not report
    individual invalid samples, so per-sample counts are not available from this
    renderer (``metadata['nan_count_unit'] = 'pixels'``).
    """

    name = "mitsuba"
    #: references use Mitsuba's own PCG32 sampler, independent of the shared samplers
    #: the embree references use (see harness.run.plan.reference_sampler)
    reference_sampler = "mitsuba:independent"

    def __init__(self, variant: str = DEFAULT_VARIANT, threads: int | None = None,
                 max_lanes: int = DEFAULT_MAX_LANES, scene_source: str = "converted"):
        if scene_source not in SCENE_SOURCES:
            raise RendererError(f"unknown scene_source {scene_source!r}", key="options.scene_source",
                                allowed=", ".join(SCENE_SOURCES))
        self.scene_source = scene_source
        self.variant = variant
        self.threads = threads
        self.max_lanes = int(max_lanes)
        self._scene_cache: dict[str, object] = {}
        self._mi = None
        self._version: str | None = None
        self._versions: dict | None = None

    # -- setup --------------------------------------------------------------
    def _mitsuba(self):
        # load_mitsuba's checks (LLVM library, compiled variants, backend) run once per
        # instance; a render called it ~4 times.  Only the variant is re-asserted, as
        # another instance in this process may have switched it.
        mi = self._mi
        if mi is None:
            mi = load_mitsuba(self.variant)
            if self.threads is not None:
                import drjit as dr

                dr.set_thread_count(int(self.threads))
            self._mi = mi
        elif mi.variant() != self.variant:
            mi.set_variant(self.variant)
        return mi

    def version(self) -> str:
        if self._version is None:
            mi = self._mitsuba()
            import drjit as dr

            self._version = f"mitsuba {mi.__version__} drjit {dr.__version__} {self.variant}"
        return self._version

    def versions(self) -> dict:
        if self._versions is None:
            mi = self._mitsuba()
            import drjit as dr
            import os

            v = {"mitsuba": mi.__version__, "drjit": dr.__version__, "variant": self.variant}
            if self.variant.startswith("llvm"):
                from harness.llvm import loaded_llvm

                v["libllvm"] = loaded_llvm() or os.environ.get("DRJIT_LIBLLVM_PATH")
            self._versions = v
        return dict(self._versions)

    def supports_sampler(self, sampler_name: str) -> bool:
        if is_native(sampler_name):
            return sampler_name[len(NATIVE_PREFIX):] in NATIVE_SAMPLERS
        return _shared_sampler_known(sampler_name) and not self.variant.startswith("scalar")

    def allowed_samplers(self) -> list[str]:
        import samplers

        shared = [] if self.variant.startswith("scalar") else samplers.names()
        return shared + native_sampler_names()

    # -- sampler dicts ---------------------------------------------------------
    def check_sampler(self, sampler_name: str, sampler_params: dict | None = None) -> None:
        """Raise :class:`RendererError` unless this renderer can run the sampler (no Mitsuba import)."""
        params = dict(sampler_params or {})
        if is_native(sampler_name):
            plugin = sampler_name[len(NATIVE_PREFIX):]
            if plugin not in NATIVE_SAMPLERS:
                raise RendererError(f"unknown native Mitsuba sampler {sampler_name!r}",
                                    key="sampler", allowed=", ".join(native_sampler_names()))
            bad = set(params) - set(NATIVE_SAMPLERS[plugin]["params"])
            if bad:
                raise RendererError(f"{sampler_name} has no parameter {sorted(bad)[0]!r}",
                                    key="sampler_params",
                                    allowed=", ".join(NATIVE_SAMPLERS[plugin]["params"]) or "none")
            return
        if not _shared_sampler_known(sampler_name):
            raise RendererError(f"renderer 'mitsuba' has no sampler {sampler_name!r}", key="sampler",
                                allowed=", ".join(self.allowed_samplers()))
        if self.variant.startswith("scalar"):
            raise RendererError(
                f"shared sampler {sampler_name!r} needs a JIT variant: in {self.variant!r} Mitsuba "
                "would call the Python sampler once per sample", key="variant",
                allowed="llvm_ad_rgb, cuda_ad_rgb (or a mitsuba:<native> sampler)")

    @staticmethod
    def effective_params(sampler_name: str, params: dict, camera) -> dict:
        """``params`` plus the image ``width``/``height`` for shared samplers that take
        them (e.g. ``zsobol``) when not given: the pixel id ``y * width + x`` is only
        meaningful with the film's own width."""
        if is_native(sampler_name):
            return dict(params)
        import samplers

        try:
            return samplers.with_image_size(sampler_name, params, camera.width, camera.height)
        except samplers.SamplerError:
            return dict(params)

    def sampler_dict(self, sampler_name: str, sampler_params: dict | None, spp: int, seed: int,
                     pixel_count: int, sample_offset: int = 0, total_spp: int | None = None,
                     bounce_blocks: int = 0) -> dict:
        """The Mitsuba sampler dict for a shared or native sampler name."""
        self.check_sampler(sampler_name, sampler_params)
        params = dict(sampler_params or {})
        if is_native(sampler_name):
            return {"type": sampler_name[len(NATIVE_PREFIX):], "sample_count": int(spp),
                    "seed": int(seed), **params}
        return {"type": BRIDGE_PLUGIN, "shared": sampler_name, "params": json.dumps(params, sort_keys=True),
                "seed": int(seed), "sample_count": int(spp), "pixel_count": int(pixel_count),
                "sample_offset": int(sample_offset), "total_spp": int(total_spp or spp + sample_offset),
                "bounce_blocks": int(bounce_blocks), "pairs": BRIDGE_PAIRS}

    def _check_traces(self, sampler_name, shared) -> None:
        """Refuse a third-party sampler whose Dr.Jit values are not numpy's (checked once per
        sampler configuration; the built-ins are tested for it)."""
        key = (sampler_name, json.dumps(shared.describe(), sort_keys=True, default=str))
        cache = self.__dict__.setdefault("_traces_ok", {})
        if key not in cache:
            import sys

            from samplers.contract import drjit_mismatch

            mi = self._mitsuba()
            cache[key] = drjit_mismatch(shared, sys.modules[type(mi.UInt32(0)).__module__])
        if cache[key]:
            raise RendererError(f"sampler {sampler_name!r} cannot run on Mitsuba: {cache[key]}", key="sampler",
                                allowed="the embree renderer for this sampler")

    def _check_native_count(self, mi, sampler_name, sampler_obj, spp):
        got = sampler_obj.sample_count()
        if got != spp:
            plugin = sampler_name[len(NATIVE_PREFIX):]
            raise RendererError(f"{sampler_name} cannot draw spp={spp} (Mitsuba would use {got})",
                                key="spp", allowed=NATIVE_SAMPLERS[plugin]["rule"])

    # -- scenes -----------------------------------------------------------------
    def mitsuba_scene(self, scene, scene_hash: str | None = None):
        """The loaded ``mi.Scene`` for ``scene`` (cached by content hash and variant)."""
        mi = self._mitsuba()
        if self.scene_source == "xml":
            from harness.scenes.mitsuba_xml import original_scene_text

            text = original_scene_text(self._xml_path(scene))
            key = f"{self.variant}:xml:{hashlib.sha256(text.encode()).hexdigest()}"
            if key not in self._scene_cache:
                self._scene_cache[key] = mi.load_string(text)
            return self._scene_cache[key]
        key = f"{self.variant}:{scene_hash or scene.content_hash()}"
        if key not in self._scene_cache:
            d = scene_dict(mi, scene)
            # The sensor/integrator are created per render call; keep the scene's own small.
            self._scene_cache[key] = mi.load_dict(d)
        return self._scene_cache[key]

    @staticmethod
    def _xml_path(scene) -> Path:
        path = Path(scene.source)
        if path.suffix.lower() != ".xml" or not path.is_file():
            raise RendererError(f"scene {scene.name!r} ({scene.source}) is not a Mitsuba XML file: "
                                "scene_source 'xml' renders XML scenes only", key="options.scene_source",
                                allowed="converted (any scene), xml (XML scenes)")
        return path

    def _sensor(self, mi, scene, sampler: dict):
        """The sensor of one render: the spec's camera, or the XML's own sensor (``scene_source``)."""
        if self.scene_source == "xml":
            from harness.scenes.mitsuba_xml import original_sensor_text

            cam = scene.camera
            doc = mi.load_string(original_sensor_text(self._xml_path(scene), cam.width, cam.height, sampler))
            return doc.sensors()[0]
        return mi.load_dict(sensor_dict(mi, scene.camera, sampler))

    # -- rendering ---------------------------------------------------------------
    def render(self, scene, sampler_name: str, sampler_params: dict | None, spp: int, seed: int):
        """Render ``scene`` with ``spp`` samples per pixel and return an Image.

        Returns
        -------
        harness.images.Image
            float32 (H, W, 3) linear RGB, box filter, metadata as in
            ``docs/ARCHITECTURE.md``; ``nan_count`` counts NaN/Inf *pixels* (see the
            class notes).
        """
        return self._render(scene, sampler_name, sampler_params, spp, seed, [spp])[0]

    def render_levels(self, scene, sampler_name: str, sampler_params: dict | None, levels, seed: int):
        """Images at every spp in ``levels`` from one bridged render at the largest.

        Only for nested shared samplers (``samplers.facts(name).nested``): the bridge's
        chunked passes, each given its sample offset, end at every level, and level
        ``n`` is the sample-weighted mean of the passes before it, i.e. the same samples
        as a render at ``spp = n`` up to float accumulation order.  A level's
        ``render_seconds`` is its share ``n / N`` of the render's time.
        """
        import samplers

        if is_native(sampler_name) or not samplers.facts(sampler_name, sampler_params).nested:
            raise RendererError(f"sampler {sampler_name!r} is not a nested shared sampler: render each level",
                                key="sampler")
        levels = sorted({int(n) for n in levels})
        return self._render(scene, sampler_name, sampler_params, levels[-1], seed, levels)

    def _render(self, scene, sampler_name, sampler_params, spp, seed, levels):
        if not isinstance(spp, (int, np.integer)) or isinstance(spp, bool) or spp < 1:
            raise RendererError(f"spp must be a positive integer, got {spp!r}", key="spp")
        if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool) or not 0 <= seed < 2**32:
            raise RendererError(f"seed must be an integer in [0, 2**32), got {seed!r}", key="seed")
        spp, seed = int(spp), int(seed)
        user_params = dict(sampler_params or {})
        sampler_params = self.effective_params(sampler_name, user_params, scene.camera)
        self.check_sampler(sampler_name, sampler_params)
        if is_native(sampler_name) and not native_spp_ok(sampler_name, spp):
            raise RendererError(f"{sampler_name} cannot draw spp={spp} (Mitsuba would round it up)",
                                key="spp", allowed=NATIVE_SAMPLERS[sampler_name[len(NATIVE_PREFIX):]]["rule"])
        if not is_native(sampler_name):
            import samplers

            # Surfaces SamplerError / ValueError for bad parameters here, as one line,
            # rather than from inside Mitsuba's plugin constructor.
            shared = samplers.create(sampler_name, seed=seed, spp=spp, **dict(sampler_params or {}))
            if not samplers.is_builtin(sampler_name):
                self._check_traces(sampler_name, shared)
        mi = self._mitsuba()
        if not self.variant.startswith("scalar"):
            bridge_class(mi)  # registers the plugin for this variant
        cam = scene.camera
        npix = int(cam.width) * int(cam.height)
        scene_hash = scene.content_hash()
        mscene = self.mitsuba_scene(scene, scene_hash)
        lanes_spp = max(1, self.max_lanes // npix)  # samples per pixel one launch may hold
        t0 = time.perf_counter()
        # Mitsuba warns when it rounds a native sample count (we refuse instead) and
        # on the deprecated 'samples_per_pass', which is what makes it call
        # Sampler.advance() between passes; neither belongs in every render's log.
        with _quiet_log(mi):
            if is_native(sampler_name):
                # Native samplers keep their own sample bookkeeping across passes only
                # inside one mi.render call: use Mitsuba's equal-sized passes.
                per_pass = _largest_divisor_at_most(spp, lanes_spp)
                n_passes = spp // per_pass
                sd = self.sampler_dict(sampler_name, sampler_params, spp, seed, npix)
                sensor = self._sensor(mi, scene, sd)
                self._check_native_count(mi, sampler_name, sensor.sampler(), spp)
                integ = mi.load_dict(integrator_dict(scene.integrator,
                                                     per_pass if n_passes > 1 else None))
                img = mi.render(mscene, sensor=sensor, integrator=integ, spp=spp, seed=seed)
                pixels = np.array(img, dtype=np.float32)
            else:
                # The bridge: one mi.render call per chunk of at most lanes_spp samples,
                # each told its sample offset, so indices [0, spp) are used exactly once
                # whatever spp's divisors (the shared sampler sees spp = the total).
                integ = mi.load_dict(integrator_dict(scene.integrator))
                acc = None
                n_passes = 0
                # passes end at every level (progressive renders: level n is the mean of
                # the passes before it); one level: chunks of lanes_spp samples
                bounds = sorted({*range(0, spp, lanes_spp), *levels[:-1]})
                ends = bounds[1:] + [spp]
                level_pixels = {}
                for offset, end in zip(bounds, ends):
                    chunk = end - offset
                    sd = self.sampler_dict(sampler_name, sampler_params, chunk, seed, npix,
                                           sample_offset=offset, total_spp=spp,
                                           bounce_blocks=bounce_blocks(sampler_name, scene.integrator, npix * spp))
                    sensor = self._sensor(mi, scene, sd)
                    part = np.array(mi.render(mscene, sensor=sensor, integrator=integ,
                                              spp=chunk, seed=seed), dtype=np.float64)
                    acc = part * chunk if acc is None else acc + part * chunk
                    n_passes += 1
                    if end in levels:
                        level_pixels[end] = ((acc / end).astype(np.float32), n_passes)
        seconds = time.perf_counter() - t0
        if is_native(sampler_name):
            level_pixels = {spp: (pixels, n_passes)}
        images = []
        for n in levels:
            pixels, n_passes = level_pixels[n]
            images.append(self._image(scene, scene_hash, sampler_name, user_params, sampler_params, n, seed,
                                      pixels, n_passes, seconds * n / spp,
                                      progressive_spp=spp if len(levels) > 1 else None))
        return images

    def _image(self, scene, scene_hash, sampler_name, user_params, sampler_params, spp, seed,
               pixels, n_passes, seconds, progressive_spp=None):
        from harness.images import Image

        cam = scene.camera
        if pixels.ndim != 3 or pixels.shape[2] < 3:
            raise RendererError(f"Mitsuba returned an image of shape {pixels.shape}")
        pixels = np.ascontiguousarray(pixels[..., :3])
        bad = ~np.isfinite(pixels).all(axis=2)
        nan_count = int(bad.sum())
        if nan_count:
            pixels[bad] = 0.0  # counted, and kept out of downstream means as 0

        meta = {
            "scene": scene.name,
            "scene_hash": scene_hash,
            "renderer": self.name,
            "renderer_version": self.version(),
            "sampler": sampler_name,
            "sampler_params": user_params,
            "spp": spp,
            "seed": seed,
            "max_depth": int(scene.integrator.max_depth),
            "rr_depth": int(scene.integrator.rr_depth),
            "width": int(cam.width),
            "height": int(cam.height),
            "versions": self.versions(),
            "passes": n_passes,
            "nan_count_unit": "pixels",
        }
        if self.scene_source != "converted":
            meta["scene_source"] = self.scene_source
        if sampler_params != user_params:
            meta["sampler_params_effective"] = sampler_params
        if progressive_spp is not None:
            meta["progressive_spp"] = int(progressive_spp)
        return Image(pixels=pixels, metadata=meta, nan_count=nan_count, render_seconds=seconds)
