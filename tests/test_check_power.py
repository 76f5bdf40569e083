"""The injected regressions of the check's power study (harness.studies.check_power) do what they say.

The study itself (``python -m harness.studies.check_power``) renders ~100 runs and is run by hand;
its table is in docs/METHODS.md.  Here: the wrapped samplers, without rendering.
"""

import numpy as np
import pytest

import samplers
from harness.studies.check_power import INJECTIONS, _register_injected
from samplers.base import _REGISTRY


@pytest.fixture
def swap():
    """The injected samplers, registered for this test only: left in the process-wide
    registry they would be 'registered samplers' to every later test (the contract-class
    and Mitsuba kernel-cache tests iterate over samplers.names())."""
    before = set(_REGISTRY)
    try:
        yield _register_injected()
    finally:
        for name in set(_REGISTRY) - before:
            del _REGISTRY[name]


def test_injected_samplers(swap):
    assert set(swap) == set(INJECTIONS) and swap["stratified-is-random"] == {"stratified": ("random", {})}
    p = np.zeros(8, np.uint32)
    i = np.arange(8, dtype=np.uint32)
    # every sample used twice: index i draws what index i // 2 draws
    for name, (twin, _) in swap["every-sample-twice"].items():
        a = samplers.create(twin, seed=3, spp=8).sample_dims(p, i, (0, 1, 2))
        b = samplers.create(name, seed=3, spp=8).sample_dims(p, i // 2, (0, 1, 2))
        np.testing.assert_array_equal(a, b)
    # sobol without Owen scrambling: still a (0, m, 2)-net in dims 0-1 (16 points, one per
    # 4x4 box), but no longer the scrambled points
    name, params = swap["sobol-no-owen"]["sobol"]
    u = samplers.create(name, seed=1, spp=16, **params).sample_dims(
        np.zeros(16, np.uint32), np.arange(16, dtype=np.uint32), (0, 1)
    )
    boxes = (np.floor(u[:, 0] * 4) * 4 + np.floor(u[:, 1] * 4)).astype(int)
    assert sorted(boxes) == list(range(16))
    v = samplers.create("sobol", seed=1, spp=16).sample_dims(
        np.zeros(16, np.uint32), np.arange(16, dtype=np.uint32), (0, 1)
    )
    assert not np.allclose(np.sort(u[:, 0]), np.sort(v[:, 0]))
    # unscrambled: the 1D projection is a shifted grid k/16 + c
    frac = np.sort(u[:, 0]) * 16 % 1
    assert np.ptp(frac) < 1e-5


def test_sobol_scramble_switch():
    """``scramble`` defaults to on (bit-identical to no parameter: the pinned outputs in
    tests/test_samplers_pinned.py cover that path); off, the per-lane path (Mitsuba
    bridge) and the vectorised path agree bit for bit; a non-bool is a SamplerError."""
    from samplers.base import SamplerError

    p = (np.arange(64, dtype=np.uint32) * 7) % 5
    i = np.arange(64, dtype=np.uint32)
    dims = (0, 1, 5)
    a = samplers.create("sobol", seed=2, spp=64).sample_dims(p, i, dims)
    b = samplers.create("sobol", seed=2, spp=64, scramble=True).sample_dims(p, i, dims)
    np.testing.assert_array_equal(a, b)
    off = samplers.create("sobol", seed=2, spp=64, scramble=False)
    c = off.sample_dims(p, i, dims)
    lanes = np.stack([off.sample(p, i, np.full(64, d, np.uint32)) for d in dims], axis=-1)
    np.testing.assert_array_equal(c, lanes)
    assert not np.array_equal(a, c)
    assert off.describe()["scramble"] is False and "scramble" not in samplers.create("sobol").describe()
    with pytest.raises(SamplerError, match="scramble"):
        samplers.create("sobol", seed=0, scramble="yes")
