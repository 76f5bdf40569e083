"""The shared sampler module: pure, counter-based samplers for rendering.

>>> import samplers, numpy as np
>>> s = samplers.create("random", seed=0, spp=16)
>>> u = s.sample(np.arange(4, dtype=np.uint32), np.zeros(4, np.uint32), 0)

Imports numpy only (Dr.Jit is used when Dr.Jit arrays are passed in).
"""
from .base import Sampler, SamplerError, create, get_class, names, register
from . import independent  # noqa: F401  (registers random, fixed)

__all__ = ["Sampler", "SamplerError", "create", "get_class", "names", "register"]
from . import halton  # noqa: F401,E402  (registers halton, halton_fixed)
from . import stratified  # noqa: F401,E402
from . import sobol  # noqa: F401,E402
from . import lattice  # noqa: F401,E402
from . import pmj02  # noqa: F401,E402
from . import zsobol  # noqa: F401,E402
