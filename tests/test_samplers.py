"""Sampler contract tests: one base class inherited per sampler (SciPy QMCEngineTests style),
plus published values, bad input and the numpy == Dr.Jit check."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy import stats

import samplers
from samplers import SamplerError

U32 = np.uint32


from samplers.contract import SamplerContract as _LibraryContract, grid  # noqa: E402


class SamplerContract(_LibraryContract):
    """The library contract (samplers/contract.py, also behind ``check-sampler``), run by
    pytest for every built-in configuration; built-ins also declare every rate class."""

    def skip(self, reason):
        pytest.skip(reason)

    def test_declares_every_integrand_class(self):
        f = samplers.facts(self.name, self.params)
        assert set(f.mse_rates) == set(samplers.INTEGRAND_CLASSES)
        for rate in f.mse_rates.values():
            assert len(rate.citation) > 20
        # a rendered pixel's slowest rate: MC's N^-1 for a randomized sampler, no decay
        # (a bias) for a deterministic one
        assert f.mse_rate("rendering").slowest == (-1.0 if f.randomized else 0.0)


class TestRandom(SamplerContract):
    name = "random"


class TestFixed(SamplerContract):
    name = "fixed"
    n_pixels, spp = 1, 16384  # all pixels share one sequence: histogram one pixel's points
    randomized_per_pixel = False

    def test_identical_in_every_pixel(self):
        s = self.make()
        px, ix = grid(5, 8)
        v = s.sample(px, ix, 4).reshape(5, 8)
        assert (v == v[0]).all()


class TestStratified(SamplerContract):
    name = "stratified"

    @pytest.mark.parametrize("spp", [1, 2, 7, 10, 16, 33])
    def test_one_sample_per_stratum(self, spp):
        # the documented equal-area rows: every stratum holds exactly one sample per pair
        s = self.make(spp=spp)
        rows = s.grid()
        assert sum(rows) == spp and len(rows) == spp // int(np.sqrt(spp))
        heights = np.array(rows) / spp
        y_edges = np.concatenate([[0], np.cumsum(heights)])
        px, ix = grid(6, spp)
        for d in (0, 2, 6):
            uv = s.sample_2d(px, ix, d).astype(np.float64).reshape(6, spp, 2)
            for p in range(6):
                r = np.searchsorted(y_edges, uv[p, :, 1], side="right") - 1
                c = np.floor(uv[p, :, 0] * np.array(rows)[r]).astype(int)
                cell = np.cumsum([0] + rows)[r] + c
                assert sorted(cell.tolist()) == list(range(spp)), (spp, d, p)

    def test_index_past_spp_continues_in_stratified_blocks(self):
        s = self.make(spp=9)
        px = np.zeros(27, U32)
        ix = np.arange(27, dtype=U32)
        x = s.sample(px, ix, 0).reshape(3, 9)
        y = s.sample(px, ix, 1).reshape(3, 9)
        for blk in range(3):
            cell = (np.floor(x[blk] * 3) + 3 * np.floor(y[blk] * 3)).astype(int)
            assert sorted(cell.tolist()) == list(range(9))
        assert not np.array_equal(x[0], x[1])

    def test_pairs_decorrelated(self):
        # stratum of pair (0,1) vs pair (2,3) in a pixel: independent permutations, so the
        # two stratum indices are uncorrelated across samples
        s = self.make(spp=16)
        px, ix = grid(256, 16)
        a = np.floor(s.sample(px, ix, 0) * 4) + 4 * np.floor(s.sample(px, ix, 1) * 4)
        b = np.floor(s.sample(px, ix, 2) * 4) + 4 * np.floor(s.sample(px, ix, 3) * 4)
        r = np.corrcoef(a, b)[0, 1]
        assert abs(r) < 5 / np.sqrt(a.size)

    def test_needs_spp(self):
        with pytest.raises(ValueError, match="needs spp"):
            samplers.create("stratified")


class HaltonContract(SamplerContract):
    name = "halton"

    def test_one_dimensional_strata(self):
        # the first b^k points of the radical inverse in base b have one point in each
        # interval [j/b^k, (j+1)/b^k); digit scrambles (permute, owen) keep that, a
        # rotation shifts the intervals cyclically (checked on the shifted grid)
        for d, b, k in ((0, 2, 5), (1, 3, 3), (2, 5, 2)):
            s = self.make(spp=b**k)
            px, ix = grid(4, b**k)
            v = s.sample(px, ix, d).astype(np.float64).reshape(4, b**k)
            for p in range(4):
                vv = v[p]
                if self.params.get("randomization", "none") in ("none", "rotation"):
                    # unscrambled points sit on the grid j/b^k up to the 2^-24 truncation
                    vv = (vv - vv.min()) % 1.0
                    cells = np.rint(vv * b**k).astype(int) % b**k
                else:
                    cells = np.floor(vv * b**k).astype(int)
                assert sorted(cells.tolist()) == list(range(b**k)), (d, p)

    def test_dims_past_prime_table_are_independent_padding(self):
        s = self.make()
        px, ix = grid(64, 256)
        v = s.sample(px, ix, 1000).astype(np.float64)
        counts = np.bincount((v * 32).astype(int), minlength=32)
        chi2 = ((counts - v.size / 32) ** 2 / (v.size / 32)).sum()
        assert stats.chi2.sf(chi2, 31) > 1e-6
        assert abs(np.corrcoef(v, s.sample(px, ix, 0))[0, 1]) < 5 / np.sqrt(v.size)
        assert abs(np.corrcoef(v, s.sample(px, ix, 1001))[0, 1]) < 5 / np.sqrt(v.size)
        lanes = s.sample(px[:50], ix[:50], np.array([999, 1000, 5000, 2, 1] * 10, U32))
        assert lanes[1] == v[1] and lanes[0] == s.sample(px[:1], ix[:1], 999)[0]


class TestHaltonNone(HaltonContract):
    params = {"randomization": "none"}
    n_pixels, spp = 1, 16384
    randomized_per_pixel = False


class TestHaltonFixed(HaltonContract):
    name = "halton_fixed"
    n_pixels, spp = 1, 16384
    randomized_per_pixel = False

    def test_equals_halton_none(self):
        px, ix = grid(3, 50)
        for d in (0, 1, 7, 30):
            np.testing.assert_array_equal(
                samplers.create("halton_fixed").sample(px, ix, d),
                samplers.create("halton", randomization="none").sample(px, ix, d),
            )


class TestHaltonRotation(HaltonContract):
    params = {"randomization": "rotation"}


class TestHaltonPermute(HaltonContract):
    params = {"randomization": "permute"}


class TestHaltonOwen(HaltonContract):
    params = {"randomization": "owen"}

    def test_index_past_spp_is_defined_and_uniform(self):
        # index digits above spp's digit count seed the tail hash: still uniform values
        s = self.make(spp=4)
        px, ix = grid(1, 8192)
        v = s.sample(px, ix, 0).astype(np.float64)
        counts = np.bincount((v * 16).astype(int), minlength=16)
        chi2 = ((counts - v.size / 16) ** 2 / (v.size / 16)).sum()
        assert stats.chi2.sf(chi2, 15) > 1e-6
        assert np.unique(v).size > 8000


class TestSobol(SamplerContract):
    name = "sobol"

    @pytest.mark.parametrize("m", [0, 1, 4, 7, 10])
    def test_elementary_intervals_dims01(self, m):
        # Sobol' dims 0-1 are a (0,2)-sequence; Owen scrambling and the aligned block chosen
        # by the shuffle keep the (0, m, 2)-net property exactly (pbrt-v4 samplers_test)
        from samplers.analysis import elementary_intervals

        s = self.make(spp=2**m)
        px, ix = grid(5, 2**m)
        for p in range(5):
            sl = slice(p * 2**m, (p + 1) * 2**m)
            uv = s.sample_2d(px[sl], ix[sl], 0)
            assert not elementary_intervals(uv, m).any(), (m, p)

    def test_warns_on_non_power_of_two(self):
        with pytest.warns(UserWarning, match="power of two"):
            samplers.create("sobol", spp=10)
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            samplers.create("sobol", spp=64)

    def test_dims_past_table_are_padding(self):
        s = self.make()
        px, ix = grid(64, 256)
        v = s.sample(px, ix, 1024).astype(np.float64)
        counts = np.bincount((v * 32).astype(int), minlength=32)
        chi2 = ((counts - v.size / 32) ** 2 / (v.size / 32)).sum()
        assert stats.chi2.sf(chi2, 31) > 1e-6
        assert abs(np.corrcoef(v, s.sample(px, ix, 0))[0, 1]) < 5 / np.sqrt(v.size)


class TestLattice(SamplerContract):
    name = "lattice"

    @pytest.mark.parametrize("n", [7, 10, 64, 256])
    def test_rank1_lattice_structure(self, n):
        # after removing the pixel's shift, x_d * n is the integer (i z_d mod n): every 1-D
        # projection has one point per interval [j/n, (j+1)/n) (gcd(z_d, n) = 1)
        from samplers.lattice import generating_vector

        z = generating_vector(n)
        assert all(np.gcd(int(c), n) == 1 for c in z) and z[0] == 1
        s = self.make(spp=n)
        px, ix = grid(3, n)
        for d in (0, 1, 4):
            v = s.sample(px, ix, d).astype(np.float64).reshape(3, n)
            for p in range(3):
                k = np.rint(((v[p] - v[p, 0]) % 1.0) * n).astype(int) % n
                np.testing.assert_array_equal(k, (np.arange(n) * int(z[d])) % n)

    def test_cbc_beats_random_generating_vectors(self):
        # the CBC vector's P_2 criterion must beat the median of random vectors (n = 64)
        from samplers.lattice import generating_vector

        n, dims = 64, 6
        k = np.arange(n)

        def p2(z):
            x = (k[:, None] * np.asarray(z)[None, :dims] % n) / n
            w = 0.8 ** np.arange(dims)
            return np.prod(1 + w * 2 * np.pi**2 * (x * x - x + 1 / 6), axis=1).mean() - 1

        rng = np.random.default_rng(0)
        odd = np.arange(1, n, 2)
        rand = [p2(np.concatenate([[1], rng.choice(odd, dims - 1)])) for _ in range(200)]
        assert p2(generating_vector(n)) < np.median(rand)

    def test_needs_spp_and_limit(self):
        with pytest.raises(ValueError, match="needs spp"):
            samplers.create("lattice")
        with pytest.raises(SamplerError, match="too large"):
            samplers.create("lattice", spp=2**25)


class TestPMJ02(SamplerContract):
    name = "pmj02"

    @pytest.mark.parametrize("m", [2, 5, 8])
    def test_every_pair_and_prefix_is_a_net(self, m):
        # progressive: each power-of-two prefix of a pixel's samples is a (0, k, 2)-net,
        # in every dimension pair (Christensen et al. 2018, sec. 3)
        from samplers.analysis import elementary_intervals

        s = self.make(spp=2**m)
        px, ix = grid(3, 2**m)
        for d in (0, 2, 10):
            uv = s.sample_2d(px, ix, d).reshape(3, 2**m, 2)
            for p in range(3):
                for k in range(m + 1):
                    assert not elementary_intervals(uv[p, : 2**k], k).any(), (d, p, k)

    def test_warns_on_non_power_of_two(self):
        with pytest.warns(UserWarning, match="power of two"):
            samplers.create("pmj02", spp=12)


class TestZSobol(SamplerContract):
    name = "zsobol"
    params = {"width": 16, "height": 8}

    def test_morton_blocks_form_one_net(self):
        # Ahmed & Wonka 2020: the 4 pixels of an aligned 2x2 Morton block hold consecutive
        # samples of one (0,2)-sequence, so together they are a (0, m+2, 2)-net
        from samplers.analysis import elementary_intervals

        s = self.make(spp=16)
        w = self.params["width"]
        for bx, by in ((0, 0), (2, 4), (6, 2)):
            block = np.array([by * w + bx, by * w + bx + 1, (by + 1) * w + bx, (by + 1) * w + bx + 1], U32)
            px = np.repeat(block, 16)
            ix = np.tile(np.arange(16, dtype=U32), 4)
            for d in (0, 2):
                assert not elementary_intervals(s.sample_2d(px, ix, d), 6).any()
                assert not elementary_intervals(s.sample_2d(px[:16], ix[:16], d), 4).any()

    def test_needs_width_and_fits_32_bits(self):
        with pytest.raises(SamplerError, match="needs the image width"):
            samplers.create("zsobol", spp=4)
        with pytest.raises(SamplerError, match="32"):
            samplers.create("zsobol", spp=2**13, width=1024, height=1024)
        with pytest.raises(ValueError, match="width"):
            samplers.create("zsobol", spp=4, width=0)


class TestPoints(SamplerContract):
    """The built-in ``points`` sampler under the shared contract, on a tiled Sobol' file."""

    name = "points"
    params: dict = {}

    @pytest.fixture(autouse=True)
    def _file(self, tmp_path_factory):
        from scipy.stats import qmc

        path = tmp_path_factory.getbasetemp() / "contract_points.npy"
        if not path.exists():
            sets = [qmc.Sobol(8, seed=i).random(256) for i in range(6)]
            np.save(path, np.stack(sets).reshape(2, 3, 256, 8))
        self.params = {"file": str(path), "width": 16}

    def test_declares_every_integrand_class(self):
        # a point file carries no theory: no rates (convergence fits say "no expectation")
        assert samplers.facts("points", self.params).mse_rates == {}
        assert samplers.facts("points", {"shift": "none"}).randomized is False


def test_every_registered_sampler_has_a_contract_class():
    # adding a sampler to samplers/ without its contract tests fails here
    # (the newer samplers' contract classes live in test_samplers_new.py)
    import test_samplers_new

    covered = {
        c.name
        for c in [*globals().values(), *vars(test_samplers_new).values()]
        if isinstance(c, type) and issubclass(c, SamplerContract) and c.__name__.startswith("Test")
    }
    assert set(samplers.names()) <= covered, sorted(set(samplers.names()) - covered)


def test_facts_without_construction():
    # convergence fits read facts from a name and its row's params: no spp, no image size
    assert samplers.facts("zsobol").nested is False
    assert samplers.facts("halton").nested is False  # default: owen
    assert samplers.facts("halton", {"randomization": "rotation"}).nested is True
    assert samplers.facts("halton", {"randomization": "none"}).randomized is False
    assert samplers.facts("halton_fixed").randomized is False
    # the corrected rates: scrambled Halton's steep end is N^-2, not N^-3;
    # random digit permutations are not cited as Braaten-Weller's (deterministic) ones
    assert samplers.facts("halton").mse_rate("smooth").steepest == -2.0
    assert samplers.facts("sobol").mse_rate("smooth").steepest == -3.0
    perm = samplers.facts("halton", {"randomization": "permute"}).mse_rate("rendering").citation
    assert "deterministic" in perm and "Matou" in perm
    with pytest.raises(SamplerError) as e:
        samplers.facts("halton", {"randomization": "scramble"})
    assert e.value.key == "randomization" and "owen" in e.value.allowed
    with pytest.raises(SamplerError) as e:
        samplers.facts("nope")
    assert e.value.key == "name" and "sobol" in e.value.allowed


def test_validate_class_refuses_incomplete_samplers():
    class NoSample(samplers.Sampler):
        nested, randomized = True, True

    class Undeclared(samplers.Sampler):
        def _sample(self, xp, pixel, index, dim):
            return xp.to_float(index)

    class BadRates(Undeclared):
        nested, randomized = True, True
        mse_rates = {"smoth": samplers.Rate(-1, -1, "x")}

    for cls, what in (
        (int, "not a samplers.Sampler"),
        (NoSample, "_sample"),
        (Undeclared, "nested"),
        (BadRates, "mse_rates"),
    ):
        with pytest.raises(SamplerError, match=what):
            samplers.validate_class(cls)
    with pytest.raises(ValueError):
        samplers.Rate(-1.0, -2.0, "steepest above slowest")


def test_error_fields_name_the_parameter():
    cases = [
        (dict(name="halton", randomization="x"), "randomization"),
        (dict(name="sobol", foo=1), "foo"),
        (dict(name="random", seed=-1), "seed"),
        (dict(name="random", spp=0), "spp"),
        (dict(name="stratified"), "spp"),
        (dict(name="zsobol", spp=4), "width"),
        (dict(name="zsobol", spp=4, width=0), "width"),
        (dict(name="lattice", spp=2**25), "spp"),
        (dict(name="halton_fixed", randomization="owen"), "randomization"),
    ]
    for kw, key in cases:
        with pytest.raises(SamplerError) as e:
            samplers.create(kw.pop("name"), **kw)
        assert e.value.key == key, (kw, e.value.key)
        assert "\n" not in str(e.value)


def test_check_int():
    assert samplers.check_int(5, "n", 1) == 5 and samplers.check_int(None, "n", 1, allow_none=True) is None
    for bad in (0, -1, 1.0, True, "3"):
        with pytest.raises(SamplerError, match="n must be a positive integer") as e:
            samplers.check_int(bad, "n", 1)
        assert e.value.key == "n"
    with pytest.raises(SamplerError, match="must be < 2\\*\\*32"):
        samplers.check_int(2**32, "seed", 0, 2**32 - 1)


# --------------------------------------------------------------------------- published values
def test_halton_published_values():
    # Halton (1960) points in bases (2, 3) for indices 1..9, as listed e.g. by Niederreiter
    # (1992) and Wikipedia "Halton sequence"; our values are floor(x * 2^24) / 2^24.
    want = [
        (1 / 2, 1 / 3),
        (1 / 4, 2 / 3),
        (3 / 4, 1 / 9),
        (1 / 8, 4 / 9),
        (5 / 8, 7 / 9),
        (3 / 8, 2 / 9),
        (7 / 8, 5 / 9),
        (1 / 16, 8 / 9),
        (9 / 16, 1 / 27),
    ]
    s = samplers.create("halton_fixed")
    ix = np.arange(1, 10, dtype=U32)
    got = s.sample_2d(np.zeros(9, U32), ix, 0).astype(np.float64)
    np.testing.assert_allclose(got, np.array(want), rtol=0, atol=2**-24)
    assert (got <= np.array(want)).all()  # truncation, never rounding up


def test_halton_matches_scipy_unscrambled():
    # peer implementation: scipy.stats.qmc.Halton(scramble=False) uses the same primes in
    # the same dimension order; agreement to the 24-bit output grid
    from scipy.stats import qmc

    n, d = 2000, 12
    ref = qmc.Halton(d=d, scramble=False).random(n)
    s = samplers.create("halton_fixed")
    ix = np.arange(n, dtype=U32)
    got = np.stack([s.sample(np.zeros(n, U32), ix, k) for k in range(d)], 1).astype(np.float64)
    np.testing.assert_allclose(got, ref, rtol=0, atol=2**-24 + 1e-12)


def test_sobol_matches_scipy():
    # direction numbers (Joe-Kuo) equal SciPy's; the unscrambled sequence equals SciPy's
    # Gray-code-ordered output at index gray(k) = k ^ (k >> 1), exactly
    from scipy.stats import _sobol, qmc

    from samplers import sobol
    from samplers.xp import NUMPY

    v = np.zeros((1024, 32), dtype=U32)
    _sobol._initialize_v(v, dim=1024, bits=32)
    np.testing.assert_array_equal(sobol.direction_numbers(), v)
    x = qmc.Sobol(d=16, scramble=False, bits=32).random(512)
    k = np.arange(512, dtype=U32)
    ours = np.stack([sobol.sobol_u32(NUMPY, k ^ (k >> 1), d) for d in range(16)], 1) / 2**32
    np.testing.assert_array_equal(ours, x)


def test_stratified_variance_beats_independent_at_10spp():
    # the lecture's comparison at 10 paths per pixel: equal-area strata never increase
    # variance; on a smooth integrand (e^(x+y), integral (e-1)^2) the MSE over 2000
    # pixel replicates must be at least 3x lower (Mitchell 1996: jittered error falls
    # faster than N^-1; measured ratio ~6 at this seed)
    px, ix = grid(2000, 10)
    mse = {}
    for name in ("random", "stratified"):
        uv = samplers.create(name, seed=11, spp=10).sample_2d(px, ix, 0).astype(np.float64)
        est = np.exp(uv.sum(1)).reshape(2000, 10).mean(1)
        mse[name] = np.mean((est - (np.e - 1) ** 2) ** 2)
    assert mse["stratified"] * 3 < mse["random"]


# --------------------------------------------------------------------------- bad input
def test_unknown_name_lists_valid_names():
    with pytest.raises(SamplerError, match="unknown sampler 'nope'.*halton.*sobol.*stratified"):
        samplers.create("nope")


def test_unknown_randomization_lists_valid():
    with pytest.raises(SamplerError, match="randomization 'scramble'.*none, rotation, permute, owen"):
        samplers.create("halton", randomization="scramble")


def test_unknown_parameter():
    with pytest.raises(SamplerError, match="no parameter 'randomization'"):
        samplers.create("sobol", randomization="owen")
    assert issubclass(SamplerError, ValueError)


@pytest.mark.parametrize(
    "kw",
    [
        {"seed": -1},
        {"seed": 1.5},
        {"seed": 2**32},
        {"spp": -4},
        {"spp": 2**32},
        {"spp": 2.0},
        {"spp": 0},
        {"seed": True},
    ],
)
def test_bad_seed_spp(kw):
    with pytest.raises(ValueError):
        samplers.create("halton", **kw)


@pytest.mark.parametrize("dim", [-1, 1.0, "0", np.array([1, -2])])
def test_bad_dim(dim):
    s = samplers.create("random")
    with pytest.raises(ValueError):
        s.sample(np.zeros(2, U32), np.zeros(2, U32), dim)


def test_bad_pixel_index_arrays():
    s = samplers.create("random")
    with pytest.raises(ValueError, match="pixel"):
        s.sample(np.array([0.5, 1.0]), np.zeros(2, U32), 0)
    with pytest.raises(ValueError, match="index"):
        s.sample(np.zeros(2, U32), np.array([-1, 2]), 0)


def test_random_is_the_documented_hash():
    # the `random` sampler is Wellons' lowbias32 folded over (seed, pixel, index, dim), top
    # 24 bits; re-implemented here with Python integers (pins the definition, which the
    # renderers' cached references rely on)
    M = 0xFFFFFFFF

    def mix(x):
        x ^= x >> 16
        x = (x * 0x7FEB352D) & M
        x ^= x >> 15
        x = (x * 0x846CA68B) & M
        return x ^ (x >> 16)

    def combine(h, v):
        return mix(h ^ ((v + 0x9E3779B9 + (h << 6) + (h >> 2)) & M))

    def h4(a, b, c, d):
        return combine(combine(combine(mix((a + 0x3C6EF372) & M), b), c), d)

    s = samplers.create("random", seed=77)
    for p, i, d in [(0, 0, 0), (5, 3, 1), (123456, 65535, 17), (2**32 - 1, 2**31, 999)]:
        want = (h4(77, p, i, d) >> 8) / 2**24
        assert s.sample(np.array([p], U32), np.array([i], U32), d)[0] == np.float32(want)


def test_exact_integer_division_helpers():
    # per-lane division by invariant integers (Granlund & Montgomery 1994) and the float64-
    # estimate-plus-correction quotient must equal integer division exactly
    from samplers.halton import _FULL, PRIMES, udiv_scaled
    from samplers.xp import NUMPY, magic_divisor, udiv_magic

    rng = np.random.default_rng(3)
    q = np.concatenate(
        [
            np.array([0, 1, 2, 3, 2**31 - 1, 2**31, 2**32 - 2, 2**32 - 1], U32),
            rng.integers(0, 2**32, 4000, dtype=np.uint64).astype(U32),
        ]
    )
    for b in list(PRIMES[:40]) + list(PRIMES[-5:]) + [2**16 + 1]:
        m, ell = magic_divisor(int(b))
        qq = np.concatenate(
            [
                q,
                (np.arange(1, 50, dtype=np.uint64) * int(b) + np.array([-1, 0, 1])[:, None].astype(np.int64))
                .ravel()
                .clip(0, 2**32 - 1)
                .astype(U32),
            ]
        )
        got = udiv_magic(NUMPY, qq, np.full(qq.size, m, U32), np.full(qq.size, ell, U32))
        np.testing.assert_array_equal(got, qq // U32(b))
    B = _FULL.bpow[rng.integers(0, 1000, 4000)]
    R = (rng.random(4000) * B).astype(np.uint64)
    R[:3] = [0, 1, 0]
    R[3:6] = B[3:6] - 1
    num = R << np.uint64(32)
    np.testing.assert_array_equal(udiv_scaled(NUMPY, num, B, 1.0 / B.astype(np.float64)), (num // B).astype(U32))
    t = rng.integers(0, 2**32, 4000, dtype=np.uint64)
    np.testing.assert_array_equal(udiv_scaled(NUMPY, t, B, 1.0 / B.astype(np.float64)), (t // B).astype(U32))


def test_sample_dims_checks_dims_like_sample():
    # sample() and sample_dims() share one scalar-dim check (a dim >= 2**32 has no uint32 form)
    s = samplers.create("random", seed=0, spp=4)
    p = np.zeros(3, np.uint32)
    for call in (lambda: s.sample(p, p, 2**32), lambda: s.sample_dims(p, p, [0, 2**32])):
        with pytest.raises(ValueError, match="dim must be < 2"):
            call()
