"""Former private name of :mod:`samplers.xp` (kept so existing imports work)."""
from .xp import *  # noqa: F401,F403
from .xp import _const_divisor, _drjit_cache  # noqa: F401
