"""Sampler base class, the facts each sampler declares, validation and the registry."""

from __future__ import annotations

import abc
import dataclasses
import functools
import math
import numbers
from collections.abc import Callable, Mapping

import numpy as np

from .xp import NUMPY, namespace_of


class SamplerError(ValueError):
    """A user error in sampler selection (unknown name, randomization, parameter).

    The CLI treats it like :class:`harness.UserError`: one line, exit code 2.  Callers
    locate the mistake from the fields, never from the text.

    Parameters
    ----------
    message : str
        What is wrong (one line).
    key : str, optional
        The parameter at fault (``"randomization"``, ``"spp"``, ``"seed"``, ``"width"``,
        ...), or ``"name"`` for the sampler's name.  ``None`` when no single one is.
    allowed : str, optional
        What would have been accepted.
    """

    def __init__(self, message: str, *, key: str | None = None, allowed: str | None = None):
        self.message = message
        self.key = key
        self.allowed = allowed
        text = f"{message} (allowed: {allowed})" if allowed else message
        super().__init__(" ".join(text.split()))


#: Integrand classes a sampler's expected MSE rates are given for.
#:
#: ``smooth``: smooth (bounded mixed derivatives) integrands of the dimensions a sampler
#: stratifies, e.g. ``exp(x + y)`` over the unit square.  ``discontinuous``: the same with a
#: step across a curve that is not axis-aligned (a visibility edge inside a pixel).
#: ``rendering``: a rendered pixel estimate (edges in the pixel dims, then many path dims
#: of bounded but discontinuous integrands), over the spp range a benchmark uses.
INTEGRAND_CLASSES = ("smooth", "discontinuous", "rendering")


@dataclasses.dataclass(frozen=True)
class Rate:
    """Expected exponent range of ``MSE ~ N^s`` for one integrand class.

    Attributes
    ----------
    steepest, slowest : float
        The most negative and the least negative exponent the theory allows (equal when
        the rate is exact).  RMSE exponents are half of these.
    citation : str
        Where the range comes from.
    dims : int or None
        The range holds for integrands of at most this many dimensions (``None``: any).
        A sampler that stratifies groups of ``dims`` dimensions and matches the groups at
        random (``stratified``, ``pmj02`` and ``zsobol`` work in dimension pairs) makes
        the ANOVA terms that span two groups converge at the Monte Carlo rate, so above
        ``dims`` its MSE slope tends to -1 (Owen 2013, sec. 10.4; Christensen et al. 2018).
    """

    steepest: float
    slowest: float
    citation: str
    dims: int | None = None

    def __post_init__(self):
        if not (math.isfinite(self.steepest) and math.isfinite(self.slowest) and self.steepest <= self.slowest <= 0):
            raise ValueError(f"Rate needs steepest <= slowest <= 0, got {self.steepest}, {self.slowest}")
        if self.dims is not None and (isinstance(self.dims, bool) or not isinstance(self.dims, int) or self.dims < 1):
            raise ValueError(f"Rate.dims must be a positive integer or None, got {self.dims!r}")


@dataclasses.dataclass(frozen=True)
class SamplerFacts:
    """What a sampler declares about itself (see :class:`Sampler`)."""

    nested: bool
    randomized: bool
    mse_rates: Mapping[str, Rate]

    def mse_rate(self, integrand: str = "rendering") -> Rate | None:
        """The expected MSE exponent range for ``integrand`` (``None``: no theory given)."""
        if integrand not in INTEGRAND_CLASSES:
            raise ValueError(f"unknown integrand class {integrand!r} (allowed: {', '.join(INTEGRAND_CLASSES)})")
        return self.mse_rates.get(integrand)


def check_int(
    value, what: str, minimum: int = 0, maximum: int | None = None, *, allow_none: bool = False, key: str | None = None
):
    """``int(value)`` if it is an integer (not a bool) in ``[minimum, maximum]``, else
    :class:`SamplerError` naming ``what`` (and ``key``, default ``what``)."""
    if value is None and allow_none:
        return None
    bad = isinstance(value, bool) or not isinstance(value, numbers.Integral)
    if not bad and value < minimum:
        bad = True
    if bad:
        kind = {0: "a non-negative integer", 1: "a positive integer"}.get(minimum, f"an integer >= {minimum}")
        raise SamplerError(f"{what} must be {kind}, got {value!r}", key=key or what)
    if maximum is not None and value > maximum:
        top = maximum + 1
        bound = f"2**{top.bit_length() - 1}" if top & (top - 1) == 0 and top > 256 else str(top)
        raise SamplerError(f"{what} must be < {bound}, got {value}", key=key or what)
    return int(value)


_CHUNK = 1 << 15

_REGISTRY: dict[str, type[Sampler]] = {}


def register(name: str) -> Callable[[type], type]:
    """Class decorator registering a sampler under ``name`` (checked by :func:`validate_class`)."""

    def deco(cls):
        cls.name = name
        validate_class(cls)
        _REGISTRY[name] = cls
        return cls

    return deco


def validate_class(cls) -> type[Sampler]:
    """``cls`` if it is a concrete :class:`Sampler` subclass that declares its facts.

    Raises
    ------
    SamplerError
        Naming what is missing: not a ``Sampler`` subclass, ``_sample`` not implemented,
        ``nested``/``randomized`` not declared as bools, ``mse_rates`` not a mapping of
        :data:`INTEGRAND_CLASSES` to :class:`Rate`.
    """
    what = getattr(cls, "__qualname__", repr(cls))
    if not (isinstance(cls, type) and issubclass(cls, Sampler)):
        raise SamplerError(
            f"{what} is not a samplers.Sampler subclass", key="name", allowed="a subclass of samplers.Sampler"
        )
    if getattr(cls, "__abstractmethods__", None):
        missing = ", ".join(sorted(cls.__abstractmethods__))
        raise SamplerError(f"sampler class {what} does not implement {missing}", key="name")
    for attr in ("nested", "randomized"):
        if not isinstance(getattr(cls, attr, None), bool):
            raise SamplerError(
                f"sampler class {what} must declare {attr} = True or False (got {getattr(cls, attr, None)!r})",
                key="name",
            )
    rates = getattr(cls, "mse_rates", None)
    if not isinstance(rates, Mapping) or any(
        k not in INTEGRAND_CLASSES or not isinstance(v, Rate) for k, v in rates.items()
    ):
        raise SamplerError(
            f"sampler class {what}: mse_rates must map integrand classes to samplers.Rate",
            key="name",
            allowed=", ".join(INTEGRAND_CLASSES),
        )
    return cls


def builtin_names() -> list[str]:
    """Sorted names of the samplers registered in this process (the built-ins and any
    class registered with :func:`register`)."""
    return sorted(_REGISTRY)


def _check_dim(value) -> int:
    """A scalar dimension: a non-negative integer below 2**32."""
    return check_int(value, "dim", 0, 2**32 - 1)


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


@functools.cache
def _fill_applies(cls) -> bool:
    """Whether ``cls`` draws as the class that defines its ``_fill_dims`` (no override of
    ``_sample``, ``_sample_dims`` or ``_draw_dims`` below it, e.g. a plugin that alters
    the values of a built-in sampler)."""
    owner = next(c for c in cls.__mro__ if "_fill_dims" in c.__dict__)
    return all(getattr(cls, m) is getattr(owner, m) for m in ("_sample", "_sample_dims", "_draw_dims"))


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


class Sampler(abc.ABC):
    """A pure, counter-based sampler.

    The value for ``(seed, pixel, index, dim)`` never depends on call order or
    history.  Subclasses implement :meth:`_sample` once over uint32 arrays of any
    supported namespace (numpy or Dr.Jit) via the shim in :mod:`samplers.xp`.

    Attributes
    ----------
    name : str
        Registry name.
    needs_spp : bool
        True if ``spp`` is required.
    max_dims : int or None
        Number of dimensions covered by the sampler's own table/construction; ``None``
        if unbounded.  What happens past it is documented per sampler.
    pads : bool
        True (every built-in) if dimensions past ``max_dims`` are defined (independent
        uniform padding, as pbrt-v4 pads); False if the sampler cannot produce them, so
        a renderer that needs more dimensions refuses it at config load (the ``analytic``
        renderer does, for an integrand of more than ``max_dims`` dimensions).
    param_names : tuple of str
        Keyword parameters the constructor accepts besides ``seed`` and ``spp``.
    needs_data : bool
        True if a parameter naming data (``points``' ``file``) is required, so the sampler
        has no default configuration (``samplers.names(with_data=False)`` omits it).
    nested : bool
        The first ``n`` samples of a pixel at ``spp = N`` are, bit for bit, the samples at
        ``spp = n`` (for every ``n <= N``): a progressive sweep can render the top level
        once and read the lower levels off its prefixes.  Declared by every sampler and
        verified by the contract tests.
    randomized : bool
        Renders change with the seed (an unbiased estimator whose error seeds average);
        ``False`` for deterministic point sets, whose error at each N is a bias.
    mse_rates : mapping of str to Rate
        Expected ``MSE ~ N^s`` exponent ranges by :data:`INTEGRAND_CLASSES`, with
        citations; a class left out has no theory.
    stratification : {None, "jittered", "net", "net01"}
        What the contract checks about a pixel's samples: ``"jittered"``, each dimension
        pair of ``k^2`` samples has one point per cell of the ``k x k`` grid; ``"net"``,
        each pair of ``2^m`` samples is a (0, m, 2)-net; ``"net01"``, dims 0-1 only.

    Samplers whose facts depend on a parameter override :meth:`facts_for`; the instance
    attributes are then set from it in ``__init__`` (see ``halton``).
    """

    name = "base"
    needs_spp = False
    max_dims: int | None = None
    pads = True
    param_names: tuple[str, ...] = ()
    nested: bool | None = None
    randomized: bool | None = None
    mse_rates: Mapping[str, Rate] = {}
    stratification: str | None = None
    needs_data = False

    def __init__(self, seed: int = 0, spp: int | None = None, **params):
        seed = check_int(seed, f"sampler {self.name!r}: seed", 0, 2**32 - 1, key="seed")
        spp = check_int(spp, f"sampler {self.name!r}: spp", 1, 2**32 - 1, allow_none=True, key="spp")
        if self.needs_spp and spp is None:
            raise SamplerError(f"sampler {self.name!r} needs spp (the number of samples per pixel)", key="spp")
        unknown = set(params) - set(self.param_names)
        if unknown:
            bad = sorted(unknown)[0]
            raise SamplerError(
                f"sampler {self.name!r} has no parameter {bad!r}",
                key=bad,
                allowed=", ".join(self.param_names) or "none",
            )
        self.seed = seed
        self.spp = spp
        self.params = dict(params)

    @classmethod
    def facts_for(cls, params: Mapping) -> SamplerFacts:
        """The facts of this sampler with ``params`` (the class attributes by default)."""
        return SamplerFacts(nested=bool(cls.nested), randomized=bool(cls.randomized), mse_rates=dict(cls.mse_rates))

    @classmethod
    def provenance_for(cls, params: Mapping) -> dict:
        """Data besides the code that values depend on (e.g. a points file's sha256); ``{}``."""
        return {}

    @property
    def facts(self) -> SamplerFacts:
        """This instance's :class:`SamplerFacts`."""
        return SamplerFacts(nested=bool(self.nested), randomized=bool(self.randomized), mse_rates=dict(self.mse_rates))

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

        Examples
        --------
        Unrandomized Halton is the radical inverse of the index: base 2 in dimension 0,
        base 3 in dimension 1 (Halton 1960):

        >>> import numpy as np, samplers
        >>> s = samplers.create("halton", spp=4, randomization="none")
        >>> pixel, index = np.zeros(4, np.uint32), np.arange(4, dtype=np.uint32)
        >>> s.sample(pixel, index, 0).tolist()
        [0.0, 0.5, 0.25, 0.75]
        >>> bool(np.allclose(s.sample(pixel, index, 1), [0, 1 / 3, 2 / 3, 1 / 9]))
        True

        Values depend on (seed, pixel, index, dim) only, never on the batch:

        >>> r = samplers.create("random", seed=7)
        >>> whole = r.sample(np.zeros(8, np.uint32), np.arange(8, dtype=np.uint32), 3)
        >>> bool((r.sample(np.zeros(3, np.uint32), np.arange(5, 8, dtype=np.uint32), 3) == whole[5:]).all())
        True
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
                out[sl] = self._draw(xp, _uniform_or_lanes(pixel[sl]), index[sl], d)
            return out.reshape(shape)
        return self._draw(xp, xp.asuint(pixel), xp.asuint(index), dim)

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

        Examples
        --------
        >>> import numpy as np, samplers
        >>> s = samplers.create("sobol", seed=3, spp=16)
        >>> pixel, index = np.zeros(16, np.uint32), np.arange(16, dtype=np.uint32)
        >>> uv = s.sample_dims(pixel, index, [0, 1])
        >>> uv.shape, uv.dtype
        ((16, 2), dtype('float32'))
        >>> bool((uv[:, 1] == s.sample(pixel, index, 1)).all())
        True
        """
        dims = [_check_dim(d) for d in dims]
        xp = namespace_of(pixel)
        if xp is not NUMPY:
            return self._draw_dims(xp, xp.asuint(pixel), xp.asuint(index), dims)
        pixel = _as_uint_array(pixel, "pixel")
        index = _as_uint_array(index, "index")
        if pixel.shape != index.shape:
            pixel, index = np.broadcast_arrays(pixel, index)
        shape = pixel.shape
        pixel, index = pixel.reshape(-1), index.reshape(-1)
        out = np.empty((pixel.size, len(dims)), dtype=np.float32)
        fill = self._fill_dims is not None and _fill_applies(type(self))
        for a in range(0, pixel.size, _CHUNK):
            sl = slice(a, a + _CHUNK)
            if fill:
                # a compiled numpy path writes the block itself (no per-dimension arrays)
                self._fill_dims(_uniform_or_lanes(pixel[sl]), index[sl], dims, out[sl])
                continue
            for j, v in enumerate(self._draw_dims(xp, _uniform_or_lanes(pixel[sl]), index[sl], dims)):
                out[sl, j] = v
        return out.reshape(shape + (len(dims),))

    #: ``_fill_dims(pixel, index, dims, out)``: a sampler's compiled numpy path writing the
    #: values of ``dims`` into the (lanes, len(dims)) float32 block ``out``, bit-identical
    #: to :meth:`_sample_dims` (None: the values come from :meth:`_draw_dims`).  A subclass
    #: that overrides ``_sample``, ``_sample_dims`` or ``_draw_dims`` below the class that
    #: defines it is drawn through its own methods (:func:`_fill_applies`).
    _fill_dims = None

    def _sample_dims(self, xp, pixel, index, dims):
        return [self._sample(xp, pixel, index, d) for d in dims]

    # the public methods call these; a mixin that transforms every value (dithering,
    # samplers.bluenoise.DitherMixin) overrides them, the samplers themselves implement
    # _sample / _sample_dims
    def _draw(self, xp, pixel, index, dim):
        return self._sample(xp, pixel, index, dim)

    def _draw_dims(self, xp, pixel, index, dims):
        return self._sample_dims(xp, pixel, index, dims)

    @classmethod
    def image_size_keys(cls, params) -> tuple:
        """The parameters among ``width``/``height`` the renderers inject for ``params``
        (:func:`samplers.with_image_size`): those the class takes, by default."""
        return tuple(k for k in ("width", "height") if k in cls.param_names)

    @abc.abstractmethod
    def _sample(self, xp, pixel, index, dim):
        """Values for uint32 ``pixel``, ``index`` (same shape) and ``dim`` (int or array).

        Written once over the shim ``xp`` (:mod:`samplers.xp`): operators on uint32
        arrays plus ``xp.where``, ``xp.gather``, ``xp.to_float``, ...; no Python branching
        on array values, so the same code traces into Dr.Jit kernels.  Returns float32
        values in [0, 1) (``xp.to_float`` of a uint32).
        """

    def describe(self) -> dict:
        """Name and parameters, for image metadata and result rows."""
        return {"name": self.name, "seed": self.seed, "spp": self.spp, **self.params}

    def __repr__(self):
        args = ", ".join(f"{k}={v!r}" for k, v in self.describe().items() if k != "name")
        return f"samplers.create({self.name!r}, {args})"
