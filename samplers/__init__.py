"""The shared sampler module: pure, counter-based samplers for rendering.

>>> import samplers, numpy as np
>>> s = samplers.create("halton", seed=0, spp=16, randomization="owen")
>>> u = s.sample(np.arange(4, dtype=np.uint32), np.zeros(4, np.uint32), 0)
>>> uv = s.sample_2d(np.arange(4, dtype=np.uint32), np.zeros(4, np.uint32), 2)   # (4, 2)

The value for ``(seed, pixel, index, dim)`` never depends on call order, batch split or
process.  The same arithmetic runs on numpy ``uint32`` arrays and on Dr.Jit ``UInt32``
arrays (``dim`` may then be a per-lane array), bit for bit.  Imports numpy only.

=================  ===========================================================  ===========
name               construction                                                 dims table
=================  ===========================================================  ===========
``random``         hash of (seed, pixel, index, dim)                            unbounded
``fixed``          one random sequence reused in every pixel                    unbounded
``stratified``     ``spp`` equal-area jittered strata per dim pair (any spp)     unbounded
``halton``         radical inverse, randomization none|rotation|permute|owen    1000, then random
``halton_fixed``   unrandomized Halton, identical in every pixel                1000, then random
``sobol``          Owen-scrambled, shuffled Sobol' (Burley 2020); scramble=     1024, then random
``pmj02``          stochastic progressive multi-jittered (0,2) per dim pair      unbounded
``zsobol``         Morton-ordered global Sobol' (Ahmed & Wonka 2020); width=    unbounded
``padded_sobol``   Owen-scrambled Sobol' dims 0-1 per dim pair, permuted index  unbounded
``pmj02bn``        pmj02 with blue-noise selection, generated tables (cached)   unbounded
``lattice``        CBC rank-1 lattice, random shift per pixel                   32, then random
``points``         precomputed point sets from a file (.npy/.npz/UTK), tiled    file's, then random
=================  ===========================================================  ===========

Third-party samplers: entry points in the group ``samplerbench.samplers`` or references
``"package.module:Class"`` (:mod:`samplers.plugins`); ``samplers.contract`` is the suite
every sampler must pass (``samplerbench check-sampler``).  Writing one:
``docs/SAMPLERS.md``.

Needs ``spp``: ``stratified``, ``lattice``, ``zsobol``, ``padded_sobol``.  ``sobol``/``pmj02`` warn when spp is
not a power of two.  "then random" = dimensions past the table return independent
uniform values (a salted ``random`` hash).
"""

from . import (
    halton,  # noqa: F401,E402  (halton, halton_fixed)
    independent,  # noqa: F401  (registers random, fixed)
    lattice,  # noqa: F401,E402
    padded_sobol,  # noqa: F401,E402
    pmj02,  # noqa: F401,E402
    pmj02bn,  # noqa: F401,E402
    points,  # noqa: F401,E402  (precomputed point sets from files)
    sobol,  # noqa: F401,E402
    stratified,  # noqa: F401,E402
    xp,  # noqa: F401  (public array-namespace shim)
    zsobol,  # noqa: F401,E402
)
from ._hash import hash2, hash3, hash4, mix32, reverse_bits32
from .base import (
    INTEGRAND_CLASSES,
    Rate,
    Sampler,
    SamplerError,
    SamplerFacts,
    builtin_names,
    check_int,
    register,
    validate_class,
)
from .registry import create, facts, get_class, is_builtin, is_known, names, provenance, with_image_size

__all__ = [
    "INTEGRAND_CLASSES",
    "Rate",
    "Sampler",
    "SamplerError",
    "SamplerFacts",
    "builtin_names",
    "check_int",
    "create",
    "facts",
    "get_class",
    "hash2",
    "hash3",
    "hash4",
    "is_builtin",
    "is_known",
    "mix32",
    "names",
    "provenance",
    "register",
    "reverse_bits32",
    "validate_class",
    "with_image_size",
    "xp",
]
