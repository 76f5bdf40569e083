"""Blue-noise masks (void-and-cluster) and blue-noise dithered sampling.

:func:`void_and_cluster` builds a ``size x size`` dither array by Ulichney's algorithm
(1993): a random initial binary pattern is relaxed by moving the tightest cluster's
point to the largest void until stable (the prototype), then ranks are assigned by
removing tightest clusters (phase 1), filling largest voids up to half (phase 2) and
filling the tightest clusters of the remaining zeros (phase 3).  "Tight" and "void" are
read off a toroidal Gaussian filter of the pattern (sigma 1.5 pixels), kept up to date
incrementally.  Deterministic (numpy PCG64 seeded by mask number), cached in memory
and under ``$SAMPLERBENCH_CACHE/samplers/`` (default ``./cache``).

:class:`DitherMixin` gives a low-discrepancy sampler the parameter ``dither``:

* ``none`` (default): the sampler unchanged;
* ``blue_noise``: every pixel draws the *same* point set (the sampler's values of pixel
  0) shifted toroidally by a per-pixel offset read from blue-noise masks tiled over the
  image, one mask per dimension (two per pair) -- Georgiev & Fajardo 2016's blue-noise
  dithered sampling.  Neighbouring pixels get distant offsets, so their errors are
  negatively correlated and the error image's power moves to high frequencies.  Per seed
  the masks' tiling origin and a uniform shift per dimension (the same in every pixel)
  change, so each sample is uniform over seeds and the estimator unbiased.  Needs the
  image ``width`` (injected by the renderers, as for ``zsobol``); ``dither_size`` is the
  mask side (a power of two, default 64).

Arithmetic is exact uint32 (the base value's 24 bits plus the offset, mod 2^32), so numpy
and Dr.Jit give the same bits.  Masks for pairs past :data:`N_MASK_PAIRS` reuse the masks
at a hashed toroidal offset (a shifted blue-noise mask is still one).

References
----------
.. [1] R. Ulichney, "The void-and-cluster method for dither array generation", Proc. SPIE
   1913 (1993) 332-343.
.. [2] I. Georgiev, M. Fajardo, "Blue-noise dithered sampling", SIGGRAPH 2016 Talks.
.. [3] E. Heitz, L. Belcour, "Distributing Monte Carlo errors as a blue noise in screen
   space by permuting pixel seeds between frames", CGF 38(4) (2019).
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from pathlib import Path

import numpy as np

from ._hash import hash3, mix32
from .base import Rate, SamplerError, SamplerFacts, check_int

DITHER_VALUES = ("none", "blue_noise")
#: dimension pairs with their own masks (two masks each, x and y)
N_MASK_PAIRS = 4
DEFAULT_SIZE = 64
MAX_SIZE = 256
SIGMA = 1.5
_GEN_VERSION = 1
_GEN_SEED = 0x564E4331  # "VNC1"
_TILE_SALT = 0x2F6B1D35
_SHIFT_SALT = 0x61C88647


def _gauss_kernel(size: int, sigma: float) -> np.ndarray:
    d = np.minimum(np.arange(size), size - np.arange(size)).astype(np.float64)
    g = np.exp(-(d**2) / (2 * sigma**2))
    return np.outer(g, g)  # toroidal, centred at (0, 0)


def void_and_cluster(
    size: int, rng: np.random.Generator, sigma: float = SIGMA, initial_density: float = 0.1
) -> np.ndarray:
    """A ``size x size`` int array of ranks ``0 .. size^2 - 1`` (Ulichney 1993)."""
    n = size * size
    kernel = _gauss_kernel(size, sigma)
    kf = np.fft.rfft2(kernel)

    def energy(b):
        return np.fft.irfft2(np.fft.rfft2(b) * kf, s=b.shape)

    def add(e, flat, sign):
        y, x = divmod(int(flat), size)
        e += sign * np.roll(np.roll(kernel, y, 0), x, 1)

    ones = max(1, int(initial_density * n))
    b = np.zeros((size, size))
    b.flat[rng.choice(n, ones, replace=False)] = 1.0
    e = energy(b)
    # prototype: move the tightest cluster's point to the largest void until it stays
    for _ in range(10 * n):
        tight = int(np.argmax(np.where(b > 0, e, -np.inf)))
        b.flat[tight] = 0.0
        add(e, tight, -1)
        void = int(np.argmin(np.where(b > 0, np.inf, e)))
        b.flat[void] = 1.0
        add(e, void, +1)
        if void == tight:
            break
    proto_b, proto_e = b.copy(), e.copy()
    rank = np.zeros(n, np.int64)
    # phase 1: remove tightest clusters, ranks ones-1 .. 0
    for r in range(ones - 1, -1, -1):
        tight = int(np.argmax(np.where(b > 0, e, -np.inf)))
        b.flat[tight] = 0.0
        add(e, tight, -1)
        rank[tight] = r
    b, e = proto_b, proto_e
    # phase 2: fill the largest voids up to half
    r = ones
    while r < n // 2:
        void = int(np.argmin(np.where(b > 0, np.inf, e)))
        b.flat[void] = 1.0
        add(e, void, +1)
        rank[void] = r
        r += 1
    # phase 3: the zeros are now the minority: fill their tightest clusters
    e0 = energy(1.0 - b)
    while r < n:
        tight = int(np.argmax(np.where(b > 0, -np.inf, e0)))
        b.flat[tight] = 1.0
        add(e0, tight, -1)
        rank[tight] = r
        r += 1
    return rank.reshape(size, size)


def _cache_dir() -> Path:
    return Path(os.environ.get("SAMPLERBENCH_CACHE") or "cache") / "samplers"


def mask_key(size: int, count: int) -> str:
    text = f"void-and-cluster v{_GEN_VERSION} size={size} count={count} sigma={SIGMA} seed={_GEN_SEED} numpy={np.__version__}"
    return f"bluenoise-v{_GEN_VERSION}-{hashlib.sha256(text.encode()).hexdigest()[:16]}"


_MASKS: dict = {}


def masks(size: int = DEFAULT_SIZE, count: int = 2 * N_MASK_PAIRS) -> np.ndarray:
    """``count`` void-and-cluster masks of ``size x size`` ranks, flat uint32 (mask-major,
    row-major); generated once, then read from memory or the disk cache."""
    key = mask_key(size, count)
    hit = _MASKS.get(key)
    if hit is not None:
        return hit
    path = _cache_dir() / f"{key}.npy"
    arr = None
    if path.is_file():
        try:
            arr = np.load(path, allow_pickle=False)
            if arr.dtype != np.uint32 or arr.shape != (count * size * size,):
                arr = None
        except (OSError, ValueError):
            arr = None
    if arr is None:
        arr = np.concatenate(
            [void_and_cluster(size, np.random.default_rng([_GEN_SEED, size, k])).ravel() for k in range(count)]
        ).astype(np.uint32)
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
            with os.fdopen(fd, "wb") as f:
                np.save(f, arr)
            os.replace(tmp, path)
        except OSError:
            pass
    _MASKS[key] = arr
    return arr


def low_frequency_share(values: np.ndarray, cutoff: float = 0.25) -> float:
    """Share of the power of ``values - mean`` (a 2-D array) at radial frequencies below
    ``cutoff`` cycles per pixel (Nyquist = 0.5).  White noise: the share of frequency
    bins below the cut-off (:func:`white_low_frequency_share`)."""
    v = np.asarray(values, np.float64)
    v = v - v.mean()
    p = np.abs(np.fft.fft2(v)) ** 2
    fy = np.fft.fftfreq(v.shape[0])[:, None]
    fx = np.fft.fftfreq(v.shape[1])[None, :]
    r = np.hypot(fy, fx)
    p[0, 0] = 0.0
    total = p.sum()
    return float(p[r < cutoff].sum() / total) if total > 0 else float("nan")


def white_low_frequency_share(shape, cutoff: float = 0.25) -> float:
    """Expected :func:`low_frequency_share` of white noise: the share of non-DC frequency
    bins below the cut-off (every bin has the same expected power)."""
    fy = np.fft.fftfreq(shape[0])[:, None]
    fx = np.fft.fftfreq(shape[1])[None, :]
    r = np.hypot(fy, fx)
    return float(((r < cutoff).sum() - 1) / (r.size - 1))


def _dither_rates(base_rates) -> dict:
    why = (
        "Cranley-Patterson rotation of one shared point set by a blue-noise mask (Georgiev & Fajardo "
        "2016): a randomly shifted low-discrepancy set, variance O(N^-2 log^2 N) for bounded variation "
        "(L'Ecuyer & Lemieux 2002); the shift breaks Owen's N^-3"
    )
    dims = base_rates.get("smooth").dims if base_rates.get("smooth") is not None else None
    return {
        "smooth": Rate(-2.0, -2.0, why, dims=dims),
        "discontinuous": Rate(-1.5, -1.0, why + "; N^-1.5 on a smooth edge at best (Mitchell 1996)", dims=dims),
        "rendering": Rate(-2.0, -1.0, why + ", MC rate in high dimension"),
    }


class DitherMixin:
    """Adds ``dither`` (``none`` | ``blue_noise``), ``dither_size`` and the image ``width`` /
    ``height`` to a sampler (module docstring).  Put it first among the bases."""

    dither_params = ("dither", "dither_size", "width", "height")

    @classmethod
    def _dither_of(cls, params) -> str:
        d = params.get("dither", "none")
        if d not in DITHER_VALUES:
            raise SamplerError(
                f"sampler {cls.name!r}: unknown dither {d!r}", key="dither", allowed=", ".join(DITHER_VALUES)
            )
        return d

    @classmethod
    def facts_for(cls, params):
        base = super().facts_for(params)
        if cls._dither_of(params) == "none":
            return base
        return SamplerFacts(nested=base.nested, randomized=True, mse_rates=_dither_rates(base.mse_rates))

    @classmethod
    def image_size_keys(cls, params) -> tuple:
        # never raises: a bad dither value is reported when the sampler is created
        return ("width", "height") if (params or {}).get("dither", "none") == "blue_noise" else ()

    def __init__(self, seed=0, spp=None, **params):
        own = {k: params.pop(k) for k in self.dither_params if k in params}
        self.dither = self._dither_of(own)
        super().__init__(seed=seed, spp=spp, **params)
        if self.dither == "none":
            extra = sorted(k for k in own if k != "dither")
            if extra:
                raise SamplerError(
                    f"sampler {self.name!r}: {extra[0]} needs dither: blue_noise",
                    key=extra[0],
                    allowed="dither: blue_noise",
                )
            return
        size = check_int(
            own.get("dither_size", DEFAULT_SIZE), f"sampler {self.name!r}: dither_size", 4, MAX_SIZE, key="dither_size"
        )
        if size & (size - 1):
            raise SamplerError(
                f"sampler {self.name!r}: dither_size must be a power of two, got {size}",
                key="dither_size",
                allowed=f"4, 8, 16, ..., {MAX_SIZE}",
            )
        width = check_int(own.get("width"), f"sampler {self.name!r}: width", 1, allow_none=True, key="width")
        if width is None:
            raise SamplerError(
                f"sampler {self.name!r} with dither: blue_noise needs the image width",
                key="width",
                allowed="width=<pixels>, height=<pixels>",
            )
        height = check_int(own.get("height", width), f"sampler {self.name!r}: height", 1, key="height")
        self.dither_size, self.width, self.height = size, width, height
        self.params.update(dither=self.dither, dither_size=size, width=width, height=height)
        self.mse_rates = self.facts_for(self.params).mse_rates
        self.randomized = True
        self.stratification = None  # a shifted net is not a net
        self._masks = masks(size)
        self._log2 = size.bit_length() - 1

    def _offset(self, xp, pixel, dim):
        seed = xp.opaque(self.seed)
        d = xp.asuint(dim)
        S, lg = self.dither_size, self._log2
        x = pixel - xp.div(pixel, self.width) * self.width
        y = xp.div(pixel, self.width)
        pair = d >> 1
        m = d & (2 * N_MASK_PAIRS - 1)  # the pair's x or y mask
        t = hash3(seed ^ _TILE_SALT, pair >> 2, d & 1)  # tiling origin per seed (and per reuse)
        mx = (x + (t & (S - 1))) & (S - 1)
        my = (y + ((t >> 16) & (S - 1))) & (S - 1)
        rank = xp.gather(self._masks, (m << (2 * lg)) + (my << lg) + mx)
        shift = mix32(hash3(seed ^ _SHIFT_SALT, d, 0))  # uniform, the same in every pixel
        return (rank << (32 - 2 * lg)) + shift

    def _draw(self, xp, pixel, index, dim):
        if self.dither == "none":
            return self._sample(xp, pixel, index, dim)
        v = self._sample(xp, pixel ^ pixel, index, dim)  # pixel 0's values in every pixel
        return xp.to_float(_to_u32(xp, v) + self._offset(xp, pixel, dim))

    def _draw_dims(self, xp, pixel, index, dims):
        if self.dither == "none":
            return self._sample_dims(xp, pixel, index, dims)
        vals = self._sample_dims(xp, pixel ^ pixel, index, dims)
        return [xp.to_float(_to_u32(xp, v) + self._offset(xp, pixel, d)) for v, d in zip(vals, dims)]


def _to_u32(xp, v):
    """The uint32 whose top 24 bits a float32 value of ``xp.to_float`` holds (exact)."""
    if xp.name == "numpy":
        return (v * np.float32(16777216.0)).astype(np.uint32) << 8
    return xp.UInt32(v * 16777216.0) << 8
