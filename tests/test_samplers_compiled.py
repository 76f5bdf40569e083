"""The samplers' compiled numpy paths against their array expressions, lane by lane.

Provenance: a sampler's ``_sample`` with a per-lane dimension array evaluates the
documented expression with numpy operations (``sobol_core``'s ``scrambled_sobol_u32``
through the byte tables' gathers, ``stratified``'s ``_cells`` / ``kensler_permute``, the
hashes of ``samplers._hash``); an integer dimension goes through the compiled loops of
``samplers._compiled``.  Both are integer arithmetic modulo 2^32 and an exact float
conversion, so they must agree bit for bit; the pinned values in
``tests/test_samplers_pinned.py`` fix the expressions themselves.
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


@pytest.mark.parametrize("name", ["random", "fixed"])
def test_hashed_samplers_compiled_values_equal_the_expression(name):
    rng = np.random.default_rng(5)
    s = samplers.create(name, seed=777)
    n = 40_000
    pixel = rng.integers(0, 2**32, n, dtype=np.uint64).astype(np.uint32)
    index = rng.integers(0, 2**32, n, dtype=np.uint64).astype(np.uint32)
    for d in [0, 1, 5, 1000, 2**31]:
        np.testing.assert_array_equal(s.sample(pixel, index, d), s.sample(pixel, index, np.full(n, d, np.uint32)))
    for pix in (pixel, np.full(n, 99, np.uint32)):  # one pixel: a one-entry pixel array
        got = s.sample_dims(pix, index, [0, 3, 2, 7])
        want = np.stack([s.sample(pix, index, np.full(n, d, np.uint32)) for d in [0, 3, 2, 7]], axis=1)
        np.testing.assert_array_equal(got, want)


# every branch of the strata: 1-4 (a table of all permutations), powers of two with a
# power-of-two grid (shifts), other powers of two (8 = 2 x 4 is a shift grid, 32 = 5 x 6
# + 2 is not), square and rectangular grids (9, 12), rows of two widths (5, 10, 17, 1000),
# cycle-walked permutations (every non-power of two above 4)
STRATA = [1, 2, 3, 4, 5, 8, 9, 10, 12, 16, 17, 32, 64, 100, 255, 256, 1000, 4096]


@pytest.mark.parametrize("spp", STRATA)
def test_stratified_compiled_values_equal_the_expression(spp):
    import warnings

    rng = np.random.default_rng(spp)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        s = samplers.create("stratified", seed=4242, spp=spp)
    n = 20_000
    pixel = rng.integers(0, 2**32, n, dtype=np.uint64).astype(np.uint32)
    index = rng.integers(0, 4 * spp, n, dtype=np.uint64).astype(np.uint32)  # 4 blocks of spp
    for d in [0, 1, 2, 3, 9, 40]:
        np.testing.assert_array_equal(
            s.sample(pixel, index, d), s.sample(pixel, index, np.full(n, d, np.uint32)), err_msg=f"dim {d}"
        )
    one = np.full(n, pixel[0], np.uint32)
    got = s.sample_dims(one, index, [0, 1, 5, 4])
    want = np.stack([s.sample(one, index, np.full(n, d, np.uint32)) for d in [0, 1, 5, 4]], axis=1)
    np.testing.assert_array_equal(got, want)
