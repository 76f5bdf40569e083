"""Looking samplers up by name: built-ins, entry-point plugins and ``"module:Class"`` references.

:func:`create`, :func:`get_class`, :func:`names`, :func:`facts` and :func:`provenance`
accept all three kinds of name; :mod:`samplers.base` holds the registry the built-ins
(and :func:`samplers.register`) fill, :mod:`samplers.plugins` the loaders.
"""

from __future__ import annotations

from . import plugins
from .base import _REGISTRY, Sampler, SamplerError, SamplerFacts


def names(with_data: bool = True) -> list[str]:
    """Sorted sampler names: :func:`builtin_names` plus installed entry-point plugins
    (group ``samplerbench.samplers``; a plugin cannot shadow a registered name).

    ``with_data=False`` leaves out registered samplers that cannot run without a data
    parameter (``needs_data``, e.g. ``points`` needs its ``file``): the names a loop over
    "every sampler with default parameters" can construct.
    """
    out = set(_REGISTRY) | set(plugins.entry_points())
    if not with_data:
        out = {n for n in out if not getattr(_REGISTRY.get(n), "needs_data", False)}
    return sorted(out)


def get_class(name: str) -> type[Sampler]:
    """The sampler class of ``name``: a registered name, an entry-point plugin, or a
    ``"package.module:Class"`` reference (:class:`SamplerError` with ``key="name"`` if none)."""
    cls = _REGISTRY.get(name) if isinstance(name, str) else None
    if cls is not None:
        return cls
    if plugins.is_reference(name):
        return plugins.load_reference(name)
    if isinstance(name, str):
        cls = plugins.load_entry_point(name)
        if cls is not None:
            return cls
    raise SamplerError(
        f"unknown sampler {name!r}", key="name", allowed=", ".join(names()) + ", or 'package.module:Class'"
    )


def is_known(name: str) -> bool:
    """Whether ``name`` resolves to a sampler (built-in, entry point or loadable reference)."""
    try:
        get_class(name)
        return True
    except SamplerError:
        return False


def is_builtin(name: str) -> bool:
    """Whether ``name`` is a sampler of this package (tested on numpy and Dr.Jit here)."""
    cls = _REGISTRY.get(name) if isinstance(name, str) else None
    return cls is not None and (cls.__module__ == "samplers" or cls.__module__.startswith("samplers."))


def provenance(name: str, params: dict | None = None) -> dict:
    """Where sampler ``name``'s code (and data) comes from, for cache keys and run folders.

    Empty for this package's samplers (the harness fingerprints their sources itself).
    A third-party class gives ``module``, ``class``, ``package``, ``version`` and
    ``source_sha256`` (:func:`samplers.plugins.class_provenance`); a sampler whose values
    depend on data files adds them through :meth:`Sampler.provenance_for` (``points``: the
    file's sha256).
    """
    cls = get_class(name)
    out = plugins.class_provenance(cls)
    out.update(cls.provenance_for(dict(params or {})))
    return out


def facts(name: str, params: dict | None = None) -> SamplerFacts:
    """What sampler ``name`` with ``params`` declares: nested, randomized, MSE rates.

    Needs no ``spp`` or image size (no sampler is constructed); parameters the facts
    depend on (``halton``'s ``randomization``) are validated, their defaults applied.

    Examples
    --------
    Independent sampling converges at the Monte Carlo rate, MSE ~ N^-1, on every
    integrand class; jittered sampling at N^-2 on smooth 2D integrands:

    >>> import samplers
    >>> f = samplers.facts("random")
    >>> f.nested, f.randomized, f.mse_rate("smooth").steepest
    (True, True, -1.0)
    >>> samplers.facts("stratified").mse_rate("smooth").steepest
    -2.0
    >>> samplers.facts("halton", {"randomization": "none"}).randomized
    False
    """
    return get_class(name).facts_for(params or {})


def with_image_size(name: str, params: dict | None, width: int, height: int) -> dict:
    """``params`` plus the image ``width``/``height`` for samplers that take them.

    Samplers indexed by global pixel position (``zsobol``, a ``dither: blue_noise``
    sampler) need the film size to make sense of the flat pixel id ``y * width + x``
    (:meth:`Sampler.image_size_keys`); renderers and config validation call
    this so the user does not have to repeat the resolution.  Values the user gave win.
    """
    out = dict(params or {})
    keys = get_class(name).image_size_keys(out)
    for key, value in (("width", width), ("height", height)):
        if key in keys and key not in out:
            out[key] = int(value)
    return out


def create(name: str, seed: int = 0, spp: int | None = None, **params) -> Sampler:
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

    Examples
    --------
    >>> import samplers
    >>> s = samplers.create("halton", seed=0, spp=4, randomization="none")
    >>> s
    samplers.create('halton', seed=0, spp=4, randomization='none')
    >>> s.describe()["randomization"]
    'none'

    A bad name or parameter is one :class:`SamplerError` naming what is allowed:

    >>> samplers.create("halton", randomization="shuffle")
    Traceback (most recent call last):
    ...
    samplers.base.SamplerError: ...
    """
    cls = get_class(name)
    obj = cls.__new__(cls)
    if cls.__dict__.get("name") != name:
        obj.name = name  # a reference or entry point is known by the name it was given
    if is_builtin(name):
        obj.__init__(seed=seed, spp=spp, **params)
        return obj
    try:
        obj.__init__(seed=seed, spp=spp, **params)
    except SamplerError:
        raise
    except Exception as exc:  # foreign code: its message, one line (the CLI's --debug shows the traceback)
        raise SamplerError(
            f"sampler {name!r} raised {type(exc).__name__} while being constructed: {exc}", key="params"
        ) from exc
    return obj
