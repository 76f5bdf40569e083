"""Contract and definition tests of the padded-Sobol', pmj02bn and blue-noise-dithered samplers.

Properties are tested from their definitions (elementary-interval counts of (0,m,2)-nets,
progressive prefixes, spectra of point sets and masks), not from the samplers' own outputs.
The contract classes here are picked up by test_samplers.py's every-sampler check.
"""

from __future__ import annotations

import numpy as np
import pytest
from test_samplers import SamplerContract

import samplers
from samplers import SamplerError
from samplers.analysis import elementary_intervals
from samplers.contract import grid

U32 = np.uint32


class TestPaddedSobol(SamplerContract):
    name = "padded_sobol"

    @pytest.mark.parametrize("seed", [0, 11])
    def test_every_pair_is_a_net_at_every_power_of_two(self, seed):
        # pbrt-v4's construction: each pair (2k, 2k+1) of a pixel's 2^m samples is one
        # Owen-scrambled (0, m, 2)-net (exactly one point per elementary interval of volume
        # 2^-m, Niederreiter 1992 def. 4.1), for every m up to 12, any pixel and seed
        for m in range(13):
            s = self.make(seed=seed, spp=2**m)
            px, ix = grid(3, 2**m)
            px = px * 101 + 7  # pixels far apart, not 0..2
            for d in (0, 2, 4, 10, 38):
                uv = s.sample_2d(px, ix, d).astype(np.float64).reshape(3, 2**m, 2)
                for p in range(3):
                    dev = elementary_intervals(uv[p], m)
                    assert not dev.any(), (seed, m, d, p, dev)

    def test_higher_pairs_differ_from_global_sobol(self):
        # what the padding buys: the global sequence's pair (4,5) is not a (0,m,2)-net at
        # 256 samples (its t is > 0), the padded one is
        px, ix = grid(1, 256)
        glob = samplers.create("sobol", seed=1).sample_2d(px, ix, 4).astype(np.float64)
        pad = self.make(seed=1, spp=256).sample_2d(px, ix, 4).astype(np.float64)
        assert elementary_intervals(glob, 8).any()
        assert not elementary_intervals(pad, 8).any()

    @pytest.mark.parametrize("spp", [3, 12, 100, 1000, 256])
    def test_index_permutation_is_a_permutation(self, spp):
        # any spp: the pixel's indices map one-to-one onto [0, spp) (cycle-walking); so each
        # 1D coordinate of the pixel is a permutation of the scrambled van der Corput set
        s = self.make(spp=spp)
        for p in (0, 7, 1000):
            v = s.sample(np.full(spp, p, U32), np.arange(spp, dtype=U32), 2).astype(np.float64)
            # dim 2 is van der Corput (Owen-scrambled): a permutation of [0, spp) of the
            # index puts exactly one value in each 1/2^k stratum of the first 2^k indices'
            # points; for the whole set of a power of two, every 1/spp stratum holds one
            assert len(np.unique(v)) == spp
        if spp & (spp - 1) == 0:
            assert sorted(np.floor(v * spp).astype(int).tolist()) == list(range(spp))

    def test_indices_past_spp_continue_in_blocks(self):
        # index >= spp: block b holds the Sobol' points b*spp .. (b+1)*spp-1 in a permuted
        # order, so each block of 2^m samples is again a net
        s = self.make(spp=64)
        for b in (1, 5):
            ix = np.arange(64 * b, 64 * (b + 1), dtype=U32)
            uv = s.sample_2d(np.full(64, 9, U32), ix, 2).astype(np.float64)
            assert not elementary_intervals(uv, 6).any()

    def test_needs_spp_and_warns_on_non_power_of_two(self):
        with pytest.raises(SamplerError, match="needs spp"):
            samplers.create("padded_sobol")
        with pytest.warns(UserWarning, match="power of two"):
            samplers.create("padded_sobol", spp=12)

    def test_drjit_symbolic_loop_non_power_of_two(self):
        # spp = 10 walks cycles in a drjit.while_loop nested in the bridge's dimension loop
        from samplers.contract import drjit_llvm, loop_mismatch

        if drjit_llvm() is None:
            pytest.fail("drjit.llvm cannot load")
        from drjit.llvm import ad

        with pytest.warns(UserWarning):
            s = samplers.create("padded_sobol", seed=5, spp=10)
        assert loop_mismatch(s, ad) is None


class TestPMJ02BN(SamplerContract):
    name = "pmj02bn"

    @pytest.mark.parametrize("m", [3, 6, 12])
    def test_every_prefix_of_every_pair_is_a_net(self, m):
        # progressive (0,2): every power-of-two prefix of a pixel's samples is a (0, k, 2)-net
        # in every pair (Christensen et al. 2018, sec. 5), whatever set and map were drawn
        s = self.make(spp=2**m)
        px, ix = grid(3, 2**m)
        for d in (0, 2, 10):
            uv = s.sample_2d(px * 53, ix, d).astype(np.float64).reshape(3, 2**m, 2)
            for p in range(3):
                for k in range(m + 1):
                    assert not elementary_intervals(uv[p, : 2**k], k).any(), (d, p, k)

    def test_every_table_set_is_progressive(self):
        # the generated tables themselves, all sets, every prefix up to 2^12 (the definition,
        # independent of the per-pixel maps)
        from samplers import pmj02bn

        t = pmj02bn.tables().reshape(pmj02bn.N_SETS, pmj02bn.SET_SIZE, 2).astype(np.float64) / 2.0**32
        for pts in t:
            for k in range(13):
                assert not elementary_intervals(pts[: 2**k], k).any(), k

    def test_less_low_frequency_power_than_pmj02(self):
        # blue-noise selection moves power out of the low frequencies: the mean periodogram
        # power over rings |f| <= sqrt(N)/2 (Ulichney's low band), averaged over the 16 table
        # sets, against 16 pixels of pmj02.  Measured (sets vs pixels, mean +- s.e.):
        # N = 64: 0.203 +- 0.012 vs 0.248 +- 0.009; N = 1024: 0.142 +- 0.004 vs
        # 0.162 +- 0.005 (at 4096 they are equal: 0.155 vs 0.147), so the test asserts
        # "lower" at 64 and 1024 only; both sides are fixed point sets (deterministic).
        from samplers import pmj02bn
        from samplers.analysis import periodogram

        t = pmj02bn.tables().reshape(pmj02bn.N_SETS, pmj02bn.SET_SIZE, 2).astype(np.float64) / 2.0**32
        s = samplers.create("pmj02", seed=1)
        px, ix = grid(pmj02bn.N_SETS, 1024)
        ref = s.sample_2d(px, ix, 0).astype(np.float64).reshape(pmj02bn.N_SETS, 1024, 2)
        for n in (64, 1024):
            r = int(np.sqrt(n) / 2)
            bn = np.mean([periodogram(p[:n], r)[1].mean() for p in t])
            pm = np.mean([periodogram(p[:n], r)[1].mean() for p in ref])
            assert bn < pm, (n, bn, pm)

    def test_table_cache_round_trip(self, tmp_path, monkeypatch):
        # the cache file holds the generated table; a damaged file is regenerated
        from samplers import pmj02bn

        monkeypatch.setenv("SAMPLERBENCH_CACHE", str(tmp_path))
        small = pmj02bn.tables(n_sets=2, log4=2, candidates=4)
        path = tmp_path / "samplers" / f"{pmj02bn.table_key(2, 2, 4)}.npy"
        assert path.is_file() and np.array_equal(np.load(path), small)
        pmj02bn._TABLES.clear()
        path.write_bytes(b"junk")
        again = pmj02bn.tables(n_sets=2, log4=2, candidates=4)
        assert np.array_equal(again, small)


class TestSobolBlueNoiseDither(SamplerContract):
    # every pixel draws pixel 0's Sobol' points, toroidally shifted by its mask offsets
    name = "sobol"
    params: dict = {"dither": "blue_noise", "width": 16}


class TestPMJ02BNBlueNoiseDither(SamplerContract):
    # the pbrt-v4 PMJ02BNSampler arrangement: one pmj02bn set per pair, blue-noise shifts
    name = "pmj02bn"
    params: dict = {"dither": "blue_noise", "width": 16, "dither_size": 16}


class TestPaddedSobolBlueNoiseDither(SamplerContract):
    name = "padded_sobol"
    params: dict = {"dither": "blue_noise", "width": 8}


def test_masks_are_blue_and_complete():
    # void-and-cluster masks: each a permutation of the ranks 0 .. S^2-1 (a dither array),
    # and blue: the share of the (mean-free) mask's power below 1/4 cycle per pixel,
    # measured 0.0015 .. 0.0019 for the eight 64^2 masks, against 0.193 for white noise
    # (the share of frequency bins below the cut-off); bound 0.02, 10x the measured
    from samplers import bluenoise

    m = bluenoise.masks(64).reshape(-1, 64, 64)
    white = bluenoise.white_low_frequency_share((64, 64))
    assert abs(white - 0.1934) < 1e-3
    for k in m:
        assert np.array_equal(np.sort(k.ravel()), np.arange(64 * 64))
        assert bluenoise.low_frequency_share(k) < 0.02
    # white noise of the same size measures its expected share (check of the statistic)
    rng = np.random.default_rng(0)
    shares = [bluenoise.low_frequency_share(rng.random((64, 64))) for _ in range(20)]
    assert abs(np.mean(shares) - white) < 0.01


def test_mask_generation_deterministic_and_cached(tmp_path, monkeypatch):
    from samplers import bluenoise

    monkeypatch.setenv("SAMPLERBENCH_CACHE", str(tmp_path))
    a = bluenoise.void_and_cluster(16, np.random.default_rng([1, 2]))
    b = bluenoise.void_and_cluster(16, np.random.default_rng([1, 2]))
    assert np.array_equal(a, b)
    m = bluenoise.masks(8, 2)
    assert (tmp_path / "samplers" / f"{bluenoise.mask_key(8, 2)}.npy").is_file()
    bluenoise._MASKS.clear()
    assert np.array_equal(bluenoise.masks(8, 2), m)


def test_dithered_pixels_share_one_shifted_set():
    # blue-noise dithering (Georgiev & Fajardo 2016): pixel p's samples are pixel 0's
    # undithered set shifted by one offset per dimension, mod 1
    s = samplers.create("sobol", seed=4, spp=16, dither="blue_noise", width=8)
    base = samplers.create("sobol", seed=4, spp=16)
    ix = np.arange(16, dtype=U32)
    b0 = base.sample(np.zeros(16, U32), ix, 3).astype(np.float64)
    for p in (0, 5, 63):
        v = s.sample(np.full(16, p, U32), ix, 3).astype(np.float64)
        shift = (v - b0) % 1.0
        assert np.ptp(shift) < 1e-6 or np.ptp((shift + 0.5) % 1.0) < 1e-6


def test_dithered_neighbour_offsets_are_anticorrelated():
    # the offsets of a 64x64 image are the mask values: neighbouring pixels' offsets
    # correlate negatively (a blue mask); 4096 pixels, the correlation's s.e. is 1/64
    s = samplers.create("pmj02", seed=2, spp=1, dither="blue_noise", width=64)
    px = np.arange(64 * 64, dtype=U32)
    v = s.sample(px, np.zeros_like(px), 0).astype(np.float64).reshape(64, 64)
    off = (v - v[0, 0]) % 1.0
    c = np.exp(2j * np.pi * off)  # circular: offsets live on the torus
    r = np.real(np.mean(c * np.conj(np.roll(c, 1, 1))))
    assert r < -0.2, r


def test_dither_bad_input():
    with pytest.raises(SamplerError, match="unknown dither") as e:
        samplers.create("sobol", dither="bluenoise", width=8)
    assert e.value.key == "dither" and "none, blue_noise" in str(e.value)
    with pytest.raises(SamplerError, match="power of two") as e:
        samplers.create("pmj02", dither="blue_noise", dither_size=48, width=8)
    assert e.value.key == "dither_size"
    with pytest.raises(SamplerError, match="needs the image width"):
        samplers.create("pmj02", dither="blue_noise")
    with pytest.raises(SamplerError, match="needs dither"):
        samplers.create("sobol", dither_size=32)


def test_dither_none_keeps_values_and_identity():
    # dither: none is the sampler itself (same bits, same description)
    a = samplers.create("sobol", seed=3, spp=16, dither="none")
    b = samplers.create("sobol", seed=3, spp=16)
    px, ix = grid(4, 16)
    assert np.array_equal(a.sample(px, ix, 5), b.sample(px, ix, 5))
    assert a.describe() == b.describe()
    assert samplers.with_image_size("sobol", {}, 16, 8) == {}
    assert samplers.with_image_size("sobol", {"dither": "blue_noise"}, 16, 8)["width"] == 16
