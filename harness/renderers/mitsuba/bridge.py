"""The bridge plugin: a shared :mod:`samplers` sampler inside Mitsuba's kernels.

:func:`bridge_class` defines, once per variant, an ``mi.Sampler`` subclass registered
as ``samplerbench`` that evaluates a shared sampler on Dr.Jit arrays (lane layout,
per-lane state, dimension pairs, specialised dimensions: see its docstring).  Which
renders get specialised dimensions is the renderer's policy
(:func:`harness.renderers.mitsuba.renderer.bounce_blocks`).
"""

from __future__ import annotations

import json

from harness import RendererError

#: Name under which the bridge plugin is registered with ``mi.register_sampler``.
BRIDGE_PLUGIN = "samplerbench"

_BRIDGE_CLASSES: dict[str, type] = {}


def bridge_class(mi):
    """The bridge ``mi.Sampler`` subclass for the current variant (registered once).

    The plugin (``{'type': 'samplerbench', ...}``) takes the properties

    ``shared`` (str)
        shared sampler name (:func:`samplers.names`);
    ``params`` (str)
        JSON object of the shared sampler's parameters (default ``{}``);
    ``seed`` (int)
        seed of the shared sampler (Mitsuba's own ``seed`` argument is ignored: the
        shared sampler's seed is an opaque Dr.Jit value, so a new seed reuses the
        compiled kernel);
    ``sample_count`` (int)
        samples per pixel of this render call;
    ``total_spp`` (int)
        samples per pixel of the whole estimate, given to the shared sampler as
        ``spp`` (stratifying samplers need it); default ``sample_offset +
        sample_count``;
    ``sample_offset`` (int)
        index of this call's first sample (default 0), so that an estimate rendered
        in several calls uses indices ``[0, total_spp)`` exactly once;
    ``pixel_count`` (int)
        film width x height; the lane layout is derived from it (default: one pass,
        i.e. ``sample_count`` lanes per pixel).
    ``bounce_blocks`` (int)
        number of bounce blocks of the path layout whose dimensions get specialised
        code (default 0: none); see "Specialised dimensions" below.
    ``pairs`` (bool)
        draw dimensions two at a time (default true; false: one ``sample`` call per
        dimension, the plain reference the tests compare against).

    Pairs.  Each call draws its dimension ``d`` and ``d + 1`` in one trace scope and
    keeps the second for the next call, which takes it when the counter is still the
    very variable the first call left (no loop boundary or other scope came between:
    Mitsuba's loops replace their state variables).  Traced together, the two share
    their common operations through Dr.Jit's value numbering (the seed's hash prefix;
    with constant dimensions, ``stratified``'s permutation of an even-odd pair), and
    Mitsuba's calls (2, 1, 2, 1 dimensions a bounce) line up with the pairs.

    Lane layout.  Mitsuba's ``SamplingIntegrator::render`` launches
    ``pixels x spp_per_pass`` lanes and gives lane ``l`` the pixel
    ``l // spp_per_pass`` (``y * width + x``), so the bridge sets
    ``pixel = l // spp_per_pass`` and ``index = sample_offset + l % spp_per_pass``,
    and :meth:`advance` (called between Mitsuba's own passes) adds
    ``spp_per_pass`` to the index.

    State.  The dimension counter, pixel and sample ids are per-lane Dr.Jit
    ``UInt32`` arrays stored on the object.  Mitsuba's symbolic loops traverse them
    as loop state, so each bounce reads the current counter; a Python ``int``
    counter would be traced once and give every bounce the same numbers.

    Specialised dimensions.  A shared sampler traced with a per-lane dimension must
    handle any dimension at run time (``halton``: gathered bases and magic divisors, a
    digit loop of per-lane length); with a Python ``int`` dimension it traces constant
    arithmetic instead (``halton``: 126 instead of 238 traced operations a call, 45
    instead of 165 CPU ns per lane for a bounce's 6 calls on the development machine).
    The counter is the same in every lane of a call, so the bridge traces, per call, a
    chain of symbolic conditionals ``if dim == g: sample(..., g)`` over the dimensions
    ``g`` this call can have, with the per-lane code as the final fallback.  A
    conditional whose condition holds in no lane of a SIMD packet is skipped (measured:
    ~1 ns per lane for a skipped 250 ns body), so a call costs the specialised code plus
    a few comparisons.  The candidates come from the path layout
    (:mod:`harness.renderers.embree.layout`): after the two pixel dimensions, call
    number ``c`` of a trace is at offset ``(c - BOUNCE_BASE) % BOUNCE_STRIDE`` of some
    bounce block ``k < bounce_blocks``.  The values never depend on that guess: each
    branch is taken only where the run-time ``dim`` equals its constant, so a wrong
    guess only costs speed.  A literal counter (outside loops, e.g. the pixel
    dimensions) is passed to the sampler as its constant directly.
    """
    key = mi.variant()
    if key in _BRIDGE_CLASSES:
        return _BRIDGE_CLASSES[key]
    import drjit as dr

    import samplers
    from harness.renderers.embree import layout as _layout

    # This variant's types, captured now: ``mi.Float`` etc. follow the global
    # variant, which another renderer instance may switch later.
    UInt32, Float, Point2f = mi.UInt32, mi.Float, mi.Point2f

    class SharedSamplerBridge(mi.Sampler):
        """A shared :mod:`samplers` sampler evaluated on Dr.Jit arrays (see :func:`bridge_class`)."""

        def __init__(self, props):
            super().__init__(props)
            self._config = {
                "shared": props.get("shared", "random"),
                "params": props.get("params", "{}"),
                "seed": int(props.get("seed", 0)),
                "sample_offset": int(props.get("sample_offset", 0)),
                "pixel_count": int(props.get("pixel_count", 0)),
                "total_spp": int(props.get("total_spp", 0)),
                "bounce_blocks": int(props.get("bounce_blocks", 0)),
                "pairs": bool(props.get("pairs", True)),
            }
            try:
                self._params = json.loads(self._config["params"])
            except json.JSONDecodeError as e:
                raise RendererError(f"bridge sampler: params is not JSON ({e})", key="params") from None
            self._built_for = None
            self._build()
            self.dim = UInt32(0)
            self.pixel = UInt32(0)
            self.index = UInt32(0)
            self.spw = 1
            self._calls = 0  # next_1d calls traced since seed()/advance(): the layout guess
            self._ahead = None  # (dim variable, value there) drawn with the previous call

        def _total_spp(self) -> int:
            return self._config["total_spp"] or (self._config["sample_offset"] + self.sample_count())

        def _build(self):
            spp = self._total_spp()
            if self._built_for != spp:
                self.shared = samplers.create(
                    self._config["shared"], seed=self._config["seed"], spp=spp, **self._params
                )
                self._built_for = spp

        def seed(self, seed, wavefront_size=0xFFFFFFFF):
            # Mitsuba's seed is ignored on purpose (see the plugin docs).
            self._build()
            npix = self._config["pixel_count"]
            spw = wavefront_size // npix if npix and wavefront_size >= npix else self.sample_count()
            spw = max(int(spw), 1)
            self.spw = spw
            lane = dr.arange(UInt32, wavefront_size)
            spw_o = dr.opaque(UInt32, spw)
            self.pixel = lane // spw_o
            self.index = lane - self.pixel * spw_o + dr.opaque(UInt32, self._config["sample_offset"])
            self.dim = dr.zeros(UInt32, wavefront_size)
            self._calls = 0
            self._ahead = None

        def _candidates(self) -> list[int]:
            """Constant dimensions this call may have (see "Specialised dimensions")."""
            blocks = self._config["bounce_blocks"]
            c = self._calls
            if blocks <= 0 or c < _layout.BOUNCE_BASE:
                return []
            # every dimension >= BOUNCE_BASE congruent to c modulo the block size: the
            # offset is the same whatever the first block's base (lens dimensions) and
            # however often Dr.Jit traces a loop body
            r = _layout.BOUNCE_BASE + (c - _layout.BOUNCE_BASE) % _layout.BOUNCE_STRIDE
            return [r + _layout.BOUNCE_STRIDE * k for k in range(blocks + 1)]

        def _pair(self, pixel, index, d, candidates):
            """Values at dimensions ``d`` and ``d + 1`` (per-lane ``d``), specialised."""
            if not candidates:
                return (Float(self.shared.sample(pixel, index, d)), Float(self.shared.sample(pixel, index, d + 1)))
            g, rest = candidates[0], candidates[1:]
            return dr.if_stmt(
                args=(pixel, index, d),
                cond=d == g,
                true_fn=lambda p, i, _d: self._constant_pair(p, i, g),
                false_fn=lambda p, i, dd: self._pair(p, i, dd, rest),
                label=f"samplerbench_dim_{g}",
            )

        def _constant_pair(self, pixel, index, g):
            # one scope: Dr.Jit's value numbering shares the work the two dimensions have
            # in common (stratified: the pair's permutation when g is even)
            return (Float(self.shared.sample(pixel, index, g)), Float(self.shared.sample(pixel, index, g + 1)))

        def next_1d(self, active=True):
            d = self.dim
            if not self._config["pairs"]:
                self.dim = d + 1
                return Float(self.shared.sample(self.pixel, self.index, d))
            ahead = self._ahead
            self._ahead = None
            if ahead is not None and ahead[0].index == d.index:
                # dimension d was drawn with the previous call's (same variable, so the
                # same value in every lane): no other trace scope came in between
                u = ahead[1]
            else:
                if d.state == dr.VarState.Literal:
                    # the same constant in every lane and execution: constant code
                    u, nxt = self._constant_pair(self.pixel, self.index, int(d[0]))
                else:
                    u, nxt = self._pair(self.pixel, self.index, d, self._candidates())
                self._ahead = (d + 1, nxt)
            self._calls += 1
            self.dim = self._ahead[0] if self._ahead is not None else d + 1
            return u

        def next_2d(self, active=True):
            a = self.next_1d(active)
            b = self.next_1d(active)
            return Point2f(a, b)

        def advance(self):
            # opaque: the pass size must not become a literal of the kernel
            self.index = self.index + dr.opaque(UInt32, self.spw)
            self.dim = dr.zeros(UInt32, dr.width(self.index))
            self._calls = 0
            self._ahead = None

        def schedule_state(self):
            dr.schedule(self.dim, self.pixel, self.index)

        def clone(self):
            props = mi.Properties(BRIDGE_PLUGIN)
            for k, v in self._config.items():
                props[k] = v
            props["sample_count"] = self.sample_count()
            other = SharedSamplerBridge(props)
            other.dim = UInt32(self.dim)
            other.pixel = UInt32(self.pixel)
            other.index = UInt32(self.index)
            other.spw = self.spw
            other._calls = self._calls
            return other

        def to_string(self):
            return f"SharedSamplerBridge[{self.shared!r}]"

    mi.register_sampler(BRIDGE_PLUGIN, lambda props: SharedSamplerBridge(props))
    _BRIDGE_CLASSES[key] = SharedSamplerBridge
    return SharedSamplerBridge
