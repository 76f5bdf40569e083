"""Error rates of the sampler contract's statistical checks (``check-sampler``).

Run::

    python -m samplers.contract_rates                  # 100 seeds per correct sampler
    python -m samplers.contract_rates --seeds 20 --json rates.json

Four checks of :class:`samplers.contract.SamplerContract` depend on the sampler's seed
(the others compare bits and cannot fail by chance for a correct sampler):
``uniform_histogram`` (chi-square, p > 1e-6 per dimension), ``no_correlation_between_
dimensions`` (|r| < 5 / sqrt(N) for 15 pairs), ``dims_past_table_defined`` (chi-square and
correlation of the padding) and ``declared_rate_on_known_integrands`` (fitted MSE slope
within 0.35 of the declared range).  This script runs those four, at the sizes
``check-sampler`` uses by default (64 pixels x 256 spp), at ``--seeds`` seeds:

* **false-fail rate**: every built-in sampler configuration (and a ``points`` file with a
  toroidal shift) -- the fraction of seeds at which any of the four fails, with a
  Clopper-Pearson 95 % upper bound over all randomized configurations together;
* **power**: broken samplers defined below -- the kinds the tests inject (values out of
  range, a call counter leaking into the values: the full suite, since the checks that
  catch them are exact) and subtle ones parameterized by how broken they are: a marginal
  bias (a share ``p`` of values squeezed into [0, 1/2)), a correlation ``rho`` between
  dims 0 and 1, and declared smooth rates steeper than the true one by ``delta``
  (independent uniforms, true -1; jittered sampling, true -2).

Deterministic configurations (``halton_fixed``, ``halton`` without randomization) give the
same verdict at every seed: they count once.  The fixtures are :class:`samplers.Sampler`
subclasses written over ``xp`` like any plugin, loaded by ``"module:Class"`` reference
with parameters (the plugin path ``check-sampler`` takes).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

import samplers
from samplers import contract
from samplers.base import SamplerFacts

#: The seed-dependent checks (the rest are exact comparisons).
STATISTICAL = (
    "test_uniform_histogram",
    "test_no_correlation_between_dimensions",
    "test_dims_past_table_defined",
    "test_declared_rate_on_known_integrands",
)

#: Built-in configurations whose false-fail rate is measured.
BUILTINS = (
    ("random", {}),
    ("fixed", {}),
    ("stratified", {}),
    ("halton", {"randomization": "rotation"}),
    ("halton", {"randomization": "permute"}),
    ("halton", {"randomization": "owen"}),
    ("halton", {"randomization": "none"}),
    ("halton_fixed", {}),
    ("sobol", {}),
    ("pmj02", {}),
    ("lattice", {}),
    ("zsobol", {"width": 16, "height": 8}),
    ("padded_sobol", {}),
    ("pmj02bn", {}),
    ("sobol", {"dither": "blue_noise", "width": 16}),
    ("pmj02bn", {"dither": "blue_noise", "width": 16}),
)

_U32 = 2.0**32


def _threshold(p: float) -> int:
    return min(int(p * _U32), 2**32 - 1)


class _Uniform(samplers.Sampler):
    """Independent uniforms (as ``random``); the base of the broken fixtures."""

    nested = True
    randomized = True
    mse_rates = {
        "smooth": samplers.Rate(-1.0, -1.0, "Monte Carlo"),
        "discontinuous": samplers.Rate(-1.0, -1.0, "Monte Carlo"),
    }

    def _bits(self, xp, pixel, index, dim):
        return samplers.hash4(xp.opaque(self.seed), pixel, index, xp.asuint(dim))


class OutOfRange(_Uniform):
    """Values in [0, 2)."""

    def _sample(self, xp, pixel, index, dim):
        return xp.to_float(self._bits(xp, pixel, index, dim)) * 2.0


class Impure(_Uniform):
    """A per-instance call counter leaks into the low bits: batch splits change the values."""

    def __init__(self, **kw):
        super().__init__(**kw)
        self.calls = 0

    def _sample(self, xp, pixel, index, dim):
        self.calls += 1
        return xp.to_float(self._bits(xp, pixel, index, dim) ^ (self.calls << 8))


class MarginalBias(_Uniform):
    """A share ``p`` of the values (chosen by a hash) is halved: density 1 + p on [0, 1/2),
    1 - p on [1/2, 1) in every dimension."""

    param_names = ("p",)

    def __init__(self, p=0.05, **kw):
        super().__init__(**kw)
        self.params = {"p": p}
        self.thr = _threshold(p)

    def _sample(self, xp, pixel, index, dim):
        u = self._bits(xp, pixel, index, dim)
        pick = samplers.hash4(xp.opaque(self.seed ^ 0x51ED270B), pixel, index, xp.asuint(dim)) < self.thr
        return xp.to_float(xp.where(pick, u >> 1, u))


class Correlated(_Uniform):
    """Dimension 1 repeats dimension 0's value with probability ``rho`` (Pearson r = rho)."""

    param_names = ("rho",)

    def __init__(self, rho=0.05, **kw):
        super().__init__(**kw)
        self.params = {"rho": rho}
        self.thr = _threshold(rho)

    def _sample(self, xp, pixel, index, dim):
        d = xp.asuint(dim)
        copy = (d == 1) & (samplers.hash3(xp.opaque(self.seed ^ 0x2545F491), pixel, index) < self.thr)
        return xp.to_float(self._bits(xp, pixel, index, xp.where(copy, xp.full_like(d, 0), d)))


def _claiming(rate_of):
    """facts_for / __init__ pair declaring the smooth rate ``rate_of(delta)``."""

    def facts_for(cls, params):
        f = super(cls, cls).facts_for(params)
        rates = dict(f.mse_rates)
        s = rate_of(float(params.get("delta", 0.5)))
        rates["smooth"] = samplers.Rate(s, s, "a wrong claim (contract_rates fixture)")
        return SamplerFacts(nested=f.nested, randomized=f.randomized, mse_rates=rates)

    return classmethod(facts_for)


class OverClaimsMC(_Uniform):
    """Independent uniforms (smooth MSE rate -1) declaring a smooth rate ``-1 - delta``."""

    param_names = ("delta",)
    facts_for = _claiming(lambda delta: -1.0 - delta)

    def __init__(self, delta=0.5, **kw):
        super().__init__(**kw)
        self.params = {"delta": delta}
        self.mse_rates = dict(type(self).facts_for(self.params).mse_rates)

    def _sample(self, xp, pixel, index, dim):
        return xp.to_float(self._bits(xp, pixel, index, dim))


class OverClaimsJittered(samplers.get_class("stratified")):
    """Jittered sampling (smooth MSE rate -2) declaring a smooth rate ``-2 - delta``."""

    name = "overclaims-jittered"
    param_names = ("delta",)
    facts_for = _claiming(lambda delta: -2.0 - delta)

    def __init__(self, delta=0.5, **kw):
        super().__init__(**kw)
        self.params = {"delta": delta}
        self.mse_rates = dict(type(self).facts_for(self.params).mse_rates)


def _ref(cls) -> str:
    return f"{__name__}:{cls.__name__}"


#: Broken samplers: (label, reference, params, the check meant to catch it, checks run).
BROKEN = (
    [
        ("out of range [0, 2)", _ref(OutOfRange), {}, "test_range_and_dtype", None),
        ("impure (call counter)", _ref(Impure), {}, "test_batch_split_and_order", None),
    ]
    + [
        (f"marginal bias p={p}", _ref(MarginalBias), {"p": p}, "test_uniform_histogram", STATISTICAL)
        for p in (0.02, 0.04, 0.06, 0.08)
    ]
    + [
        (f"correlation rho={r}", _ref(Correlated), {"rho": r}, "test_no_correlation_between_dimensions", STATISTICAL)
        for r in (0.02, 0.03, 0.04, 0.05, 0.06)
    ]
    + [
        (
            f"MC claims smooth -{1 + d:g}",
            _ref(OverClaimsMC),
            {"delta": d},
            "test_declared_rate_on_known_integrands",
            STATISTICAL,
        )
        for d in (0.25, 0.35, 0.45, 0.5, 1.0)
    ]
    + [
        (
            f"jittered claims smooth -{2 + d:g}",
            _ref(OverClaimsJittered),
            {"delta": d},
            "test_declared_rate_on_known_integrands",
            STATISTICAL,
        )
        for d in (0.25, 0.5, 1.0)
    ]
)


def _label(name, params):
    return name + "".join(f" {k}={v}" for k, v in params.items())


def _failures(name, params, seed, checks):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = contract.run_contract(name, params, checks=list(checks) if checks else None, seed=seed)
    return {r.check for r in res if r.status == "FAIL"}


def _upper95(k, n):
    from scipy import stats

    return float(stats.binomtest(k, n).proportion_ci(0.95, method="exact").high)


def seeds_of(n: int, start: int = 1000) -> list[int]:
    """The seeds measured: ``start, start + 10, ...`` (the rate check adds 4: no overlap)."""
    return [start + 10 * k for k in range(n)]


def measure(
    n_seeds: int = 100,
    n_broken_seeds: int | None = None,
    start: int = 1000,
    builtins=BUILTINS,
    broken=BROKEN,
    log=print,
) -> dict:
    """The false-fail and power table (see the module docstring) as a dict."""
    n_broken_seeds = n_seeds if n_broken_seeds is None else n_broken_seeds
    out = {
        "seeds": n_seeds,
        "broken_seeds": n_broken_seeds,
        "start": start,
        "checks": list(STATISTICAL),
        "correct": [],
        "broken": [],
    }
    with tempfile.TemporaryDirectory() as tmp:
        pts = Path(tmp) / "sobol-256x6.npy"  # a point file: one Owen-scrambled Sobol' set
        s = samplers.create("sobol", seed=1, spp=256)
        px = np.zeros(256, np.uint32)
        np.save(pts, s.sample_dims(px, np.arange(256, dtype=np.uint32), range(6)).astype(np.float64))
        configs = list(builtins) + [("points", {"file": str(pts), "shift": "toroidal"})]
        for name, params in configs:
            t0 = time.perf_counter()
            deterministic = not samplers.facts(name, params).randomized
            seeds = seeds_of(1 if deterministic else n_seeds, start)
            per_check = dict.fromkeys(STATISTICAL, 0)
            failed = 0
            for seed in seeds:
                bad = _failures(name, params, seed, STATISTICAL)
                failed += bool(bad)
                for c in bad:
                    per_check[c] += 1
            label = "points (Sobol' file, toroidal)" if name == "points" else _label(name, params)
            row = {
                "sampler": label,
                "runs": len(seeds),
                "failed": failed,
                "deterministic": deterministic,
                "per_check": {k[5:]: v for k, v in per_check.items() if v},
            }
            out["correct"].append(row)
            log(
                f"  {label:<34} {failed}/{len(seeds)} runs failed {row['per_check'] or ''}"
                f" ({time.perf_counter() - t0:.0f} s)"
            )
    runs = sum(r["runs"] for r in out["correct"] if not r["deterministic"])
    fails = sum(r["failed"] for r in out["correct"] if not r["deterministic"])
    out["false_fail"] = {"runs": runs, "failed": fails, "upper95": _upper95(fails, runs)}
    log(f"false-fail: {fails}/{runs} randomized runs, 95 % upper bound {out['false_fail']['upper95']:.4f}")
    for label, ref, params, meant, checks in broken:
        seeds = seeds_of(n_broken_seeds, start)
        caught = by_meant = 0
        for seed in seeds:
            bad = _failures(ref, params, seed, checks)
            caught += bool(bad)
            by_meant += meant in bad
        out["broken"].append(
            {
                "sampler": label,
                "runs": len(seeds),
                "caught": caught,
                "caught_by": meant[5:],
                "caught_by_meant": by_meant,
            }
        )
        log(f"  {label:<34} caught {caught}/{len(seeds)} (by {meant[5:]}: {by_meant})")
    return out


def markdown(res: dict) -> str:
    """The table docs/SAMPLERS.md quotes."""
    lines = ["| sampler | runs | failed (any statistical check) |", "|---|---|---|"]
    for r in res["correct"]:
        extra = " (deterministic: one run)" if r["deterministic"] else ""
        which = ", ".join(f"{k} {v}" for k, v in r["per_check"].items())
        lines.append(f"| {r['sampler']}{extra} | {r['runs']} | {r['failed']}{' — ' + which if which else ''} |")
    ff = res["false_fail"]
    lines += [
        "",
        f"False-fail rate: {ff['failed']}/{ff['runs']} randomized runs (95 % upper bound {100 * ff['upper95']:.2f} %).",
        "",
        "| broken sampler | runs | caught | by the check meant for it |",
        "|---|---|---|---|",
    ]
    for r in res["broken"]:
        lines.append(f"| {r['sampler']} | {r['runs']} | {r['caught']} | {r['caught_by_meant']} ({r['caught_by']}) |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m samplers.contract_rates", description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=100, help="seeds per randomized correct sampler (default 100)")
    ap.add_argument("--broken-seeds", type=int, default=None, help="seeds per broken sampler (default: --seeds)")
    ap.add_argument("--start", type=int, default=1000, help="first seed (default 1000)")
    ap.add_argument("--json", type=Path, help="also write the results here")
    args = ap.parse_args(argv)
    res = measure(args.seeds, args.broken_seeds, args.start)
    print(markdown(res))
    if args.json:
        args.json.write_text(json.dumps(res, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
