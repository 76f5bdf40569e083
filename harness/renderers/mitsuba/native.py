"""Mitsuba's own samplers as comparison rows (``mitsuba:<plugin>``), without importing Mitsuba.

The table of plugins, the parameters each takes, and the rule its ``sample_count``
obeys (Mitsuba rounds other counts up, which would silently change spp; the renderer
refuses instead).  Used by config validation as well as the renderer.
"""

from __future__ import annotations

import math

#: Mitsuba's sampler plugins usable as comparison rows, with the parameters each
#: accepts besides ``sample_count``/``seed`` and the rule its ``sample_count`` obeys
#: (Mitsuba rounds other counts up, which would silently change spp; we refuse).
NATIVE_SAMPLERS: dict[str, dict] = {
    "independent": {"params": (), "rule": "any spp"},
    "stratified": {"params": ("jitter",), "rule": "spp a perfect square (1, 4, 9, 16, ...)"},
    "multijitter": {
        "params": ("jitter",),
        "rule": "spp = k*k, k*(k+1) or k*(k+2) (1, 2, 3, 4, 6, 8, 9, 12, 15, 16, ...)",
    },
    "orthogonal": {"params": ("jitter", "strength"), "rule": "spp the square of a prime (4, 9, 25, 49, 121, ...)"},
    "ldsampler": {"params": (), "rule": "spp a power of 4 (4, 16, 64, 256, ...)"},
}
NATIVE_PREFIX = "mitsuba:"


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
    plugin = plugin[len(NATIVE_PREFIX) :] if plugin.startswith(NATIVE_PREFIX) else plugin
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
