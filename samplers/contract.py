"""The sampler contract: properties every sampler must have, as one suite with two entry points.

:class:`SamplerContract` holds the checks (``test_*`` methods that ``assert``).  The
built-ins' pytest classes inherit it (``tests/test_samplers.py``, one subclass per sampler
configuration, SciPy ``QMCEngineTests`` style); :func:`run_contract` runs the same methods
against any sampler -- built-in, entry-point plugin or ``"module:Class"`` reference -- for
``samplerbench check-sampler``, and reports each as passed, failed (with the assertion's
reason) or not applicable.

What is checked (each a method below): values in [0, 1) as float32; purity (same bits in
any batch split, order or per-lane dimension, and from a fresh instance); ``sample_dims``
equal to ``sample``; shapes, scalars and empty input; uniform marginals (chi-square);
no correlation between dimensions; seeds change the values exactly when ``randomized``;
dimensions past ``max_dims`` are defined padding; ``nested`` as declared (both ways);
declared facts well-formed; stratification where the class claims it
(:attr:`Sampler.stratification`); the declared smooth / discontinuous MSE rates on two
known-answer integrands; numpy equal to Dr.Jit bit for bit, also inside a symbolic loop
with the dimension as loop state (how the Mitsuba bridge calls a sampler).

Statistical checks use fixed seeds and bounds far in the tails (chi-square p > 1e-6,
correlations below 5 standard errors), so a sampler that meets the contract does not fail
by chance, while a bias of a few percent per bin or a correlation of ~0.04 fails.
"""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np

import samplers

U32 = np.uint32


class NotApplicable(Exception):
    """A check that does not apply to this sampler (e.g. no dimension table)."""


def grid(n_pixels, spp):
    """Every (pixel, index) pair of ``n_pixels`` pixels with ``spp`` samples, pixel-major."""
    px = np.repeat(np.arange(n_pixels, dtype=U32), spp)
    ix = np.tile(np.arange(spp, dtype=U32), n_pixels)
    return px, ix


def distinct_pixels(x, spp):
    """Rows of ``x`` (``n_pixels * spp`` pixel-major rows) without the pixels whose whole
    point set repeats an earlier pixel's.

    The chi-square and correlation bounds assume independent points; a pixel that repeats
    another's set (a ``fixed`` sequence, a tiled point file without shifts) counts the same
    points twice and would inflate the statistic ``k``-fold for ``k`` copies, failing a
    correct sampler.  Keeping one copy of each set tests what the sampler actually draws.
    """
    sets = np.ascontiguousarray(x).reshape(-1, spp * x.shape[1])
    _, first = np.unique(sets.view(np.dtype((np.void, sets.dtype.itemsize * sets.shape[1]))).ravel(), return_index=True)
    if first.size == sets.shape[0]:
        return x
    return sets[np.sort(first)].reshape(-1, x.shape[1])


def shares_one_point_set(sampler, n_pixels=4, spp=16, dims=range(6)) -> bool:
    """Whether ``sampler`` gives its first ``spp`` samples identically in every pixel
    (``fixed``, unrandomized Halton, a point file with ``shift: none``)."""
    px, ix = grid(n_pixels, spp)
    v = sampler.sample_dims(px, ix, list(dims)).reshape(n_pixels, spp, -1)
    return bool((v == v[0]).all())


def _chi2_sf(v, bins):
    from scipy import stats

    counts = np.bincount(np.minimum((np.asarray(v, np.float64) * bins).astype(int), bins - 1), minlength=bins)
    chi2 = ((counts - v.size / bins) ** 2 / (v.size / bins)).sum()
    return float(stats.chi2.sf(chi2, bins - 1)), float(chi2)


def drjit_llvm():
    """``drjit.llvm`` if its backend loads here, else None.

    ``import drjit`` loads libLLVM once per process: set ``DRJIT_LIBLLVM_PATH`` first
    (the ``samplerbench`` CLI and the test suite do, via ``harness.llvm.ensure_llvm``).
    """
    try:
        import drjit as dr
        import drjit.llvm as llvm

        if not dr.has_backend(dr.JitBackend.LLVM):
            return None
        llvm.UInt32(1).numpy()
        return llvm
    except Exception:
        return None


def drjit_mismatch(sampler, module=None, n: int = 1001) -> str | None:
    """Why ``sampler`` cannot run in the Mitsuba bridge, or None if it can.

    Evaluates it on Dr.Jit ``UInt32`` arrays (``module``, default ``drjit.llvm``) with a
    per-lane dimension (as the bridge does) and with scalar dimensions, and compares the
    bits with numpy.  A sampler that raises while tracing, returns something else than a
    Float array, or gives other values is refused.
    """
    if module is None:
        module = drjit_llvm()
        if module is None:
            return "drjit.llvm cannot load here (no libLLVM); Dr.Jit traceability not checked"
    rng = np.random.default_rng(5)
    spp = sampler.spp or 64
    px = rng.integers(0, 4096, n).astype(U32)
    ix = rng.integers(0, spp, n).astype(U32)
    dims = rng.integers(0, 40, n).astype(U32)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            want = sampler.sample(px, ix, dims)
            got_raw = sampler.sample(module.UInt32(px), module.UInt32(ix), module.UInt32(dims))
            got = np.asarray(got_raw.numpy() if hasattr(got_raw, "numpy") else got_raw)
            want3 = sampler.sample(px, ix, 3)
            got3 = sampler.sample(module.UInt32(px), module.UInt32(ix), 3)
            got3 = np.asarray(got3.numpy() if hasattr(got3, "numpy") else got3)
    except Exception as exc:
        return f"it does not trace in Dr.Jit ({type(exc).__name__}: {_first_line(exc)})"
    if not type(got_raw).__module__.startswith("drjit"):
        return (
            f"it returns {type(got_raw).__name__} for Dr.Jit input (computed outside the kernel, "
            "so it cannot run inside Mitsuba's symbolic loops)"
        )
    for label, g, w in (("per-lane dims", got, want), ("dim 3", got3, want3)):
        if g.shape != w.shape:
            return f"Dr.Jit returned shape {g.shape} for {label}, numpy {w.shape}"
        bad = np.flatnonzero(g.astype(np.float32) != w)
        if bad.size:
            i = bad[0]
            return (
                f"Dr.Jit values differ from numpy ({label}: {bad.size} of {w.size} lanes, e.g. "
                f"pixel {px[i]}, index {ix[i]}: {g[i]!r} vs {w[i]!r})"
            )
    return loop_mismatch(sampler, module)


def loop_mismatch(sampler, module, n: int = 1000, ndims: int = 6) -> str | None:
    """Why ``sampler`` fails inside a Dr.Jit symbolic loop with the dimension as loop state
    (how the Mitsuba bridge calls it), or None.  The loop sums ``u * 2^24`` as integers,
    exact for 24-bit values, and is compared with numpy."""
    import drjit as dr

    UInt32 = module.UInt32
    spp = min(16, sampler.spp or 16)
    px = np.arange(n, dtype=U32) % 97
    ix = (np.arange(n, dtype=U32) * 7) % spp
    P, I = UInt32(px), UInt32(ix)

    def body(dim, acc):
        return dim + 1, acc + UInt32(sampler.sample(P, I, dim) * 16777216.0)

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            _, acc = dr.while_loop(state=(UInt32(0), UInt32(0)), cond=lambda dim, acc: dim < ndims, body=body)
            got = acc.numpy().astype(np.uint64)
    except Exception as exc:
        return f"it does not trace in a Dr.Jit loop ({type(exc).__name__}: {_first_line(exc)})"
    want = sum((sampler.sample(px, ix, d) * 16777216.0).astype(np.uint64) for d in range(ndims))
    if not np.array_equal(got, want):
        return "values inside a Dr.Jit loop differ from numpy"
    return None


def _first_line(exc) -> str:
    text = str(exc).strip()
    return text.splitlines()[0][:200] if text else ""


class SamplerContract:
    """Properties every sampler must have.  Subclasses (or :func:`run_contract`) set
    ``name`` and ``params``; ``spp`` and ``n_pixels`` size the statistical checks."""

    name = "random"
    params: dict = {}
    spp = 256
    n_pixels = 64  # 64 x 256 = 16384 points per dimension
    #: seed of the statistical checks' sampler (the rate check uses ``seed + 4``); the
    #: built-ins' tests keep 3, ``check-sampler --seed`` and :mod:`samplers.contract_rates`
    #: vary it to measure how often a correct sampler fails by chance
    seed = 3
    #: whether values differ between pixels (False: one point set in every pixel);
    #: None skips that half of the seed/pixel check (unknown for third-party samplers)
    randomized_per_pixel: bool | None = True

    # -- hooks -------------------------------------------------------------
    def skip(self, reason):
        """Mark the running check not applicable (pytest subclasses call pytest.skip)."""
        raise NotApplicable(reason)

    def make(self, seed=None, spp=None, **kw):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return samplers.create(
                self.name, seed=self.seed if seed is None else seed, spp=spp or self.spp, **{**self.params, **kw}
            )

    def points(self, dims=range(6)):
        """``(points, dims)`` values of :attr:`n_pixels` pixels x :attr:`spp` samples, with
        pixels whose point sets repeat an earlier pixel's dropped (:func:`distinct_pixels`)."""
        s = self.make()
        px, ix = grid(self.n_pixels, self.spp)
        return distinct_pixels(np.stack([s.sample(px, ix, d) for d in dims], axis=1), self.spp)

    # -- checks ------------------------------------------------------------
    def test_range_and_dtype(self):
        x = self.points(range(12))
        assert x.dtype == np.float32, f"dtype {x.dtype}, expected float32"
        assert np.isfinite(x).all(), "NaN or infinite values"
        assert x.min() >= 0.0 and x.max() < 1.0, f"values outside [0, 1): min {x.min()}, max {x.max()}"

    def test_batch_split_and_order(self):
        # pure and counter-based: any split, order or per-lane dim gives identical bits
        s = self.make()
        px, ix = grid(16, min(self.spp, 32))
        for d in (0, 1, 5):
            full = s.sample(px, ix, d)
            rev = s.sample(px[::-1].copy(), ix[::-1].copy(), d)[::-1]
            parts = np.concatenate([s.sample(px[a : a + 37], ix[a : a + 37], d) for a in range(0, px.size, 37)])
            lanes = s.sample(px, ix, np.full(px.size, d, U32))
            assert np.array_equal(full, rev), f"dim {d}: values change when the batch is reversed"
            assert np.array_equal(full, parts), f"dim {d}: values change when the batch is split"
            assert np.array_equal(full, lanes), f"dim {d}: per-lane dim array differs from the scalar dim"
        again = self.make().sample(px, ix, 3)
        assert np.array_equal(again, s.sample(px, ix, 3)), "a fresh instance or a repeated call gives other values"

    def test_sample_dims_equals_sample(self):
        s = self.make()
        px, ix = grid(40, 1000)  # > one numpy chunk
        dims = [0, 1, 2, 7, 3]
        many = s.sample_dims(px, ix, dims)
        assert many.shape == (px.size, 5) and many.dtype == np.float32, f"sample_dims shape {many.shape}"
        for j, d in enumerate(dims):
            assert np.array_equal(many[:, j], s.sample(px, ix, d)), f"sample_dims column {j} != sample(dim {d})"
        assert np.array_equal(s.sample_2d(px, ix, 2), many[:, [2, 4]]), "sample_2d != sample_dims"

    def test_shapes_scalars_and_empty(self):
        # any array shape (e.g. an (H, W) pixel grid) or scalars: values per element
        s = self.make()
        px, ix = grid(6, 10)
        flat = s.sample(px, ix, 4)
        assert np.array_equal(s.sample(px.reshape(6, 10), ix.reshape(6, 10), 4), flat.reshape(6, 10)), (
            "a (6, 10) input gives other values than the flat one"
        )
        assert s.sample(int(px[13]), int(ix[13]), 4) == flat[13], "scalar input differs from the array lane"
        assert s.sample(np.zeros(0, U32), np.zeros(0, U32), 1).shape == (0,), "empty input"
        assert s.sample_dims(px.reshape(6, 10), ix.reshape(6, 10), [4, 5]).shape == (6, 10, 2)

    def test_mixed_dims_per_lane(self):
        s = self.make()
        rng = np.random.default_rng(0)
        px, ix = grid(8, 16)
        dims = rng.integers(0, 12, px.size).astype(U32)
        got = s.sample(px, ix, dims)
        want = np.array([s.sample(px[i : i + 1], ix[i : i + 1], int(dims[i]))[0] for i in range(px.size)])
        assert np.array_equal(got, want), "per-lane dims differ from one call per lane"

    def test_uniform_histogram(self):
        # chi-square on 32 bins of n_pixels * spp values per dimension.  One-sided: QMC sets
        # are *more* even than random, so only a large statistic fails; p < 1e-6 on fixed
        # seeds makes a false failure practically impossible while a ~2 % bias per bin fails.
        x = self.points()
        for d in range(x.shape[1]):
            p, chi2 = _chi2_sf(x[:, d], 32)
            assert p > 1e-6, f"dim {d} is not uniform (chi-square {chi2:.0f} on 31 dof, p = {p:.1e})"

    def test_no_correlation_between_dimensions(self):
        # Pearson r of independent uniforms has sd 1/sqrt(N); 5 sd bound for 15 pairs
        x = self.points().astype(np.float64)
        r = np.corrcoef(x.T)
        iu = np.triu_indices(x.shape[1], 1)
        off = np.abs(r[iu])
        k = int(np.argmax(off))
        assert off.max() < 5 / np.sqrt(x.shape[0]), (
            f"dims {iu[0][k]} and {iu[1][k]} correlate: r = {r[iu][k]:.3f} (bound {5 / np.sqrt(x.shape[0]):.3f})"
        )

    def test_seed_and_pixel_dependence(self):
        # the declared ``randomized`` is what the seeds do: values change with the seed
        # exactly when the sampler says it is randomized
        px, ix = grid(4, 16)
        a = self.make(seed=1).sample(px, ix, 0).reshape(4, 16)
        b = self.make(seed=2).sample(px, ix, 0).reshape(4, 16)
        c = self.make(seed=3).sample(px, ix, 5).reshape(4, 16)
        d = self.make(seed=4).sample(px, ix, 5).reshape(4, 16)
        changed = not np.array_equal(a, b) or not np.array_equal(c, d)
        declared = self.make().randomized
        assert changed == declared, (
            f"declared randomized={declared}, but values {'change' if changed else 'do not change'} with the seed"
        )
        if self.randomized_per_pixel is not None:
            same = all(np.array_equal(a[0], a[k]) for k in range(1, 4))
            assert same == (not self.randomized_per_pixel), (
                f"pixels {'share' if same else 'do not share'} one point set"
            )

    def test_dims_past_table_defined(self):
        # past max_dims every sampler documents independent uniform padding: values are
        # uniform (chi-square as above) and uncorrelated with the table's dimensions
        s = self.make()
        if s.max_dims is None:
            self.skip(f"{self.name} has no dimension table")
        if not s.pads:
            self.skip(f"{self.name} declares pads = False (no dimensions past its table)")
        px, ix = grid(self.n_pixels, self.spp)
        both = distinct_pixels(np.stack([s.sample(px, ix, s.max_dims + 3), s.sample(px, ix, 0)], 1), self.spp)
        v = s.sample(px, ix, s.max_dims + 3).astype(np.float64)
        p, chi2 = _chi2_sf(both[:, 0], 32)
        assert p > 1e-6, f"dim max_dims+3 = {s.max_dims + 3} is not uniform (p = {p:.1e})"
        assert abs(np.corrcoef(both.T)[0, 1]) < 5 / np.sqrt(both.shape[0]), "padding dims correlate with dim 0"
        lanes = s.sample(px, ix, np.full(px.size, s.max_dims + 3, U32))
        assert np.array_equal(lanes, v.astype(np.float32)), "padding differs between scalar and per-lane dims"

    def test_describe(self):
        s = self.make()
        meta = s.describe()
        assert meta["name"] == self.name and meta["seed"] == self.seed, f"describe() = {meta}"
        for k, v in self.params.items():
            assert meta.get(k) == v, f"describe() lacks parameter {k}={v!r}"

    def test_nested_as_declared(self):
        # ``nested``: the first n samples at spp N are bit for bit those at spp n.  Checked
        # both ways, so a sampler cannot under-declare either: a nested one must match on
        # every (n, N) pair, a non-nested one must differ on at least one
        declared = self.make().nested
        assert declared == samplers.facts(self.name, self.params).nested, (
            "instance and class-level facts disagree on nested"
        )
        pairs = []
        for n, N in ((4, 16), (10, 64), (16, 256), (3, 5)):
            if N > self.spp:
                continue
            a, b = self.make(spp=n), self.make(spp=N)
            px, ix = grid(16, n)
            pairs.append(all(np.array_equal(a.sample(px, ix, d), b.sample(px, ix, d)) for d in (0, 1, 2, 5, 40)))
        if not pairs:
            self.skip(f"spp {self.spp} too small to compare prefixes")
        if declared:
            assert all(pairs), "declared nested=True, but the first n samples at spp N differ from spp n"
        else:
            assert not all(pairs), "declared nested=False, but every prefix matched"

    def test_declared_facts(self):
        s = self.make()
        samplers.validate_class(type(s))
        f = samplers.facts(self.name, self.params)
        assert f == s.facts, f"class-level facts {f} differ from the instance's {s.facts}"
        for cls_, rate in f.mse_rates.items():
            assert rate.steepest <= rate.slowest <= 0 and rate.citation, (cls_, rate)

    def test_stratification_as_claimed(self):
        # Sampler.stratification: "jittered" = each dim pair of a pixel's k^2 samples has one
        # point per cell of the k x k grid; "net" / "net01" = each pair (or dims 0-1) of a
        # pixel's 2^m samples is a (0, m, 2)-net (one point per elementary interval)
        from .analysis import elementary_intervals

        claim = getattr(self.make(), "stratification", None)
        if claim is None:
            self.skip(f"{self.name} claims no stratification")
        pairs = (0,) if claim == "net01" else (0, 2, 10)
        for spp in (16, 64):
            if spp > self.spp:
                continue
            s = self.make(spp=spp)
            px, ix = grid(3, spp)
            for d in pairs:
                uv = s.sample_2d(px, ix, d).astype(np.float64).reshape(3, spp, 2)
                for p in range(3):
                    if claim == "jittered":
                        k = int(round(spp**0.5))
                        cells = np.floor(uv[p, :, 0] * k).astype(int) * k + np.floor(uv[p, :, 1] * k).astype(int)
                        assert sorted(cells.tolist()) == list(range(spp)), (
                            f"pixel {p}, dims {d}-{d + 1}, spp {spp}: not one point per jitter cell"
                        )
                    else:
                        m = spp.bit_length() - 1
                        assert not elementary_intervals(uv[p], m).any(), (
                            f"pixel {p}, dims {d}-{d + 1}, spp {spp}: not a (0,{m},2)-net"
                        )

    def test_declared_rate_on_known_integrands(self):
        # the declared smooth / discontinuous MSE rates, measured on integrands with closed
        # forms: e^(x+y) over [0,1]^2 ((e-1)^2) and the indicator of the disk of radius 0.4
        # around the centre (area 0.16 pi; a curved edge, the class's visibility edge), in
        # dims 0-1, at N = 4, 16, 64, 256.  Replicates: 32 seeds x 16 pixels 37 apart (512
        # estimates).  Seeds, not only pixels, because a sampler may correlate its pixels
        # (zsobol's Morton blocks share one net): over 512 adjacent pixels of one seed
        # zsobol's smooth slope had sd 0.19 and failed at 8 of 100 seeds; over seeds x
        # spread pixels its sd is 0.035 (sobol 0.016, stratified 0.021; 20 seeds each).
        # The slope must lie within 0.35 of the declared range: log factors of QMC rates
        # make slopes over this short range shallower than the exponent (means over 20
        # seeds: Owen-scrambled Sobol' and zsobol -2.86 vs -3, stratified -1.98 vs -2).
        # The tolerance is the power: an over-claim by more than ~0.35 fails, less passes
        # (measured by ``python -m samplers.contract_rates``).  A straight edge is not used:
        # shifted lattices reach N^-2 on a half-plane (measured -1.95).
        s0 = self.make()
        f = s0.facts
        classes = [c for c in ("smooth", "discontinuous") if f.mse_rate(c) is not None]
        if not classes:
            self.skip(f"{self.name} declares no smooth/discontinuous rate")
        if not f.randomized:
            self.skip("deterministic: its error is a bias, not a mean over replicates")
        levels = [n for n in (4, 16, 64, 256) if n <= self.spp]
        if len(levels) < 3:
            self.skip(f"spp {self.spp} leaves fewer than 3 levels")
        px0, ix0 = grid(2, 4)
        first = s0.sample_2d(px0, ix0, 0).reshape(2, 4, 2)
        if np.array_equal(first[0], first[1]):
            self.skip("one point set in every pixel: pixels are not independent replicates")
        integrands = {
            "smooth": (lambda x, y: np.exp(x + y), (np.e - 1) ** 2),
            "discontinuous": (lambda x, y: ((x - 0.5) ** 2 + (y - 0.5) ** 2 < 0.16).astype(float), np.pi * 0.16),
        }
        n_seeds, n_px = 32, 16
        seeds = [(self.seed + 4 + 7919 * k) % 2**32 for k in range(n_seeds)]
        mse = {c: [] for c in classes}
        for n in levels:
            px, ix = grid(n_px, n)
            uv = np.concatenate([self.make(seed=sd, spp=n).sample_2d(px * 37, ix, 0) for sd in seeds])
            uv = uv.astype(np.float64)
            for c in classes:
                fn, exact = integrands[c]
                mse[c].append(np.mean((fn(uv[:, 0], uv[:, 1]).reshape(-1, n).mean(1) - exact) ** 2))
        for c in classes:
            rate = f.mse_rate(c)
            slope = float(np.polyfit(np.log(levels), np.log(mse[c]), 1)[0])
            assert rate.steepest - 0.35 <= slope <= rate.slowest + 0.35, (
                f"{c} integrand: MSE slope {slope:.2f} over spp {levels[0]}..{levels[-1]}, declared "
                f"{rate.steepest:g} .. {rate.slowest:g} (tolerance 0.35)"
            )

    def test_numpy_equals_drjit(self):
        llvm = drjit_llvm()
        if llvm is None:
            self.skip("drjit.llvm cannot load (set DRJIT_LIBLLVM_PATH to a libLLVM.so)")
        for spp in (64, 10):
            if spp > self.spp:
                continue
            why = drjit_mismatch(self.make(seed=9, spp=spp), llvm, n=3001)
            assert why is None, f"spp {spp}: {why}"

    def test_drjit_symbolic_loop(self):
        # the Mitsuba bridge keeps the dimension counter in Dr.Jit state inside symbolic
        # loops: the sampler must trace there (no Python branching on array values) and give
        # the numpy values
        if drjit_llvm() is None:
            self.skip("drjit.llvm cannot load (set DRJIT_LIBLLVM_PATH to a libLLVM.so)")
        import drjit.llvm.ad as ad

        why = loop_mismatch(self.make(seed=5, spp=min(16, self.spp)), ad)
        assert why is None, why


@dataclasses.dataclass
class CheckResult:
    """One contract check: ``status`` is ``"pass"``, ``"FAIL"`` or ``"n/a"``."""

    check: str
    status: str
    reason: str = ""


def contract_checks() -> list[str]:
    """Names of the checks, in the order :func:`run_contract` runs them."""
    return [k for k in SamplerContract.__dict__ if k.startswith("test_")]


def check_sizes(name: str, params: dict, spp: int, n_pixels: int, seed: int = 3) -> tuple[int, int, bool]:
    """``(spp, n_pixels, shared)`` the statistical checks of :func:`run_contract` use.

    Constructs the sampler once (so a constructor error surfaces here, before any check).
    ``shared``: one point set in every pixel; then one pixel of ``n_pixels * spp`` samples
    if the sampler accepts that spp, else one pixel of ``spp``.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        probe = samplers.create(name, seed=seed, spp=spp, **params)
        try:
            shared = shares_one_point_set(probe, spp=min(spp, 16))
        except Exception:  # the checks report what the sampler raises
            shared = False
        if shared and n_pixels > 1:
            try:
                samplers.create(name, seed=seed, spp=spp * n_pixels, **params)
                spp = spp * n_pixels
            except (ValueError, TypeError):  # e.g. a point file with fewer points
                pass
            n_pixels = 1
    return spp, n_pixels, shared


def run_contract(
    name: str,
    params: dict | None = None,
    spp: int = 256,
    n_pixels: int = 64,
    checks: list[str] | None = None,
    seed: int = 3,
) -> list[CheckResult]:
    """Run :class:`SamplerContract` against sampler ``name`` (registered, plugin or reference).

    The sampler must construct with ``params`` (a :class:`samplers.SamplerError` otherwise,
    raised before any check).  A check that raises anything else than an assertion fails
    with the exception as its reason.  ``seed`` is the statistical checks' sampler seed.

    A sampler that draws one point set in every pixel (:func:`shares_one_point_set`) is
    checked as the built-ins' pytest classes check ``fixed`` and ``halton_fixed``: one
    pixel with ``n_pixels * spp`` samples (if it accepts that spp, else ``spp``), since
    its pixels are copies, not replicates.
    """
    params = dict(params or {})
    cls = samplers.get_class(name)
    spp, n_pixels, shared = check_sizes(name, params, spp, n_pixels, seed)
    suite = type(
        "CheckedContract",
        (SamplerContract,),
        {
            "name": name,
            "params": params,
            "spp": spp,
            "n_pixels": n_pixels,
            "seed": seed,
            "randomized_per_pixel": False if shared else getattr(cls, "randomized_per_pixel", None),
        },
    )()
    out = []
    for check in checks or contract_checks():
        try:
            getattr(suite, check)()
            out.append(CheckResult(check, "pass"))
        except NotApplicable as exc:
            out.append(CheckResult(check, "n/a", str(exc)))
        except AssertionError as exc:
            out.append(CheckResult(check, "FAIL", " ".join(str(exc).split()) or "assertion failed"))
        except Exception as exc:  # the sampler raised inside a check
            out.append(CheckResult(check, "FAIL", f"raised {type(exc).__name__}: {' '.join(str(exc).split())}"))
    return out
