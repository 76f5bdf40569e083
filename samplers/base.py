"""Sampler base class, validation and the registry."""
from __future__ import annotations

import numbers
from typing import Callable

import numpy as np

from ._xp import NUMPY, namespace_of


class SamplerError(ValueError):
    """A user error in sampler selection (unknown name, randomization, parameter).

    The CLI treats it like :class:`harness.UserError`: one line, exit code 2.
    """


_CHUNK = 1 << 15

_REGISTRY: dict[str, type["Sampler"]] = {}


def register(name: str) -> Callable[[type], type]:
    """Class decorator registering a sampler under ``name``."""

    def deco(cls):
        cls.name = name
        _REGISTRY[name] = cls
        return cls

    return deco


def names() -> list[str]:
    """Sorted list of registered sampler names."""
    return sorted(_REGISTRY)


def get_class(name: str) -> type["Sampler"]:
    try:
        return _REGISTRY[name]
    except KeyError:
        raise SamplerError(
            f"unknown sampler {name!r} (allowed: {', '.join(names())})") from None


def _check_nonneg_int(value, what: str, allow_none: bool = False):
    if value is None and allow_none:
        return None
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise SamplerError(f"{what} must be a non-negative integer, got {value!r}")
    if value < 0:
        raise SamplerError(f"{what} must be a non-negative integer, got {value!r}")
    return int(value)


def _check_dim(value) -> int:
    """A scalar dimension: a non-negative integer below 2**32."""
    dim = _check_nonneg_int(value, "dim")
    if dim >= 2**32:
        raise ValueError(f"dim must be < 2**32, got {dim}")
    return dim


def _as_uint_array(x, what: str) -> np.ndarray:
    """Validate a numpy index array (non-negative integers < 2**32) and cast to uint32."""
    a = np.asarray(x)
    if a.dtype == np.uint32:
        return a
    if a.dtype.kind not in "ui" or a.dtype == bool:
        raise ValueError(f"{what} must be an array of non-negative integers, got dtype {a.dtype}")
    if a.size and (a.min() < 0 or a.max() >= 2**32):
        raise ValueError(f"{what} must be non-negative integers < 2**32")
    return a.astype(np.uint32)


def _uniform_or_lanes(pixel: np.ndarray) -> np.ndarray:
    """``pixel[:1]`` when every lane has the same pixel, else ``pixel``.

    Per-pixel hashes are then computed once and broadcast (numpy broadcasting against the
    index lanes), e.g. 2^20 samples of one pixel.  Values are per-lane functions of
    (pixel, index, dim), so this cannot change them; the end-point test keeps the check
    free for the usual chunk that spans many pixels.
    """
    if pixel.size > 1 and pixel[0] == pixel[-1] and (pixel == pixel[0]).all():
        return pixel[:1]
    return pixel


def with_image_size(name: str, params: dict | None, width: int, height: int) -> dict:
    """``params`` plus the image ``width``/``height`` for samplers that take them.

    Samplers indexed by global pixel position (``zsobol``) need the film size to make
    sense of the flat pixel id ``y * width + x``; renderers and config validation call
    this so the user does not have to repeat the resolution.  Values the user gave win.
    """
    out = dict(params or {})
    names_ = get_class(name).param_names
    for key, value in (("width", width), ("height", height)):
        if key in names_ and key not in out:
            out[key] = int(value)
    return out


def create(name: str, seed: int = 0, spp: int | None = None, **params) -> "Sampler":
    """Create a sampler by name.

    Parameters
    ----------
    name : str
        One of :func:`names`.
    seed : int
        Non-negative 32-bit seed; different seeds give independent randomizations.
    spp : int, optional
        Samples per pixel the caller will draw (index in ``[0, spp)``).  Required by
        samplers that stratify or shuffle (``needs_spp = True``).
    **params
        Sampler-specific parameters (e.g. ``randomization`` for ``halton``).
    """
    cls = get_class(name)
    return cls(seed=seed, spp=spp, **params)


class Sampler:
    """A pure, counter-based sampler.

    The value for ``(seed, pixel, index, dim)`` never depends on call order or
    history.  Subclasses implement :meth:`_sample` once over uint32 arrays of any
    supported namespace (numpy or Dr.Jit) via the shim in :mod:`samplers._xp`.

    Attributes
    ----------
    name : str
        Registry name.
    needs_spp : bool
        True if ``spp`` is required.
    max_dims : int or None
        Number of dimensions covered by the sampler's own table/construction; ``None``
        if unbounded.  What happens past it is documented per sampler.
    """

    name = "base"
    needs_spp = False
    max_dims: int | None = None
    param_names: tuple[str, ...] = ()

    def __init__(self, seed: int = 0, spp: int | None = None, **params):
        seed = _check_nonneg_int(seed, "seed")
        if seed >= 2**32:
            raise SamplerError(f"seed must be < 2**32, got {seed}")
        spp = _check_nonneg_int(spp, "spp", allow_none=True)
        if spp is not None and spp == 0:
            raise SamplerError("spp must be a positive integer, got 0")
        if spp is not None and spp >= 2**32:
            raise SamplerError(f"spp must be < 2**32, got {spp}")
        if self.needs_spp and spp is None:
            raise SamplerError(f"sampler {self.name!r} needs spp (the number of samples per pixel)")
        unknown = set(params) - set(self.param_names)
        if unknown:
            allowed = ", ".join(self.param_names) or "none"
            raise SamplerError(
                f"sampler {self.name!r} has no parameter {sorted(unknown)[0]!r} (allowed: {allowed})")
        self.seed = seed
        self.spp = spp
        self.params = dict(params)

    # -- public API ---------------------------------------------------------
    def sample(self, pixel, index, dim):
        """Sample value in [0, 1) for each lane.

        Parameters
        ----------
        pixel, index : uint32 arrays, shape (N,)
            Flat pixel id ``y * width + x`` and sample index in ``[0, spp)``.
        dim : int or uint32 array
            Dimension; an array (one per lane) is accepted for the Dr.Jit bridge.

        Returns
        -------
        float32 array (N,) in [0, 1).
        """
        xp = namespace_of(pixel)
        if xp is NUMPY:
            pixel = _as_uint_array(pixel, "pixel")
            index = _as_uint_array(index, "index")
            if isinstance(dim, np.ndarray) and dim.ndim == 0:
                dim = dim.item()
            if isinstance(dim, numbers.Integral) and not isinstance(dim, bool):
                dim = _check_dim(dim)
            elif isinstance(dim, np.ndarray):
                dim = _as_uint_array(dim, "dim")
            else:
                raise ValueError(f"dim must be a non-negative integer, got {dim!r}")
            if pixel.shape != index.shape:
                pixel, index = np.broadcast_arrays(pixel, index)
            if isinstance(dim, np.ndarray) and dim.ndim and dim.shape != pixel.shape:
                raise ValueError(f"dim array shape {dim.shape} does not match pixel shape {pixel.shape}")
            shape = pixel.shape
            pixel, index = pixel.reshape(-1), index.reshape(-1)
            if isinstance(dim, np.ndarray):
                dim = dim.reshape(-1)
            n = pixel.size
            # cache-sized chunks: every op's temporaries stay in L2 (values are per lane,
            # so chunking cannot change them)
            out = np.empty(n, dtype=np.float32)
            for a in range(0, n, _CHUNK):
                sl = slice(a, a + _CHUNK)
                d = dim[sl] if isinstance(dim, np.ndarray) else dim
                out[sl] = self._sample(xp, _uniform_or_lanes(pixel[sl]), index[sl], d)
            return out.reshape(shape)
        return self._sample(xp, xp.asuint(pixel), xp.asuint(index), dim)

    def sample_2d(self, pixel, index, dim):
        """Values for dimensions ``dim`` and ``dim + 1``: array (N, 2) (numpy) or a pair (Dr.Jit)."""
        if namespace_of(pixel) is NUMPY and isinstance(dim, numbers.Integral) and not isinstance(dim, bool):
            return self.sample_dims(pixel, index, (dim, dim + 1))
        a = self.sample(pixel, index, dim)
        b = self.sample(pixel, index, dim + 1)
        if namespace_of(pixel) is NUMPY:
            return np.stack([a, b], axis=-1)
        return a, b

    def sample_dims(self, pixel, index, dims):
        """Values for several integer dimensions at once.

        Equal, bit for bit, to ``[self.sample(pixel, index, d) for d in dims]``; samplers
        may share per-lane work between the dimensions (e.g. ``sobol``'s index shuffle).

        Returns
        -------
        numpy: float32 array (N, len(dims)); Dr.Jit: a list of arrays.
        """
        dims = [_check_dim(d) for d in dims]
        xp = namespace_of(pixel)
        if xp is not NUMPY:
            return self._sample_dims(xp, xp.asuint(pixel), xp.asuint(index), dims)
        pixel = _as_uint_array(pixel, "pixel")
        index = _as_uint_array(index, "index")
        if pixel.shape != index.shape:
            pixel, index = np.broadcast_arrays(pixel, index)
        shape = pixel.shape
        pixel, index = pixel.reshape(-1), index.reshape(-1)
        out = np.empty((pixel.size, len(dims)), dtype=np.float32)
        for a in range(0, pixel.size, _CHUNK):
            sl = slice(a, a + _CHUNK)
            for j, v in enumerate(self._sample_dims(xp, _uniform_or_lanes(pixel[sl]), index[sl], dims)):
                out[sl, j] = v
        return out.reshape(shape + (len(dims),))

    def _sample_dims(self, xp, pixel, index, dims):
        return [self._sample(xp, pixel, index, d) for d in dims]

    def _sample(self, xp, pixel, index, dim):  # pragma: no cover - abstract
        raise NotImplementedError

    def describe(self) -> dict:
        """Name and parameters, for image metadata and result rows."""
        return {"name": self.name, "seed": self.seed, "spp": self.spp, **self.params}

    def __repr__(self):
        args = ", ".join(f"{k}={v!r}" for k, v in self.describe().items() if k != "name")
        return f"samplers.create({self.name!r}, {args})"
