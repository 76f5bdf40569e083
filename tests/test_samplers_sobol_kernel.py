"""sobol's compiled numpy path against its array expression, lane by lane.

Provenance: :meth:`samplers.sobol.SobolSampler._sample` with a per-lane dimension array
evaluates the documented expression with numpy operations (``sobol_core``:
``scrambled_sobol_u32`` through the byte tables' gathers); an integer dimension goes
through the compiled loops of ``samplers._sobol_kernel``.  Both are integer arithmetic
modulo 2^32 and an exact float conversion, so they must agree bit for bit; the pinned
values in ``tests/test_samplers_pinned.py`` fix the expression itself.
"""

from __future__ import annotations

import numpy as np
import pytest

import samplers

DIMS = [0, 1, 2, 7, 100, 1023, 1024, 5000]  # >= 1024: the padding hash


@pytest.mark.parametrize("params", [{}, {"scramble": False}], ids=["owen", "shuffle-only"])
def test_compiled_values_equal_the_expression(params):
    rng = np.random.default_rng(11)
    s = samplers.create("sobol", seed=987654321, spp=64, **params)
    n = 70_000  # more than one of the sampler's lane chunks
    pixel = rng.integers(0, 2**32, n, dtype=np.uint64).astype(np.uint32)
    index = rng.integers(0, 2**32, n, dtype=np.uint64).astype(np.uint32)
    for d in DIMS:
        compiled = s.sample(pixel, index, d)
        expression = s.sample(pixel, index, np.full(n, d, np.uint32))
        np.testing.assert_array_equal(compiled, expression, err_msg=f"dim {d}")
    both = s.sample_dims(pixel, index, DIMS)
    np.testing.assert_array_equal(both, np.stack([s.sample(pixel, index, d) for d in DIMS], axis=1))


def test_one_pixel_broadcast_and_small_indices():
    # every lane in one pixel: the sampler hands the kernel a one-entry pixel array
    s = samplers.create("sobol", seed=3, spp=4096)
    index = np.arange(4096, dtype=np.uint32)
    for p in (0, 12345, 2**32 - 1):
        pixel = np.full(4096, p, np.uint32)
        got = s.sample_dims(pixel, index, range(6))
        want = np.stack([s.sample(pixel, index, np.full(4096, d, np.uint32)) for d in range(6)], axis=1)
        np.testing.assert_array_equal(got, want)
