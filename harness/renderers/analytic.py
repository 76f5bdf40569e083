"""The ``analytic`` renderer: integrands with known integrals, one independent estimate per pixel.

Its "scenes" are integrands on ``[0, 1]^d`` (:mod:`harness.integrands`).  Pixel ``p``'s
value is the sampler's quadrature of ``f``: the mean of ``f(u)`` over the sample indices
``0 .. spp-1`` with ``u = (sample(p, i, 0), ..., sample(p, i, d-1))``, written to all three
channels.  Pixels are thus independent replicates of the same estimator (except for
samplers that correlate pixels on purpose: ``fixed`` repeats one sequence, ``zsobol``
orders one global sequence), the image's MSE against the exact integral estimates the
estimator's mean squared error, and every metric, fit, flag and report section of the
harness applies unchanged.

The reference is exact: the reference sampler :data:`EXACT` returns the integral in every
pixel, so all reference batches are equal and the batch-means variance of the mean is
exactly 0 (no reference noise, ``mse_corrected == mse``).

Each render also records, for pixel :data:`KH_PIXEL`, what the Koksma–Hlawka table
(:mod:`harness.integrands.koksma_hlawka`) needs: that pixel's estimate and absolute
error (float64, before the image's float32 rounding) and the star discrepancy of its
point set -- exact in 1 and 2 dimensions up to 4096 points, a delta-cover upper bound
(with its lower bound) otherwise (:mod:`harness.integrands.discrepancy`).

Config (``renderers: [{name: analytic, options: {star_discrepancy: auto}}]``):
``star_discrepancy`` is ``auto`` (exact where possible, else the bound), ``exact``
(an error for d > 2 or spp > 4096) or ``bound``.
"""

from __future__ import annotations

import hashlib
import json
import numbers
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from harness import ConfigError, RendererError

#: bumped whenever images change bit-wise (reference caches key on it)
ANALYTIC_VERSION = "1"
#: The reference sampler: the exact integral in every pixel.
EXACT = "exact"
#: The pixel whose point set the Koksma–Hlawka table examines.
KH_PIXEL = 0
DISCREPANCY_METHODS = ("auto", "exact", "bound")
#: Options a config's ``{name: analytic, options: {...}}`` may give.
RENDERER_OPTIONS = ("star_discrepancy", "threads")
#: Sample points evaluated per chunk (bounds memory: d float32 + a few float64 per point).
CHUNK_POINTS = 1 << 18


# =========================================================================== scenes
@dataclass(frozen=True)
class Film:
    """The image size: ``width * height`` replicate pixels."""

    width: int
    height: int


class _NoIntegrator:
    max_depth = None
    rr_depth = None

    @staticmethod
    def to_dict() -> dict:
        return {}


@dataclass
class IntegrandScene:
    """An integrand posing as a scene (what the runner needs: camera size, hash, name)."""

    name: str
    source: str
    integrand: object
    camera: Film
    integrator: _NoIntegrator = _NoIntegrator()

    def content_hash(self) -> str:
        h = hashlib.sha256(
            json.dumps(
                {"integrand": self.integrand.content_hash(), "film": [self.camera.width, self.camera.height]},
                sort_keys=True,
            ).encode()
        )
        return h.hexdigest()


def is_integrand_scene(sc) -> bool:
    """Whether a config SceneSpec or a job's :class:`harness.run.jobs.SceneSpec` is an integrand."""
    return getattr(sc, "integrand", None) is not None


def renders_scene(renderer_name: str, sc) -> bool:
    """Whether ``renderer_name`` renders scene ``sc``: analytic renders integrands, the others the rest."""
    return (renderer_name == "analytic") == is_integrand_scene(sc)


def job_integrand(cfg, sc) -> str:
    """The job spec's ``integrand`` field of a config SceneSpec: JSON of what to resolve, paths absolute.

    A string (hashable, picklable): the built-in name, the integrand file's absolute path,
    or the inline declaration, with the config's folder (for entry-point modules beside it).
    """
    from harness.integrands import is_integrand_file

    value = sc.integrand
    if isinstance(value, str) and is_integrand_file(value):
        p = Path(value).expanduser()
        if not p.is_absolute() and cfg._source:
            p = Path(cfg._source).parent / p
        value = str(p.resolve())
    base = str(Path(cfg._source).parent.resolve()) if cfg._source else None
    return json.dumps({"integrand": value, "base_dir": base}, sort_keys=True)


def load_scene_spec(spec) -> IntegrandScene:
    """The IntegrandScene of a job's scene spec (``integrand`` from :func:`job_integrand`)."""
    from harness.integrands import resolve

    d = json.loads(spec.integrand)
    f = resolve(d["integrand"], base_dir=Path(d["base_dir"]) if d.get("base_dir") else None)
    w, h = spec.resolution
    return IntegrandScene(name=f.name, source=f.source, integrand=f, camera=Film(int(w), int(h)))


def load_cli_scene(text: str, resolution=None, max_depth=None, rr_depth=None) -> IntegrandScene:
    """``samplerbench render --renderer analytic --scene NAME|FILE.yaml``: the integrand scene.

    ``resolution`` is an int (square) or (w, h); default :data:`CLI_RESOLUTION` pixels.
    """
    from harness import UserError
    from harness.integrands import resolve

    if max_depth is not None or rr_depth is not None:
        raise UserError(
            "the analytic renderer takes no --max-depth / --rr-depth (it traces no paths)",
            key="--max-depth" if max_depth is not None else "--rr-depth",
        )
    f = resolve(text, base_dir=Path.cwd())
    r = CLI_RESOLUTION if resolution is None else resolution
    w, h = (r, r) if isinstance(r, int) else r
    return IntegrandScene(name=f.name, source=f.source, integrand=f, camera=Film(int(w), int(h)))


#: Default image size of ``samplerbench render --renderer analytic`` (replicate estimates).
CLI_RESOLUTION = 16


# =========================================================================== Koksma–Hlawka
_KH_MEMO: dict = {}


def point_set_discrepancy(points: np.ndarray, method: str) -> dict:
    """Star discrepancy of one pixel's points by ``method`` (auto | exact | bound)."""
    from harness.integrands import discrepancy as disc

    n, d = points.shape
    exact_ok = d <= 2 and n <= disc.EXACT_MAX_N
    if method == "exact" and not exact_ok:
        raise RendererError(
            f"the exact star discrepancy needs d <= 2 and N <= {disc.EXACT_MAX_N}, got d = {d}, N = {n}",
            key="star_discrepancy",
            allowed="auto, bound",
        )
    if method in ("exact", "auto") and exact_ok:
        v = disc.star_discrepancy_2d(points)
        return {"star_discrepancy": v, "star_discrepancy_lower": v, "discrepancy_method": "exact"}
    lo, hi, m = disc.star_discrepancy_bounds(points)
    return {"star_discrepancy": hi, "star_discrepancy_lower": lo, "discrepancy_method": disc.describe_bound(d, m)}


# =========================================================================== renderer
class AnalyticRenderer:
    """Renderer protocol implementation for integrands with known integrals.

    Parameters
    ----------
    threads : int, optional
        Accepted for the protocol (the executor sets it); evaluation is one numpy thread.
    star_discrepancy : str
        How the Koksma–Hlawka pixel's discrepancy is computed: ``auto``, ``exact``, ``bound``.
    """

    name = "analytic"
    reference_sampler = EXACT  # see harness.run.plan.reference_sampler

    def __init__(self, threads: int | None = None, star_discrepancy: str = "auto"):
        if threads is not None and (
            isinstance(threads, bool) or not isinstance(threads, numbers.Integral) or threads < 1
        ):
            raise RendererError(f"threads must be a positive integer, got {threads!r}", key="threads")
        if star_discrepancy not in DISCREPANCY_METHODS:
            raise RendererError(
                f"unknown star_discrepancy method {star_discrepancy!r}",
                key="options.star_discrepancy",
                allowed=", ".join(DISCREPANCY_METHODS),
            )
        self.threads = threads or 1
        self.star_discrepancy = star_discrepancy

    def version(self) -> str:
        import harness

        return f"samplerbench-analytic {harness.__version__}.{ANALYTIC_VERSION}"

    def supports_sampler(self, sampler_name: str) -> bool:
        import samplers

        return sampler_name == EXACT or (not sampler_name.startswith("mitsuba:") and samplers.is_known(sampler_name))

    def render(self, scene: IntegrandScene, sampler_name: str, sampler_params: dict | None, spp: int, seed: int):
        """Estimate the integral in every pixel; returns a :class:`harness.images.Image`.

        Non-finite values of ``f`` (a declared integrand's poles) are excluded from
        their pixel's mean and counted in ``Image.nan_count``.
        """
        import samplers
        from harness.images import Image

        f = scene.integrand
        W, H = scene.camera.width, scene.camera.height
        npix, d = W * H, f.dims
        params = dict(sampler_params or {})
        meta = {
            "scene": scene.name,
            "scene_source": scene.source,
            "scene_hash": scene.content_hash(),
            "renderer": self.name,
            "renderer_version": self.version(),
            "sampler": sampler_name,
            "sampler_params": params,
            "spp": int(spp),
            "seed": int(seed),
            "width": W,
            "height": H,
            "integrand": f.facts(),
            "dims_used": [0, d - 1],
        }
        t0 = time.perf_counter()
        if sampler_name == EXACT:
            pixels = np.full((H, W, 3), f.integral, dtype=np.float32)
            return Image(
                pixels=pixels, metadata={**meta, "kind": "exact"}, nan_count=0, render_seconds=time.perf_counter() - t0
            )
        if not self.supports_sampler(sampler_name):
            raise RendererError(
                f"renderer 'analytic' does not support sampler {sampler_name!r}",
                allowed="shared samplers (samplers.names())",
            )
        s = samplers.create(sampler_name, seed=seed, spp=spp, **samplers.with_image_size(sampler_name, params, W, H))
        if s.max_dims is not None and d > s.max_dims and not s.pads:
            raise RendererError(
                f"integrand {f.name!r} has d = {d} but sampler {sampler_name!r} covers "
                f"{s.max_dims} dimensions and cannot pad",
                key="sampler",
                allowed=f"integrands with d <= {s.max_dims}, or a sampler that covers d",
            )
        sums = np.zeros(npix)
        counts = np.zeros(npix, dtype=np.int64)
        kh_points = None
        per = max(1, CHUNK_POINTS // max(spp, 1))
        index1 = np.arange(spp, dtype=np.uint32)
        dims = list(range(d))
        for p0 in range(0, npix, per):
            p1 = min(npix, p0 + per)
            pix = np.repeat(np.arange(p0, p1, dtype=np.uint32), spp)
            idx = np.tile(index1, p1 - p0)
            u = s.sample_dims(pix, idx, dims).astype(np.float64)
            v = np.asarray(f.func(u), dtype=np.float64).reshape(-1)
            if v.shape[0] != u.shape[0]:
                raise RendererError(f"integrand {f.name!r} returned {v.shape[0]} values for {u.shape[0]} points")
            ok = np.isfinite(v)
            v = np.where(ok, v, 0.0).reshape(p1 - p0, spp)
            sums[p0:p1] = v.sum(axis=1)
            counts[p0:p1] = ok.reshape(p1 - p0, spp).sum(axis=1)
            if p0 <= KH_PIXEL < p1:
                k = KH_PIXEL - p0
                kh_points = u[k * spp : (k + 1) * spp]
                kh_est = float(v[k].sum() / max(counts[KH_PIXEL], 1))
        nan_count = int(npix * spp - counts.sum())
        est = np.where(counts > 0, sums / np.maximum(counts, 1), 0.0)
        pixels = np.repeat(est.reshape(H, W, 1), 3, axis=2).astype(np.float32)
        seconds = time.perf_counter() - t0
        meta["nan_count"] = nan_count
        meta["kh"] = self._kh(sampler_name, params, seed, spp, kh_points, kh_est, f)
        return Image(pixels=pixels, metadata=meta, nan_count=nan_count, render_seconds=seconds)

    def _kh(self, sampler_name, params, seed, spp, points, estimate, f) -> dict:
        """The Koksma–Hlawka pixel's numbers (discrepancy memoized per point set)."""
        t = time.perf_counter()
        key = (
            sampler_name,
            json.dumps(params, sort_keys=True),
            seed,
            spp,
            points.shape[1],
            self.star_discrepancy,
            hashlib.sha256(points.tobytes()).hexdigest(),
        )
        if key not in _KH_MEMO:
            if len(_KH_MEMO) > 4096:
                _KH_MEMO.clear()
            _KH_MEMO[key] = point_set_discrepancy(points, self.star_discrepancy)
        return {
            "pixel": KH_PIXEL,
            "n": int(spp),
            "estimate": estimate,
            "abs_error": abs(estimate - f.integral),
            **_KH_MEMO[key],
            "seconds": time.perf_counter() - t,
        }


# =========================================================================== config checks
#: Randomized QMC check of a declared integral: replicates x points (Owen-scrambled Sobol').
CHECK_REPLICATES, CHECK_POINTS = 8, 4096
#: Warn when the declared integral is this many standard errors from the RQMC estimate.
CHECK_Z = 6.0


def check_declared_integral(f) -> float:
    """Warn when a declared integral disagrees with an independent RQMC estimate; returns z.

    Eight independently scrambled Sobol' replicates of 4096 points give a mean and its
    standard error; a declared value more than :data:`CHECK_Z` standard errors away
    (plus 1e-12 relative, for integrands the estimate gets exactly) is almost surely
    wrong: under a correct declaration the replicate-mean's t statistic with 7 degrees
    of freedom exceeds 6 with probability 5e-4.
    """
    import samplers

    s_est = []
    idx = np.arange(CHECK_POINTS, dtype=np.uint32)
    for r in range(CHECK_REPLICATES):
        s = samplers.create("sobol", seed=0x5EED + r, spp=CHECK_POINTS)
        u = s.sample_dims(np.zeros(CHECK_POINTS, np.uint32), idx, list(range(f.dims))).astype(np.float64)
        with np.errstate(all="ignore"):
            v = np.asarray(f.func(u), dtype=np.float64).reshape(-1)
        s_est.append(float(np.mean(v[np.isfinite(v)])) if np.isfinite(v).any() else float("nan"))
    est = np.asarray(s_est)
    mean, se = float(est.mean()), float(est.std(ddof=1) / np.sqrt(len(est)))
    gap = abs(mean - f.integral)
    z = gap / se if se > 0 else (0.0 if gap <= 1e-12 * max(1.0, abs(f.integral)) else float("inf"))
    if not np.isfinite(mean) or z > CHECK_Z:
        warnings.warn(
            f"integrand {f.name!r}: declared integral {f.integral!r} differs from an RQMC estimate "
            f"{mean:.10g} +- {se:.2g} ({z:.1f} standard errors); errors and rates will be measured "
            f"against the declared value",
            stacklevel=3,
        )
    return z


def check_config(cfg, err) -> None:
    """Analytic-specific validation at config load (``err(msg, loc, allowed)`` makes the ConfigError).

    Checks: the analytic renderer's options (:data:`RENDERER_OPTIONS`; no ``max_depth``);
    every integrand resolves (known name; a declaration with its integral);
    integrand scenes take no ``max_depth``/``rr_depth``; the analytic renderer has an
    integrand to render and every integrand a renderer; ``star_discrepancy: exact``
    only with d <= 2 and spp <= 4096; a sampler whose table is shorter than d and that
    cannot pad is refused (one that pads is warned about: past its table it is
    independent sampling).
    """
    import samplers
    from harness.integrands import IntegrandError, builtin_names, is_integrand_file, resolve
    from harness.integrands.discrepancy import EXACT_MAX_N

    analytic = [r for r in cfg.renderers if r.name == "analytic"]
    for r in analytic:
        ri = cfg.renderers.index(r)
        for key in r.options:
            if key not in RENDERER_OPTIONS:
                why = (
                    f"the analytic renderer takes no {key} (it traces no paths)"
                    if key in ("max_depth", "rr_depth", "variant", "integrator")
                    else f"unknown analytic renderer option {key!r}"
                )
                raise err(why, ("renderers", ri, "options", key), ", ".join(RENDERER_OPTIONS))
        method = r.options.get("star_discrepancy", "auto")
        if method not in DISCREPANCY_METHODS:
            raise err(
                f"unknown star_discrepancy method {method!r}",
                ("renderers", ri, "options", "star_discrepancy"),
                ", ".join(DISCREPANCY_METHODS),
            )
    integrand_scenes = [(i, sc) for i, sc in enumerate(cfg.scenes) if is_integrand_scene(sc)]
    if not analytic and not integrand_scenes:
        return
    base = Path(cfg._source).parent if cfg._source else None
    dims = {}
    for i, sc in integrand_scenes:
        loc = ("scenes", i, "integrand")
        for k in ("max_depth", "rr_depth"):
            if getattr(sc, k) is not None:
                raise err(
                    f"integrand scenes take no {k} (the analytic renderer traces no paths)",
                    ("scenes", i, k),
                    "integrand, label, resolution",
                )
        v = sc.integrand
        try:
            f = resolve(v, base_dir=base)
        except IntegrandError as exc:
            if isinstance(v, str) and not is_integrand_file(v):
                raise err(exc.message, loc, exc.allowed) from None
            if isinstance(v, dict):
                key = f"scenes[{i}].integrand" + (f".{exc.key}" if exc.key else "")
                raise ConfigError(exc.message, file=cfg.where(*loc), key=key, allowed=exc.allowed) from None
            raise  # an integrand file's own error names that file and its key
        dims[sc.key] = f.dims
        if not f.source.startswith("builtin:"):
            check_declared_integral(f)
    if integrand_scenes and not analytic:
        i, sc = integrand_scenes[0]
        raise err(
            f"integrand scene {sc.key!r} needs the analytic renderer", ("renderers",), "add 'analytic' to renderers"
        )
    if analytic and not integrand_scenes:
        raise err(
            "the analytic renderer renders integrands; no scene names one",
            ("scenes",),
            ", ".join(builtin_names()) + " (as 'integrand: NAME'), or an integrand .yaml",
        )
    if not dims:
        return
    dmax = max(dims.values())
    for r in analytic:
        ri = cfg.renderers.index(r)
        method = r.options.get("star_discrepancy", "auto")
        if method == "exact":
            worst = max(dims, key=dims.get)
            if dmax > 2:
                raise err(
                    f"star_discrepancy 'exact' is computed in 1 or 2 dimensions only; integrand "
                    f"{worst!r} has d = {dmax}",
                    ("renderers", ri, "options", "star_discrepancy"),
                    "auto (exact in 2D, a delta-cover bound above), bound",
                )
            big = [n for s in cfg.samplers for n in cfg.sampler_spp(s) if n > EXACT_MAX_N]
            if big:
                raise err(
                    f"star_discrepancy 'exact' is limited to {EXACT_MAX_N} points (O(N^2)); spp {max(big)} is more",
                    ("renderers", ri, "options", "star_discrepancy"),
                    "auto, bound",
                )
    for k, s in enumerate(cfg.samplers):
        if s.native:
            continue
        targets = s.renderers if s.renderers is not None else [r.key for r in cfg.renderers]
        if not any(r.key in targets for r in analytic):
            continue
        try:  # built-in, entry-point plugin or "module:Class" reference
            cls = samplers.get_class(s.name)
        except samplers.SamplerError:
            continue  # the config's sampler check names it
        table = getattr(cls, "max_dims", None)
        if table is None or dmax <= table:
            continue
        worst = max(dims, key=dims.get)
        if not cls.pads:
            raise err(
                f"integrand {worst!r} has d = {dmax} but sampler {s.name!r} covers {table} dimensions and cannot pad",
                ("samplers", k, "name"),
                f"integrands with d <= {table}, or a sampler that covers d",
            )
        warnings.warn(
            f"sampler {s.name!r} covers {table} dimensions; integrand {worst!r} has {dmax}: "
            f"dimensions {table}..{dmax - 1} are padded with independent values",
            stacklevel=2,
        )
