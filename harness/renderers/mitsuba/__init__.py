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

Modules
-------
:mod:`~harness.renderers.mitsuba.loading`
    importing Mitsuba in a variant, after locating the LLVM library;
:mod:`~harness.renderers.mitsuba.native`
    Mitsuba's own samplers and their spp rules (no Mitsuba import);
:mod:`~harness.renderers.mitsuba.bridge`
    the ``samplerbench`` plugin that runs a shared sampler inside Mitsuba's kernels;
:mod:`~harness.renderers.mitsuba.conversion`
    scene spec -> Mitsuba scene dict;
:mod:`~harness.renderers.mitsuba.renderer`
    :class:`MitsubaRenderer` and the specialisation policy.
"""

from .loading import DEFAULT_VARIANT, load_mitsuba
from .native import NATIVE_PREFIX, NATIVE_SAMPLERS, is_native, native_sampler_names, native_spp_ok
from .renderer import MitsubaRenderer

__all__ = [
    "DEFAULT_VARIANT",
    "NATIVE_PREFIX",
    "NATIVE_SAMPLERS",
    "MitsubaRenderer",
    "is_native",
    "load_mitsuba",
    "native_sampler_names",
    "native_spp_ok",
]
