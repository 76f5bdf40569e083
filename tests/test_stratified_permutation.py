"""The stratified sampler's stratum permutation (Kensler's hash, cycle-walked, two rounds).

What the sampler's estimates rely on: the permutation is a bijection of [0, n) for every
key (each stratum once per pixel and dimension pair), the stratum an index gets is
uniform over keys (unbiased cross-pair terms), the pairing of two dimension pairs' strata
is uniform over pairs of strata, and numpy and Dr.Jit give the same bits, inside a
symbolic loop too (the Mitsuba bridge).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from samplers._hash import mix32
from samplers.contract import drjit_llvm
from samplers.stratified import TABLE_MAX, kensler_permute
from samplers.xp import NUMPY

SIZES = [1, 2, 3, 4, 5, 7, 10, 16, 17, 31, 64, 100, 129]


def _keys(k, salt=12345):
    return mix32(np.arange(k, dtype=np.uint32) * np.uint32(2654435761) + np.uint32(salt))


@pytest.mark.parametrize("n", list(range(1, 40)) + [64, 100, 127, 128, 129, 1000])
def test_bijection_for_every_key(n):
    keys = _keys(20, salt=n)
    i = np.tile(np.arange(n, dtype=np.uint32), keys.size)
    out = kensler_permute(NUMPY, i, n, np.repeat(keys, n)).reshape(keys.size, n)
    assert (np.sort(out, axis=1) == np.arange(n)).all()


@pytest.mark.parametrize("n", [3, 4, 10, 16, 33])
def test_index_stratum_and_pairing_are_uniform(n):
    # chi-square at 40000 keys; the threshold p > 1e-4 over the 10 tests of this file
    # (5 sizes x 2) falsely fails with probability 1e-3.  The published listing (one hash
    # application, rotation by the key itself) fails both: at n = 10 the stratum of index 0
    # has p = 1e-102 at 10^6 keys, the pairing at n = 16 a chi-square / dof of 10
    k = 40000
    a, b = _keys(k), _keys(k, salt=777)
    i = np.tile(np.arange(n, dtype=np.uint32), k)
    sa = kensler_permute(NUMPY, i, n, np.repeat(a, n)).reshape(k, n)
    sb = kensler_permute(NUMPY, i, n, np.repeat(b, n)).reshape(k, n)
    counts = np.bincount(sa[:, n // 2], minlength=n)
    assert stats.chisquare(counts).pvalue > 1e-4
    # pairing of pair A's strata with pair B's: stratum 0 and 1 of A -> strata of B,
    # uniform over the n (n - 1) ordered pairs of distinct strata
    pi = np.take_along_axis(sb, np.argsort(sa, axis=1), axis=1)
    cnt = np.bincount(pi[:, 0].astype(np.int64) * n + pi[:, 1], minlength=n * n).reshape(n, n)
    assert stats.chisquare(cnt[~np.eye(n, dtype=bool)]).pvalue > 1e-4


def test_small_sizes_use_the_exact_table():
    # n <= TABLE_MAX draws one of the n! permutations: every one of them occurs
    n = TABLE_MAX
    keys = _keys(5000)
    i = np.tile(np.arange(n, dtype=np.uint32), keys.size)
    out = kensler_permute(NUMPY, i, n, np.repeat(keys, n)).reshape(keys.size, n)
    assert len({tuple(r) for r in out.tolist()}) == 24


def test_numpy_equals_drjit_inside_a_symbolic_loop():
    llvm = drjit_llvm()
    if llvm is None:
        pytest.fail("drjit.llvm cannot load (set DRJIT_LIBLLVM_PATH to a libLLVM.so)")
    import drjit as dr

    from samplers.xp import DrJitXP

    xp = DrJitXP(llvm)
    m = 1000
    rng = np.random.default_rng(3)
    for n in SIZES:
        idx = rng.integers(0, n, m).astype(np.uint32)
        keys = _keys(m, salt=n)
        want = kensler_permute(NUMPY, idx, n, keys)

        # two loop steps, the permutation traced in the body (a nested while_loop where n
        # is not a power of two), keys varying per step
        def body(step, acc):
            k = llvm.UInt32(keys) ^ (step * 0x9E3779B9)
            return step + 1, acc + kensler_permute(xp, llvm.UInt32(idx), n, k) * (step + 1)

        _, acc = dr.while_loop((llvm.UInt32(0), llvm.UInt32(0)), lambda s, a: s < 2, body)
        keys1 = keys ^ np.uint32(0x9E3779B9)
        expect = want + kensler_permute(NUMPY, idx, n, keys1) * np.uint32(2)
        np.testing.assert_array_equal(np.asarray(acc, dtype=np.uint32), expect, err_msg=f"n={n}")


@pytest.mark.parametrize("spp", [4, 8, 16, 64, 256])
def test_power_of_two_grid_shifts_equal_the_cell_tables(spp):
    # the shift path (power-of-two nx and ny) must give the integers of the general
    # fixed-point tables, which the other spp use
    import samplers

    fast = samplers.create("stratified", seed=4, spp=spp)
    table = samplers.create("stratified", seed=4, spp=spp)
    table._shift = None
    rng = np.random.default_rng(spp)
    px = rng.integers(0, 1 << 20, 5000).astype(np.uint32)
    ix = rng.integers(0, 3 * spp, 5000).astype(np.uint32)
    dims = [0, 1, 2, 3, 9, 40]
    np.testing.assert_array_equal(fast.sample_dims(px, ix, dims), table.sample_dims(px, ix, dims))
    lanes = rng.choice(np.array(dims, dtype=np.uint32), 5000)
    np.testing.assert_array_equal(fast.sample(px, ix, lanes), table.sample(px, ix, lanes))
