"""The analytic renderer: integrands with known integrals, their variations, the Koksma–Hlawka table.

Provenance of the numbers asserted here:

* integrals against SciPy quadrature (``dblquad``) in 2D and tensor Gauss–Legendre rules
  in 4D (exact to ~1e-12 for these analytic integrands);
* Hardy–Krause variations against the *definition*: the sum of |alternating differences|
  of ``f`` on the faces anchored at 1 over an m^k grid (a lower bound that increases to
  V_HK as the grid refines), computed independently of the closed forms;
* the Koksma–Hlawka inequality, a theorem: it must hold for every point set;
* published rates: Monte Carlo (MSE ~ N^-1), jittered sampling in 2D (N^-2 smooth,
  N^-1.5 with an edge; Mitchell 1996), Owen-scrambled nets (N^-3 up to logs for smooth f,
  Owen 1997) and Niederreiter's bound on the star discrepancy of the Halton sequence.
"""

import itertools
import math
import re
import subprocess
import sys

import numpy as np
import pytest

import samplers
from harness import ConfigError
from harness.integrands import IntegrandError, builtin_names, get_integrand, load_integrand_file, parse_declaration
from harness.integrands.discrepancy import cover_gap, star_discrepancy_2d, star_discrepancy_bounds
from harness.integrands.expr import ExprError, compile_expr
from harness.renderers.analytic import AnalyticRenderer, Film, IntegrandScene

FINITE = ("gaussian-2d", "product-4d", "genz-oscillatory-4d")
INFINITE = ("disk-2d", "halfplane-2d")


def _scene(name, w=1, h=None):
    f = get_integrand(name) if isinstance(name, str) else name
    return IntegrandScene(name=f.name, source=f.source, integrand=f, camera=Film(w, h or w))


def _gauss_legendre(d, n):
    x, w = np.polynomial.legendre.leggauss(n)
    x, w = (x + 1) / 2, w / 2
    X = np.stack(np.meshgrid(*[x] * d, indexing="ij"), -1).reshape(-1, d)
    W = np.prod(np.stack(np.meshgrid(*[w] * d, indexing="ij"), -1).reshape(-1, d), axis=1)
    return X, W


# --------------------------------------------------------------------------- integrals
def test_builtin_names():
    assert set(FINITE + INFINITE) <= set(builtin_names())


@pytest.mark.parametrize("name", ["gaussian-2d", "halfplane-2d", "disk-2d"])
def test_2d_integrals_match_scipy_quadrature(name):
    from scipy import integrate

    from harness.integrands import builtin as b

    f = get_integrand(name)
    one = lambda y, x: float(f.func(np.array([[x, y]]))[0])  # noqa: E731
    if name == "gaussian-2d":
        val, abserr = integrate.dblquad(one, 0, 1, 0, 1, epsabs=1e-12)
    elif name == "halfplane-2d":  # the region below the edge, integrated as area
        val, abserr = integrate.quad(lambda x: b.HALFPLANE_OFFSET + b.HALFPLANE_SLOPE * x, 0, 1)
        # and the indicator itself over the region's bounding limits
        val2, _ = integrate.dblquad(lambda y, x: 1.0, 0, 1, 0, lambda x: b.HALFPLANE_OFFSET + b.HALFPLANE_SLOPE * x)
        assert val2 == pytest.approx(val, abs=1e-12)
    else:
        cx, cy, r = *b.DISK_CENTER, b.DISK_RADIUS
        val, abserr = integrate.dblquad(
            lambda y, x: 1.0,
            cx - r,
            cx + r,
            lambda x: cy - math.sqrt(max(r * r - (x - cx) ** 2, 0)),
            lambda x: cy + math.sqrt(max(r * r - (x - cx) ** 2, 0)),
        )
    assert f.integral == pytest.approx(val, abs=max(1e-10, 10 * abserr))


def test_indicator_functions_agree_with_their_regions():
    # the function evaluated on a fine midpoint grid gives the declared area to O(1/m)
    m = 2000
    g = (np.arange(m) + 0.5) / m
    X = np.stack(np.meshgrid(g, g, indexing="ij"), -1).reshape(-1, 2)
    for name in INFINITE:
        f = get_integrand(name)
        assert f.func(X).mean() == pytest.approx(f.integral, abs=2e-3)  # edge cells: ~perimeter/m


@pytest.mark.parametrize("name", ["product-4d", "genz-oscillatory-4d"])
def test_4d_integrals_match_gauss_legendre(name):
    f = get_integrand(name)
    X, W = _gauss_legendre(4, 16)  # 16-point rule: exact to ~1e-13 for these entire functions
    assert f.integral == pytest.approx(float(f.func(X) @ W), rel=1e-11)


# --------------------------------------------------------------------------- variation
def grid_variation(func, d, m):
    """sum over faces u of sum |alternating difference| of f(x_u, 1) on an m^|u| grid."""
    g = np.linspace(0.0, 1.0, m + 1)
    total = 0.0
    for r in range(1, d + 1):
        for u in itertools.combinations(range(d), r):
            mesh = np.meshgrid(*[g] * r, indexing="ij")
            X = np.ones((mesh[0].size, d))
            for j, k in enumerate(u):
                X[:, k] = mesh[j].ravel()
            F = func(X).reshape((m + 1,) * r)
            for ax in range(r):
                F = np.diff(F, axis=ax)
            total += float(np.abs(F).sum())
    return total


@pytest.mark.parametrize("name,m", [("gaussian-2d", 400), ("product-4d", 40), ("genz-oscillatory-4d", 40)])
def test_variation_matches_grid_definition(name, m):
    f = get_integrand(name)
    coarse = grid_variation(f.func, f.dims, m // 2)
    fine = grid_variation(f.func, f.dims, m)
    # grid sums are lower bounds that increase to V_HK; the gap comes from the cells where
    # a mixed derivative changes sign, O(1/m): within 1 % at these grids
    assert coarse <= fine + 1e-9 <= f.variation_hk + 1e-9
    assert fine == pytest.approx(f.variation_hk, rel=1e-2)


@pytest.mark.parametrize("name", INFINITE)
def test_indicator_variation_grows_without_bound(name):
    f = get_integrand(name)
    assert math.isinf(f.variation_hk)
    v = [grid_variation(f.func, 2, m) for m in (32, 64, 128)]
    # a non-axis-parallel edge crosses ~m cells, each adding 1: linear growth in m
    assert v[1] > 1.8 * v[0] and v[2] > 1.8 * v[1]


def test_product_rule_in_closed_form():
    from harness.integrands import builtin as b

    # V_HK of prod (1 + a sin(pi x)) = prod (1 + 2a) - 1
    assert get_integrand("product-4d").variation_hk == pytest.approx(
        math.prod(1 + 2 * a for a in b.PRODUCT_A) - 1, rel=1e-15
    )


# --------------------------------------------------------------------------- discrepancy
def _brute_force_star_discrepancy(p):
    # the definition, exhaustively over the critical grid: closed boxes for the excess,
    # open boxes for the deficit (Niederreiter 1992, eq. 2.3; Dobkin et al. 1996)
    gx = np.append(np.unique(p[:, 0]), 1.0)[:, None, None]
    gy = np.append(np.unique(p[:, 1]), 1.0)[None, :, None]
    x, y = p[None, None, :, 0], p[None, None, :, 1]
    closed = np.mean((x <= gx) & (y <= gy), axis=2) - gx[..., 0] * gy[..., 0]
    open_ = gx[..., 0] * gy[..., 0] - np.mean((x < gx) & (y < gy), axis=2)
    return float(max(closed.max(), open_.max()))


def test_exact_discrepancy_equals_the_definition(rng):
    pix = np.zeros(256, np.uint32)
    idx = np.arange(256, dtype=np.uint32)
    sets = [rng.random((n, 2)) for n in (1, 2, 7, 64, 200)]
    sets += [np.floor(rng.random((50, 2)) * 8) / 8]  # ties on both axes
    for name in ("halton_fixed", "sobol", "stratified"):
        sets.append(samplers.create(name, seed=3, spp=256).sample_dims(pix, idx, (0, 1)))
    for x in sets:
        # both sums count the same integers over N: equal to rounding of one product
        assert star_discrepancy_2d(x) == pytest.approx(_brute_force_star_discrepancy(x), abs=1e-15)


def test_discrepancy_bounds_bracket_the_exact_value(rng):
    for n in (16, 200, 1000):
        x = rng.random((n, 2))
        lo, hi, m = star_discrepancy_bounds(x, m=64)
        exact = star_discrepancy_2d(x)
        assert lo <= exact <= hi <= lo + cover_gap(2, m) + 1e-12


def test_exact_discrepancy_refuses_high_dimension():
    with pytest.raises(ValueError, match="1 or 2 dimensions"):
        star_discrepancy_2d(np.full((4, 3), 0.5))


# --------------------------------------------------------------------------- renderer
def test_render_is_the_per_pixel_sampler_mean():
    f = get_integrand("gaussian-2d")
    img = AnalyticRenderer().render(_scene("gaussian-2d", 3, 2), "sobol", {}, 16, 5)
    s = samplers.create("sobol", seed=5, spp=16)
    for p in range(6):
        u = s.sample_dims(np.full(16, p, np.uint32), np.arange(16, dtype=np.uint32), (0, 1))
        want = f.func(u.astype(np.float64)).mean()
        assert img.pixels.reshape(-1, 3)[p, 0] == np.float32(want)
    assert (img.pixels[..., 0] == img.pixels[..., 2]).all()
    kh = img.metadata["kh"]
    assert kh["abs_error"] == pytest.approx(abs(float(img.pixels[0, 0, 0]) - f.integral), abs=1e-7)


def test_exact_reference_has_zero_variance():
    from harness.metrics import Reference

    f = get_integrand("disk-2d")
    r = AnalyticRenderer()
    imgs = [r.render(_scene("disk-2d", 4), r.reference_sampler, {}, 8, s) for s in range(3)]
    ref = Reference.from_batches(imgs, spp=8)
    assert (ref.var_of_mean == 0).all() and (ref.mean == np.float32(f.integral)).all()


def test_renderer_rejects_unknown_method():
    from harness import RendererError

    with pytest.raises(RendererError, match="star_discrepancy"):
        AnalyticRenderer(star_discrepancy="nope")


# --------------------------------------------------------------------------- Koksma–Hlawka
DETERMINISTIC_LEVELS = [1, 2, 3, 4, 7, 8, 16, 31, 64, 100, 128, 256, 512, 1000, 1024, 2048, 4096]


@pytest.mark.filterwarnings("ignore:.*not a power of two")
@pytest.mark.parametrize("name", FINITE)
def test_koksma_hlawka_holds_for_every_deterministic_point_set(name):
    """|error| <= V_HK D* for the unrandomized Halton points at every level, and for every
    shared sampler's seed-0 point set (a fixed seed makes any sampler a deterministic rule)."""
    f = get_integrand(name)
    r = AnalyticRenderer()
    levels = DETERMINISTIC_LEVELS
    # the unrandomized construction at every level (halton with randomization none draws the
    # same points); every other sampler's seed-0 sets at a third of the levels
    configs = [("halton_fixed", {}, levels), ("halton", {"randomization": "none"}, levels[::3])]
    configs += [
        (s, {"width": 1, "height": 1} if s == "zsobol" else {}, levels[::3])
        for s in samplers.names(with_data=False)
        if s != "halton_fixed"
    ]
    checked = 0
    for sampler, params, ns in configs:
        for n in ns:
            kh = r.render(_scene(f), sampler, params, n, 0).metadata["kh"]
            bound = f.variation_hk * kh["star_discrepancy"]
            assert kh["abs_error"] <= bound, (sampler, params, n, kh)
            assert ("exact" if f.dims == 2 else "upper bound") in kh["discrepancy_method"]
            checked += 1
    assert checked == len(levels) + (len(configs) - 1) * len(levels[::3])


def test_halton_discrepancy_obeys_niederreiter_bound():
    """D*_N of the 2D Halton points < d/N + prod_i ((b_i-1)/(2 ln b_i) ln N + (b_i+1)/2) / N
    (Niederreiter 1992, Theorem 3.6), at every level; so on a finite-variation integrand the
    error of unrandomized Halton is O((log N)^2 / N)."""
    s = samplers.create("halton_fixed", seed=0, spp=4096)
    for n in DETERMINISTIC_LEVELS:
        u = s.sample_dims(np.zeros(n, np.uint32), np.arange(n, dtype=np.uint32), (0, 1))
        bound = 2 / n + math.prod((b - 1) / (2 * math.log(b)) * math.log(n) + (b + 1) / 2 for b in (2, 3)) / n
        assert star_discrepancy_2d(u) < bound


def test_kh_row_marks_infinite_variation_not_applicable():
    from harness.integrands.koksma_hlawka import kh_row

    base = {"scene": "disk-2d", "renderer": "analytic", "label": "sobol", "sampler": "sobol", "spp": 4, "seed": 0}
    kh = {"star_discrepancy": 0.3, "abs_error": 0.1, "n": 4, "pixel": 0, "discrepancy_method": "exact"}
    r = kh_row(base, {"kh": kh, "integrand": {"variation_hk": "inf", "kind": "discontinuous"}})
    assert math.isinf(r["bound"]) and r["holds"] is None
    r = kh_row(base, {"kh": kh, "integrand": {"variation_hk": "unknown"}})
    assert math.isnan(r["bound"]) and r["holds"] is None
    r = kh_row(base, {"kh": kh, "integrand": {"variation_hk": 0.2}})
    assert r["bound"] == pytest.approx(0.06) and r["holds"] is False  # a violation is reported


# --------------------------------------------------------------------------- published rates
def _mse_slope(name, sampler, levels, seeds=4, w=16, seed0=0):
    f = get_integrand(name)
    r = AnalyticRenderer()
    mse = []
    for n in levels:
        errs = [
            ((r.render(_scene(f, w), sampler, {}, n, s).pixels[..., 0].astype(np.float64) - f.integral) ** 2).mean()
            for s in range(seed0, seed0 + seeds)
        ]
        mse.append(np.mean(errs))
    return float(np.polyfit(np.log(levels), np.log(mse), 1)[0])


LEVELS = [16, 32, 64, 128, 256, 512, 1024]


@pytest.mark.slow
@pytest.mark.parametrize(
    "name,sampler,lo,hi",
    [
        # MSE slopes. Measured spread of this very statistic over 12 reseeded runs (seeds 4k..4k+3,
        # _mse_slope(..., seed0=4 * k), k = 0..11): mean (sd) random -0.997 (0.012), stratified
        # gaussian -1.973 (0.012), disk -1.478 (0.012), halfplane -1.501 (0.015), sobol gaussian
        # -2.793 (0.013), product-4d -2.548 (0.019). Exact rates (MC, jittered) get +-0.1/0.15:
        # >= 6 sd of the statistic plus its finite-N offset (<= 0.03). The nets' upper ends are the
        # theory's finite-N allowance, not noise: the target's <= -2.5 in 2D; in 4D Owen's log^3 N
        # flattens a 16..1024 fit to -3 + 3 * 0.220 = -2.34 (harness.integrands.rates.owen_slow_end).
        ("gaussian-2d", "random", -1.1, -0.9),  # Monte Carlo: N^-1
        ("gaussian-2d", "stratified", -2.2, -1.8),  # jittered, smooth, 2D: N^-2 (Mitchell 1996)
        ("disk-2d", "stratified", -1.65, -1.35),  # jittered with an edge: N^-1.5 (Mitchell 1996)
        ("halfplane-2d", "stratified", -1.65, -1.35),
        ("gaussian-2d", "sobol", -3.3, -2.5),  # Owen-scrambled (0,m,2)-nets: N^-3 log N (Owen 1997)
        ("product-4d", "sobol", -3.3, -2.3),  # 4D: N^-3 log^3 N, flatter at these N
    ],
)
def test_published_rates(name, sampler, lo, hi):
    assert lo <= _mse_slope(name, sampler, LEVELS) <= hi


# --------------------------------------------------------------------------- declarations
def test_expression_grammar():
    e = compile_expr("exp(-(x0**2 + x[1]**2)) * (x0 < 0.5) + (0.2 < x1 <= 0.4 and not x0 > 0.9)", 2)
    x = np.array([[0.1, 0.3], [0.7, 0.3], [0.95, 0.1]])
    want = np.exp(-(x[:, 0] ** 2 + x[:, 1] ** 2)) * (x[:, 0] < 0.5) + (
        (0.2 < x[:, 1]) & (x[:, 1] <= 0.4) & ~(x[:, 0] > 0.9)
    )
    assert np.allclose(e(x), want)
    assert e(np.zeros((3, 2))).shape == (3,)
    assert compile_expr("2", 1)(np.zeros((4, 1))).tolist() == [2.0] * 4


@pytest.mark.parametrize(
    "text,msg",
    [
        ("__import__('os').system('true')", "unknown function"),
        ("x0.real", "Attribute"),
        ("(lambda: 1)()", "unknown function"),
        ("x2", "past the integrand's dims"),
        ("y", "unknown name"),
        ("x0 == 1", "comparison"),
        ("[x0]", "List"),
        ("'a'", "only numbers"),
        ("exp(x0, x1)", "takes 1"),
        ("x0 +", "syntax error"),
        ("+".join(["x0"] * 500), "parts"),
    ],
)
def test_expression_rejects_everything_else(text, msg):
    with pytest.raises(ExprError, match=msg):
        compile_expr(text, 2)


def test_overflow_is_a_value_not_an_exception():
    v = compile_expr("10.0 ** 1000 * x0", 1)(np.array([[0.5]]))
    assert np.isinf(v).all()


def test_declaration_needs_an_integral():
    with pytest.raises(IntegrandError, match="integral"):
        parse_declaration({"name": "f", "dims": 2, "expr": "x0"})


def test_declaration_file_and_entry_point(tmp_path):
    (tmp_path / "mymod.py").write_text("def f(x):\n    return x[:, 0] * x[:, 1]\n")
    (tmp_path / "f.yaml").write_text(
        "name: xy\ndims: 2\nentry_point: 'mymod:f'\nintegral: 0.25\nvariation_hk: 3\nkind: smooth\n"
    )
    f = load_integrand_file(tmp_path / "f.yaml")
    assert f.func(np.array([[0.5, 0.5]]))[0] == 0.25 and f.variation_hk == 3
    # V_HK of x*y anchored at 1: V(x)V(y) + V(x)|1| + |1|V(y) = 3 (the product rule)
    assert grid_variation(f.func, 2, 8) == pytest.approx(3.0)
    (tmp_path / "g.yaml").write_text("name: xy\ndims: 2\nexpr: 'x0'\nintegrl: 0.5\n")
    with pytest.raises(IntegrandError, match="did you mean 'integral'"):
        load_integrand_file(tmp_path / "g.yaml")


# --------------------------------------------------------------------------- config errors
def _cfg(tmp_path, body):
    from harness.config import parse_config_text

    text = "experiment: t\nresolution: 4\nrenderers: [analytic]\nsamplers: [random]\nspp: [4, 8]\nseeds: 2\n" + body
    return parse_config_text(text, file=str(tmp_path / "c.yaml"))


def test_config_accepts_builtin_file_and_inline_integrands(tmp_path):
    (tmp_path / "f.yaml").write_text("name: bump\ndims: 2\nexpr: 'x0 * x1'\nintegral: 0.25\n")
    cfg = _cfg(
        tmp_path,
        "scenes:\n  - gaussian-2d\n  - {integrand: f.yaml}\n"
        "  - integrand: {name: lin, dims: 1, expr: 'x0', integral: 0.5, variation_hk: 1}\n",
    )
    assert [s.key for s in cfg.scenes] == ["gaussian-2d", "f", "lin"]


@pytest.mark.parametrize(
    "body,msg",
    [
        ("scenes: [{integrand: gaussian-3d}]", "unknown integrand 'gaussian-3d' (did you mean 'gaussian-2d'?)"),
        ("scenes: [{integrand: {name: f, dims: 2, expr: x0}}]", "integral: required key is missing"),
        ("scenes: [{integrand: gaussian-2d, max_depth: 3}]", "take no max_depth"),
        (
            "scenes: [gaussian-2d]\nrenderers: [{name: analytic, options: {max_depth: 3}}]",
            "options.max_depth: the analytic renderer takes no max_depth",
        ),
        (
            "scenes: [gaussian-2d]\nrenderers: [{name: analytic, options: {star_discrepancy: best}}]",
            "unknown star_discrepancy method 'best' (allowed: auto, exact, bound)",
        ),
        ("scenes: [cornell-box]", "no scene names one"),
        (
            "scenes: [product-4d]\nrenderers: [{name: analytic, options: {star_discrepancy: exact}}]",
            "'exact' is computed in 1 or 2 dimensions only",
        ),
    ],
)
def test_config_errors(tmp_path, body, msg):
    from harness.config import parse_config_text

    text = "experiment: t\nresolution: 4\nsamplers: [random]\nspp: [4, 8]\nseeds: 2\n" + body
    if "renderers" not in body:
        text += "\nrenderers: [analytic]\n"
    with pytest.raises(ConfigError, match=re.escape(msg)) as exc:
        parse_config_text(text, file=str(tmp_path / "c.yaml"))
    assert "\n" not in str(exc.value)


def test_integrand_without_analytic_renderer(tmp_path):
    from harness.config import parse_config_text

    with pytest.raises(ConfigError, match="needs the analytic renderer"):
        parse_config_text(
            "experiment: t\nscenes: [gaussian-2d]\nrenderers: [embree]\nsamplers: [random]\nspp: [4]\n", file="c.yaml"
        )


def test_dimension_over_a_table_that_cannot_pad(tmp_path, monkeypatch):
    cls = samplers.get_class("lattice")
    monkeypatch.setattr(cls, "pads", False, raising=False)
    from harness.config import parse_config_text

    text = (
        "experiment: t\nresolution: 4\nrenderers: [analytic]\nsamplers: [lattice]\nspp: [4]\n"
        f"scenes:\n  - integrand: {{name: big, dims: {cls.max_dims + 1}, expr: 'x0', integral: 0.5}}\n"
    )
    with pytest.raises(ConfigError, match="cannot pad"):
        parse_config_text(text, file="c.yaml")
    monkeypatch.setattr(cls, "pads", True, raising=False)
    with pytest.warns(UserWarning, match="padded with independent values"):
        parse_config_text(text, file="c.yaml")


_BAD_CFG = "experiment: t\nresolution: 4\nspp: [4]\n"
TWO_DIM_PLUGIN = """import samplers


class TwoDim(samplers.Sampler):
    max_dims = 2
    pads = False          # dimensions past 2 are not defined
    nested = True
    randomized = True
    mse_rates = {}

    def _sample(self, xp, pixel, index, dim):
        return xp.to_float(samplers.hash4(xp.opaque(self.seed), pixel, xp.asuint(dim), index))
"""


@pytest.mark.parametrize(
    "case,body,line,key,words,allowed",
    [
        (
            "unknown integrand",
            "renderers: [analytic]\nsamplers: [random]\nscenes: [{integrand: gausian-2d}]\n",
            6,
            "scenes[0].integrand",
            "unknown integrand 'gausian-2d'",
            "gaussian-2d",
        ),
        (
            "YAML integrand without an integral",
            "renderers: [analytic]\nsamplers: [random]\nscenes: [{integrand: f.yaml}]\n",
            None,
            "integral",
            "required key is missing",
            "a finite number",
        ),
        (
            "dimension over a table that cannot pad",
            "renderers: [analytic]\nsamplers: ['twodim:TwoDim']\nscenes: [product-4d]\n",
            5,
            "samplers[0].name",
            "has d = 4 but sampler 'twodim:TwoDim' covers 2 dimensions and cannot pad",
            "integrands with d <= 2",
        ),
        (
            "exact D* with d > 2",
            "renderers: [{name: analytic, options: {star_discrepancy: exact}}]\nsamplers: [random]\nscenes: [product-4d]\n",
            4,
            "renderers[0].options.star_discrepancy",
            "computed in 1 or 2 dimensions only",
            "auto",
        ),
    ],
)
def test_bad_input_through_the_cli(tmp_path, case, body, line, key, words, allowed):
    """Four bad inputs: one line naming file, key and what is allowed; exit 2; nothing written."""
    (tmp_path / "f.yaml").write_text("name: f\ndims: 2\nexpr: 'x0 * x1'\nvariation_hk: 3\n")
    (tmp_path / "twodim.py").write_text(TWO_DIM_PLUGIN)
    (tmp_path / "c.yaml").write_text(_BAD_CFG + body)
    r = subprocess.run(
        [sys.executable, "-m", "harness.cli", "run", "c.yaml", "--out", "out"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert r.returncode == 2, (case, r.stdout, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    where = "f.yaml: " if line is None else f"c.yaml:{line}: "
    assert f"{where}{key}: " in lines[0] and words in lines[0] and "(allowed: " in lines[0], lines[0]
    assert allowed in lines[0].split("(allowed: ", 1)[1], lines[0]
    assert not (tmp_path / "out").exists()


def test_renderer_refuses_a_sampler_that_cannot_pad(tmp_path, monkeypatch):
    """The same rule at render time (``samplerbench render``, the API): no silent garbage past the table."""
    from harness import RendererError

    (tmp_path / "twodim.py").write_text(TWO_DIM_PLUGIN)
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(RendererError, match="cannot pad"):
        AnalyticRenderer().render(_scene("product-4d", 2), "twodim:TwoDim", {}, 4, 0)
    img = AnalyticRenderer().render(_scene("gaussian-2d", 2), "twodim:TwoDim", {}, 4, 0)  # d = 2: fine
    assert np.isfinite(img.pixels).all()


def test_cli_error_is_one_line_exit_2(tmp_path):
    cfg = tmp_path / "c.yaml"
    cfg.write_text(
        "experiment: t\nresolution: 4\nrenderers: [analytic]\nsamplers: [random]\nspp: [4]\n"
        "scenes: [{integrand: nope}]\n"
    )
    r = subprocess.run(
        [sys.executable, "-m", "harness.cli", "run", str(cfg), "--dry-run"], capture_output=True, text=True
    )
    assert r.returncode == 2 and "Traceback" not in r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "unknown integrand 'nope'" in lines[0] and "c.yaml:6" in lines[0]


def test_documented_example_numbers():
    """The docs/INTEGRANDS.md / module docstring example: exp(-(x0^2 + x1^2)) has integral
    (∫ exp(-x^2))^2 and V_HK = (V(g) + g(1))^2 - g(1)^2 = 1 - e^-2 (g decreasing)."""
    from scipy import integrate

    f = parse_declaration(
        {
            "name": "bump",
            "dims": 2,
            "expr": "exp(-(x0**2 + x1**2))",
            "integral": 0.5577462853510335,
            "variation_hk": 0.8646647167633873,
        }
    )
    one = integrate.quad(lambda t: math.exp(-t * t), 0, 1)[0]
    assert f.integral == pytest.approx(one**2, rel=1e-14)
    assert grid_variation(f.func, 2, 64) == pytest.approx(f.variation_hk, rel=1e-12)


# --------------------------------------------------------------------------- end to end
MIXED = """
experiment: mixed
resolution: 8
scenes:
  - checker-plane
  - gaussian-2d
  - {integrand: disk-2d, resolution: 4}
renderers: [embree, analytic]
# the lecture's figure applies (stratified, randomized and unrandomized QMC, fixed)
samplers: [random, halton_fixed, stratified, {name: halton, params: {randomization: owen}}, fixed]
spp: [4, 16, 64]
seeds: 2
reference: {spp: 8, batches: 2}
executor: {kind: local, workers: 1}
"""


@pytest.fixture(scope="module")
def mixed_run(tmp_path_factory):
    from harness.cli import main

    tmp = tmp_path_factory.mktemp("mixed")
    cfg = tmp / "mixed.yaml"
    cfg.write_text(MIXED + f"cache: {tmp / 'cache'}\n")
    out = tmp / "run"
    assert main(["run", str(cfg), "--out", str(out), "--quiet"]) == 0
    return out


@pytest.mark.slow
def test_mixed_run_renders_each_scene_on_its_renderer(mixed_run):
    import pandas as pd

    res = pd.read_csv(mixed_run / "results.csv")
    pairs = set(zip(res["scene"], res["renderer"]))
    assert pairs == {("checker-plane", "embree"), ("gaussian-2d", "analytic"), ("disk-2d", "analytic")}
    a = res[res["renderer"] == "analytic"]
    # the exact reference: no reference noise, the corrected MSE is the MSE
    assert (a["reference_noise_share"] == 0).all() and np.allclose(a["mse_corrected"], a["mse"])
    f = get_integrand("gaussian-2d")
    row = a[(a["scene"] == "gaussian-2d") & (a["sampler"] == "random") & (a["spp"] == 16)].iloc[0]
    from harness.images import read_exr

    px, _ = read_exr(mixed_run / row["exr"])
    assert row["mse"] == pytest.approx(float(((px.astype(np.float64) - np.float32(f.integral)) ** 2).mean()), rel=1e-6)


@pytest.mark.slow
def test_mixed_run_writes_the_koksma_hlawka_table_and_section(mixed_run):
    from harness.integrands import koksma_hlawka

    header = (mixed_run / "koksma_hlawka.csv").read_text().splitlines()[0].split(",")
    # the schema version, then the nine specified columns in their order, then how D* was obtained
    assert (
        header[:10]
        == [
            "version",
            "integrand",
            "sampler",
            "spp",
            "seed",
            "star_discrepancy",
            "variation_hk",
            "bound",
            "abs_error",
            "holds",
        ]
        and header[10] == "discrepancy_method"
    )
    kh = koksma_hlawka.read(mixed_run)
    assert set(kh["integrand"]) == {"gaussian-2d", "disk-2d"} and len(kh) == 2 * 5 * 3 * 2
    g, d = kh[kh["integrand"] == "gaussian-2d"], kh[kh["integrand"] == "disk-2d"]
    assert (g["holds"] == True).all() and (g["discrepancy_method"] == "exact").all()  # noqa: E712
    assert d["holds"].isna().all() and np.isinf(d["bound"]).all()
    page = (mixed_run / "index.html").read_text()
    assert 'section id="integrands"' in page and "section-failed" not in page
    # each scene is drawn on the renderer that renders it; the pairs the run never
    # renders (an integrand on embree) are not reported missing
    assert 'section id="lecture"' in page and "This run folder is incomplete" not in page
    import json

    assert "kh-gaussian_2d" in json.loads((mixed_run / "report" / "plots.json").read_text())["plots"]


def test_negative_integral_row_in_a_subprocess():
    """genz-oscillatory-4d integrates to -0.233: the clamped reference is black, where
    flip-evaluator would end the process (exit 255); the metrics row reports FLIP as NaN."""
    code = (
        "import numpy as np\n"
        "from harness.metrics import compute_row, Reference\n"
        "from harness.integrands import get_integrand\n"
        "from harness.renderers.analytic import AnalyticRenderer, IntegrandScene, Film\n"
        "f = get_integrand('genz-oscillatory-4d')\n"
        "img = AnalyticRenderer().render(IntegrandScene(f.name, '', f, Film(4, 4)), 'sobol', {}, 16, 0)\n"
        "ref = Reference(np.full((4, 4, 3), f.integral, np.float32), None, 1, 2)\n"
        "row = compute_row(img, ref)\n"
        "assert np.isnan(row['flip']) and row['mse'] > 0, row\n"
        "print('ok')\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0 and r.stdout.strip() == "ok", r.stdout + r.stderr


def test_owen_acceptance_follows_the_log_factor():
    """Owen (1997): Var = O(N^-3 log^(d-1) N); over [N1, N2] the log factor flattens a
    log-log fit by (d-1)(ln ln N2 - ln ln N1)/(ln N2 - ln N1). The target's 2D threshold
    is -2.5 (the log factor alone would allow -2.74 there)."""
    from harness.integrands.rates import acceptance_range, owen_slow_end
    from samplers.base import Rate

    flat = 3 * (math.log(math.log(4096)) - math.log(math.log(4))) / (math.log(4096) - math.log(4))
    assert owen_slow_end(2, 4, 4096) == -2.5
    assert owen_slow_end(4, 4, 4096) == pytest.approx(-3 + flat)
    lo, hi = acceptance_range(Rate(-3.0, -3.0, "owen"), 2)
    assert hi == -2.5 and lo == pytest.approx(-3.15)
    assert acceptance_range(Rate(-2.0, -2.0, "jitter", dims=2), 4) == pytest.approx((-2.15, -0.85))
    assert acceptance_range(Rate(-2.0, -2.0, "jitter", dims=2), 2) == pytest.approx((-2.15, -1.85))
    # a pairwise net above 2D: from its steep end to the MC rate of the cross-pair terms
    assert acceptance_range(Rate(-3.0, -3.0, "pairs", dims=2), 4) == pytest.approx((-3.15, -0.85))
    # deterministic (Koksma-Hlawka, (log N)^d / N): the squared bound's slope over 4..4096
    flat1 = flat / 3
    lo, hi = acceptance_range(Rate(-2.0, -2.0, "kh"), 4, deterministic=True)
    assert hi == pytest.approx(-2 + 8 * flat1)


def test_wrong_declared_integral_is_warned_about():
    import warnings as _w

    from harness.renderers.analytic import check_declared_integral

    good = parse_declaration({"name": "xy", "dims": 2, "expr": "x0 * x1", "integral": 0.25})
    disk = parse_declaration({"name": "q", "dims": 2, "expr": "x0**2 + x1**2 < 1", "integral": math.pi / 4})
    with _w.catch_warnings():
        _w.simplefilter("error")
        assert check_declared_integral(good) < 6 and check_declared_integral(disk) < 6
    bad = parse_declaration({"name": "xy", "dims": 2, "expr": "x0 * x1", "integral": 0.2501})
    with pytest.warns(UserWarning, match="differs from an RQMC estimate"):
        assert check_declared_integral(bad) > 6


def test_rate_verdict_reads_the_interval_against_the_accepted_range():
    from harness.integrands.rates import declared_rate, rate_verdict

    mc, det = declared_rate("random", {}, "smooth")
    assert (mc.steepest, mc.slowest, det) == (-1.0, -1.0, False)
    assert rate_verdict(mc, 2, -1.05, -0.95)[0] == "as expected"
    assert rate_verdict(mc, 2, -0.84, -0.70)[0] == "slower than expected"  # accepted up to -0.85
    assert rate_verdict(mc, 2, -2.2, -2.1)[0] == "faster than expected"
    assert rate_verdict(None, 2, -1.0, -1.0)[0] == "no expectation"
    assert rate_verdict(mc, 2, math.nan, math.nan)[0] == "no expectation"
    net, _ = declared_rate("sobol", {}, "smooth")
    assert rate_verdict(net, 2, -2.45, -2.40)[0] == "slower than expected"  # Owen 1997: <= -2.5 in 2D
    assert declared_rate("halton_fixed", {}, "smooth")[1] is True
    assert declared_rate("random", {}, "other") == (None, False)


def test_kh_figure_has_one_panel_per_sampler(tmp_path):
    """Small multiples with the bound where finite, 'not applicable' where the variation is infinite."""
    from harness.report.sections.integrands import kh_plot, kh_spec

    curves = [
        {
            "label": lab,
            "spp": [4, 16, 64],
            "error": [1e-1, 3e-2, 1e-2],
            "bound": [1.0, 0.3, 0.1],
            "bound_lower": [0.5, 0.1, 0.01],
        }
        for lab in ("random", "sobol", "stratified", "pmj02")
    ]
    labels = ["random", "sobol", "stratified", "pmj02"]
    spec = kh_spec("product-4d", curves, labels, 21.5, 4)
    assert [p["title"] for p in spec["panels"]] == labels
    assert "V_HK = 21.5" in spec["title"] and "D* bracketed" in spec["title"]
    assert kh_plot(tmp_path / "f.pdf", "product-4d", curves, labels, 21.5, 4).stat().st_size > 1000
    inf = [{**c, "bound": [math.inf] * 3, "bound_lower": [math.inf] * 3} for c in curves[:2]]
    spec = kh_spec("disk-2d", inf, ["random", "sobol"], math.inf, 2)
    assert [p["note"] for p in spec["panels"]] == ["bound: not applicable"] * 2 and "V_HK = ∞" in spec["title"]


def test_ci_baseline_rates_on_known_answers_match_theory():
    """configs/baselines/ci.json's analytic curves (what `samplerbench check` holds the CI run
    to) are judged by the report's rate verdict: a baseline regenerated from a broken sampler
    fails here. Every randomized curve with an interval is 'as expected' except on gaussian-2d:
    sobol's N <= 64 slope (-2.2) has not reached Owen's <= -2.5 (it does over 4..1024: -2.61,
    docs/METHODS.md section 6), pinned as 'slower'; halton-owen's (-1.85) lies on the accepted
    range's edge (-2 + 0.15), so a regenerated baseline may land either side: it must stay
    steeper than -1.75, far from Monte Carlo's -1."""
    import json
    from pathlib import Path

    from harness.integrands.rates import declared_rate, rate_verdict

    base = json.loads((Path(__file__).parents[1] / "configs" / "baselines" / "ci.json").read_text())
    spp = sorted({lv["spp"] for lv in base["levels"] if lv["renderer"] == "analytic"})
    params = {"halton-owen": ("halton", {"randomization": "owen"})}
    seen = {}
    for c in base["curves"]:
        if c["renderer"] != "analytic" or c["metric"] != "mse" or c["slope_lo"] is None:
            continue
        name, p = params.get(c["sampler"], (c["sampler"], {}))
        f = get_integrand(c["scene"])
        declared, det = declared_rate(name, p, f.kind)
        seen[(c["scene"], c["sampler"])] = rate_verdict(
            declared, f.dims, c["slope_lo"], c["slope_hi"], spp[0], spp[-1], det
        )[0]
    assert len(seen) == 8, seen  # random, stratified, halton-owen, sobol on gaussian-2d and disk-2d
    want = {k: "as expected" for k in seen}
    want[("gaussian-2d", "sobol")] = "slower than expected"
    edge = ("gaussian-2d", "halton-owen")
    assert seen.pop(edge) in ("as expected", "slower than expected") and want.pop(edge)
    assert seen == want
    assert (
        next(
            c["slope"]
            for c in base["curves"]
            if c["renderer"] == "analytic" and c["metric"] == "mse" and (c["scene"], c["sampler"]) == edge
        )
        < -1.75
    )


def test_verdict_simulation_uses_the_run_estimates_and_can_fail():
    """harness.studies.verdict_sim: its per-seed MSE is the renderer's (prefixes of a nested
    sampler's top level = the per-level renders), a correct claim passes and a wrong one fails."""
    from harness.studies import verdict_sim as vs

    rows = vs.seed_set_mse("gaussian-2d", "sobol", {}, [3], levels=(4, 16), pixels=4)
    f = get_integrand("gaussian-2d")
    for row in rows:
        img = AnalyticRenderer().render(_scene(f, 2), "sobol", {}, row["spp"], 3)
        want = float(((img.pixels[..., 0].astype(np.float64) - np.float32(f.integral)) ** 2).mean())
        assert row["mse"] == pytest.approx(want, rel=1e-6)  # float32 pixels, sums in another order
    res = vs.simulate(
        1,
        cases=[("gaussian-2d", "random", {})],
        wrong=[("gaussian-2d", "random", "stratified")],
        levels=(4, 16, 64),
        seeds=8,
        pixels=16,
        deltas=(1.0,),
    )
    case = res["cases"]["gaussian-2d/random"]
    assert case["report"] == {"as expected": 1}  # random's -1 claim holds
    assert case["power"] == {"1.0": 1}  # a claim of 0 (1 slower) is refused
    assert res["wrong"]["gaussian-2d/random judged as stratified"] == {"detected": 1, "n": 1}
    assert "| gaussian-2d/random |" in vs.format_table(res)
