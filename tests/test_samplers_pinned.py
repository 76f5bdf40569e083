"""Pinned sampler values: the speed work on samplers/ must not change a single bit.

Provenance: the digests below were produced by the samplers of 2026-12-14 (before the
division/hash speed-ups), by the very function in this file.  The inputs
cover scalar dims (incl. past-table dims 1000, 1024, 5000), ``sample_dims`` and per-lane
dims, with edge indices 0, 1 and spp-1.  numpy == Dr.Jit is asserted in test_samplers.py,
so pinning numpy pins both backends.  Exact equality (sha256 of the float32 bytes): the
contract is bit-identical values, so there is no tolerance.  Exception: stratified's two
digests are those of its Kensler-hash stratum permutation, which replaced the swap-or-not
shuffle on purpose (other values; their statistics in tests/test_stratified_permutation.py).
"""

from __future__ import annotations

import hashlib
import json
import warnings

import numpy as np
import pytest

import samplers

DIMS = [0, 1, 2, 3, 4, 5, 6, 7, 8, 13, 31, 32, 33, 999, 1000, 1023, 1024, 5000]

PINS = {
    ("random", "{}", None): "ffd5cf952ec143447630c591f3669837",
    ("fixed", "{}", None): "255981555896e1b8ec2d2a3d4a3ebbba",
    ("stratified", "{}", 10): "237c15eef16c9809a095c6e1e066836c",
    ("stratified", "{}", 64): "98f4684e39478c19b829dca5b2b90783",
    ("halton", '{"randomization": "none"}', 64): "11b0504529a6bc7dad55500abb43aa2d",
    ("halton", '{"randomization": "rotation"}', 64): "89b78cda40266cb4892c5ec9a502d54f",
    ("halton", '{"randomization": "permute"}', 64): "a2f9ed43a8b8a6d631073d26547c0e13",
    ("halton", '{"randomization": "owen"}', 64): "a4dcaf2e7cb98bf484d3c582f95332eb",
    ("halton", '{"randomization": "permute"}', None): "2541a2098b1e3f4d46da94ca32dbf645",
    ("halton", '{"randomization": "owen"}', 1000): "6c68fd0eccda0b3a683c859ebf3eb228",
    ("halton_fixed", "{}", None): "d438b72f85c28b199213afa6657e88ac",
    ("sobol", "{}", 64): "0ac9ca8d5c6b787ed233b966f2853253",
    ("sobol", "{}", 10): "d1dbe1e9652763cc3c70202466b00a7e",
    ("lattice", "{}", 64): "abc2824bc1edd82a5679bcdfe4e38b57",
    ("lattice", "{}", 1000): "05d1c810d52b4930fc7e4f5d4111c2d8",
    ("pmj02", "{}", 64): "57bdc79c7d6c4404a7a5a718fcab8657",
    ("zsobol", '{"height": 8, "width": 8}', 16): "c62256a393403d9b53a5a69c072ddc60",
    # padded_sobol: pinned when it was added (integer arithmetic only).  pmj02bn and the
    # dithered samplers are not pinned here: their tables and masks are generated with
    # float64 arithmetic (distances, FFT energies) whose last bits may differ between
    # numpy builds; their tests check the definitions instead
    ("padded_sobol", "{}", 64): "68bb44e09aa099d3545dc666cd61f29e",
    ("padded_sobol", "{}", 10): "1280d8c838df5a6f760cc0f07552a9d7",
}


def digest(name, params, spp):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # sobol/pmj02 warn on non-power-of-two spp
        s = samplers.create(name, seed=7, spp=spp, **params)
    rng = np.random.default_rng(123)
    n = 4099  # not a multiple of any SIMD width or chunk size
    pixel = rng.integers(0, 64, n).astype(np.uint32)
    index = rng.integers(0, spp or 4096, n).astype(np.uint32)
    index[:3] = [0, 1, (spp or 4096) - 1]
    h = hashlib.sha256()
    for d in DIMS:
        h.update(s.sample(pixel, index, d).tobytes())
    h.update(s.sample_dims(pixel, index, DIMS).tobytes())
    dl = rng.choice(np.array(DIMS, dtype=np.uint32), n)
    h.update(s.sample(pixel, index, dl).tobytes())
    return h.hexdigest()[:32]


@pytest.mark.parametrize("name,params,spp", list(PINS))
def test_values_unchanged(name, params, spp):
    assert digest(name, json.loads(params), spp) == PINS[(name, params, spp)]


@pytest.mark.parametrize("name,params,spp", list(PINS))
def test_single_pixel_fast_path_same_values(name, params, spp):
    # a chunk whose lanes all share one pixel hashes the pixel once (base._uniform_or_lanes);
    # it must give the per-lane values bit for bit (compared with a batch whose last lane
    # has another pixel, which takes the per-lane path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        s = samplers.create(name, seed=3, spp=spp, **json.loads(params))
    rng = np.random.default_rng(5)
    n = 5000
    index = rng.integers(0, spp or 4096, n + 1).astype(np.uint32)
    same = np.full(n, 17, np.uint32)
    mixed = np.append(same, np.uint32(18))
    for d in (0, 1, 2, 7, 1000, 1024):
        got = s.sample(same, index[:n], d)
        assert got.shape == (n,)
        np.testing.assert_array_equal(got, s.sample(mixed, index, d)[:n], err_msg=f"dim {d}")
    np.testing.assert_array_equal(s.sample_dims(same, index[:n], range(6)), s.sample_dims(mixed, index, range(6))[:n])


def test_reverse_bits_numpy_paths():
    # numpy reverses by a 16-bit table (one lookup when all values < 2^16); both must equal
    # the five-swap definition used by Dr.Jit
    from samplers._hash import _reverse_swaps, reverse_bits32

    rng = np.random.default_rng(9)
    big = rng.integers(0, 2**32, 10000, dtype=np.uint64).astype(np.uint32)
    big[:4] = [0, 1, 2**31, 2**32 - 1]
    small = np.arange(65536, dtype=np.uint32)
    for x in (big, small, small[:10]):
        np.testing.assert_array_equal(reverse_bits32(x), _reverse_swaps(x))
    assert reverse_bits32(np.array([1], np.uint32))[0] == 2**31


@pytest.mark.parametrize("randomization", ["permute", "owen"])
@pytest.mark.parametrize("spp", [2**20, 1000, None])
def test_halton_one_pixel_prefix_tables(randomization, spp):
    # one pixel with many indices tabulates the first digits per residue (halton
    # _prefix_digits); a chunk-crossing batch (> 32768 lanes) incl. indices >= spp must
    # equal the per-lane path bit for bit
    s = samplers.create("halton", seed=4, spp=spp, randomization=randomization)
    rng = np.random.default_rng(8)
    n = 40000
    index = rng.integers(0, 2 * (spp or 2**20), n + 1).astype(np.uint32)
    index[:3] = [0, 1, 2**32 - 1]
    same = np.full(n, 3, np.uint32)
    mixed = np.append(same, np.uint32(4))
    for d in (0, 1, 2, 5, 40, 999):
        np.testing.assert_array_equal(s.sample(same, index[:n], d), s.sample(mixed, index, d)[:n], err_msg=f"dim {d}")
