"""The Mitsuba renderer and its specialisation policy (which renders the bridge specialises).

See :mod:`harness.renderers.mitsuba` for the overview (samplers, dimensions).
"""

from __future__ import annotations

import hashlib
import json
import time
from pathlib import Path

import numpy as np

from harness import RendererError

from ..level_time import level_seconds
from .bridge import BRIDGE_PLUGIN, bridge_class
from .conversion import integrator_dict, scene_dict, sensor_dict
from .loading import DEFAULT_VARIANT, _quiet_log, load_mitsuba
from .native import (
    NATIVE_PREFIX,
    NATIVE_SAMPLERS,
    _shared_sampler_known,
    is_native,
    native_sampler_names,
    native_spp_ok,
)

#: Lanes (pixels x samples) per kernel launch; more samples are rendered in passes.
#: Mitsuba's path tracer runs as one megakernel, so memory per lane is small (the
#: bridge's three UInt32 state arrays, 12 bytes; measured 140 MB peak RSS for a
#: 4.2M-lane render): 2**24 lanes stay well under 1 GB.
DEFAULT_MAX_LANES = 1 << 24


#: Shared samplers whose constant-dimension code is much smaller than their per-lane
#: code; the bridge specialises their dimensions (bridge_class, "Specialised
#: dimensions").  Measured for a bounce's 6 calls (traced operations, per-lane dimension
#: vs constant; CPU ns per lane on the development machine): halton owen 1426 vs 756,
#: 165 vs 45 ns; sobol 1013 vs 660, 67 vs 69 ns; stratified 2401 vs 2313, 174 vs 146 ns
#: (and its specialised render was slower: a 15k-operation kernel).  Others trace
#: about the same code either way; specialising would only grow their kernels.
SPECIALISED_SAMPLERS = frozenset({"halton", "halton_fixed"})
#: The bridge's ``pairs`` property for renders (False only to compare against in tests).
BRIDGE_PAIRS = True
#: Largest number of bounce blocks specialised (longer paths fall back to per-lane code).
MAX_SPECIALISED_BLOCKS = 16
#: Smallest render (pixels x samples) specialised: the specialised ``halton`` kernel
#: (7.5k instead of 2.8k traced operations for the Cornell box) took ~5 s longer to
#: compile on the loaded development machine and saves ~0.4 us of CPU per lane, so it
#: pays for itself from a few million lanes, or from the second render when Dr.Jit's
#: on-disk kernel cache (``~/.drjit``, shared by processes) already holds it.
SPECIALISE_MIN_LANES = 1 << 20


def bounce_blocks(sampler_name: str, integrator, lanes: int) -> int:
    """Bounce blocks the bridge specialises for ``sampler_name`` (0: none)."""
    if sampler_name not in SPECIALISED_SAMPLERS or lanes < SPECIALISE_MIN_LANES:
        return 0
    depth = int(integrator.max_depth)
    return MAX_SPECIALISED_BLOCKS if depth < 0 else min(depth, MAX_SPECIALISED_BLOCKS)


def _largest_divisor_at_most(n: int, limit: int) -> int:
    limit = max(1, min(n, limit))
    for d in range(limit, 0, -1):
        if n % d == 0:
            return d
    return 1


#: where the Mitsuba renderer's scene comes from (MitsubaRenderer's ``scene_source``)
SCENE_SOURCES = ("converted", "xml")


class MitsubaRenderer:
    """Mitsuba 3 behind the :class:`harness.renderers.Renderer` protocol.

    Parameters
    ----------
    variant : str
        ``llvm_ad_rgb`` (default, CPU), ``cuda_ad_rgb`` (NVIDIA GPU) or
        ``scalar_rgb`` (native samplers only: a Python sampler in a scalar variant
        would be called from C++ once per sample).
    threads : int, optional
        Dr.Jit worker threads (``dr.set_thread_count``); default: all cores.
    max_lanes : int
        Largest ``pixels x samples`` per kernel launch; higher spp renders in
        passes.  Shared samplers: one ``mi.render`` call per chunk of samples, each
        given its sample offset (any spp).  Native samplers: Mitsuba's own
        equal-sized passes (``samples_per_pass``, the largest divisor of spp that
        fits), in which the sampler keeps its bookkeeping.
    scene_source : {"converted", "xml"}
        ``converted`` (default): Mitsuba renders the common scene spec, as the embree
        tracer does.  ``xml``: a scene read from a Mitsuba XML file is rendered from
        that file, parsed by Mitsuba itself (``mitsuba.load_string`` of the document;
        :func:`harness.scenes.mitsuba_xml.original_scene_text`); only the sensor's film
        size, box filter and sampler are the harness's
        (:func:`~harness.scenes.mitsuba_xml.original_sensor_text`).  Compared with the
        embree render of the converted scene, this tests the conversion itself.

    Notes
    -----
    ``Image.nan_count`` counts *pixels* whose value is NaN/Inf (such pixels are set
    to 0): Mitsuba accumulates samples inside its kernels and does not report
    individual invalid samples, so per-sample counts are not available from this
    renderer (``metadata['nan_count_unit'] = 'pixels'``).
    """

    name = "mitsuba"
    #: references use Mitsuba's own PCG32 sampler, independent of the shared samplers
    #: the embree references use (see harness.run.plan.reference_sampler)
    reference_sampler = "mitsuba:independent"

    def __init__(
        self,
        variant: str = DEFAULT_VARIANT,
        threads: int | None = None,
        max_lanes: int = DEFAULT_MAX_LANES,
        scene_source: str = "converted",
    ):
        if scene_source not in SCENE_SOURCES:
            raise RendererError(
                f"unknown scene_source {scene_source!r}", key="options.scene_source", allowed=", ".join(SCENE_SOURCES)
            )
        self.scene_source = scene_source
        self.variant = variant
        self.threads = threads
        self.max_lanes = int(max_lanes)
        self._scene_cache: dict[str, object] = {}
        self._mi = None
        self._version: str | None = None
        self._versions: dict | None = None

    # -- setup --------------------------------------------------------------
    def _mitsuba(self):
        # load_mitsuba's checks (LLVM library, compiled variants, backend) run once per
        # instance; a render called it ~4 times.  Only the variant is re-asserted, as
        # another instance in this process may have switched it.
        mi = self._mi
        if mi is None:
            mi = load_mitsuba(self.variant)
            if self.threads is not None:
                import drjit as dr

                dr.set_thread_count(int(self.threads))
            self._mi = mi
        elif mi.variant() != self.variant:
            mi.set_variant(self.variant)
        return mi

    def version(self) -> str:
        if self._version is None:
            mi = self._mitsuba()
            import drjit as dr

            self._version = f"mitsuba {mi.__version__} drjit {dr.__version__} {self.variant}"
        return self._version

    def versions(self) -> dict:
        if self._versions is None:
            mi = self._mitsuba()
            import os

            import drjit as dr

            v = {"mitsuba": mi.__version__, "drjit": dr.__version__, "variant": self.variant}
            if self.variant.startswith("llvm"):
                from harness.llvm import loaded_llvm

                v["libllvm"] = loaded_llvm() or os.environ.get("DRJIT_LIBLLVM_PATH")
            self._versions = v
        return dict(self._versions)

    def supports_sampler(self, sampler_name: str) -> bool:
        if is_native(sampler_name):
            return sampler_name[len(NATIVE_PREFIX) :] in NATIVE_SAMPLERS
        return _shared_sampler_known(sampler_name) and not self.variant.startswith("scalar")

    def allowed_samplers(self) -> list[str]:
        import samplers

        shared = [] if self.variant.startswith("scalar") else samplers.names()
        return shared + native_sampler_names()

    # -- sampler dicts ---------------------------------------------------------
    def check_sampler(self, sampler_name: str, sampler_params: dict | None = None) -> None:
        """Raise :class:`RendererError` unless this renderer can run the sampler (no Mitsuba import)."""
        params = dict(sampler_params or {})
        if is_native(sampler_name):
            plugin = sampler_name[len(NATIVE_PREFIX) :]
            if plugin not in NATIVE_SAMPLERS:
                raise RendererError(
                    f"unknown native Mitsuba sampler {sampler_name!r}",
                    key="sampler",
                    allowed=", ".join(native_sampler_names()),
                )
            bad = set(params) - set(NATIVE_SAMPLERS[plugin]["params"])
            if bad:
                raise RendererError(
                    f"{sampler_name} has no parameter {sorted(bad)[0]!r}",
                    key="sampler_params",
                    allowed=", ".join(NATIVE_SAMPLERS[plugin]["params"]) or "none",
                )
            return
        if not _shared_sampler_known(sampler_name):
            raise RendererError(
                f"renderer 'mitsuba' has no sampler {sampler_name!r}",
                key="sampler",
                allowed=", ".join(self.allowed_samplers()),
            )
        if self.variant.startswith("scalar"):
            raise RendererError(
                f"shared sampler {sampler_name!r} needs a JIT variant: in {self.variant!r} Mitsuba "
                "would call the Python sampler once per sample",
                key="variant",
                allowed="llvm_ad_rgb, cuda_ad_rgb (or a mitsuba:<native> sampler)",
            )

    @staticmethod
    def effective_params(sampler_name: str, params: dict, camera) -> dict:
        """``params`` plus the image ``width``/``height`` for shared samplers that take
        them (e.g. ``zsobol``) when not given: the pixel id ``y * width + x`` is only
        meaningful with the film's own width."""
        if is_native(sampler_name):
            return dict(params)
        import samplers

        try:
            return samplers.with_image_size(sampler_name, params, camera.width, camera.height)
        except samplers.SamplerError:
            return dict(params)

    def sampler_dict(
        self,
        sampler_name: str,
        sampler_params: dict | None,
        spp: int,
        seed: int,
        pixel_count: int,
        sample_offset: int = 0,
        total_spp: int | None = None,
        bounce_blocks: int = 0,
    ) -> dict:
        """The Mitsuba sampler dict for a shared or native sampler name."""
        self.check_sampler(sampler_name, sampler_params)
        params = dict(sampler_params or {})
        if is_native(sampler_name):
            return {"type": sampler_name[len(NATIVE_PREFIX) :], "sample_count": int(spp), "seed": int(seed), **params}
        return {
            "type": BRIDGE_PLUGIN,
            "shared": sampler_name,
            "params": json.dumps(params, sort_keys=True),
            "seed": int(seed),
            "sample_count": int(spp),
            "pixel_count": int(pixel_count),
            "sample_offset": int(sample_offset),
            "total_spp": int(total_spp or spp + sample_offset),
            "bounce_blocks": int(bounce_blocks),
            "pairs": BRIDGE_PAIRS,
        }

    def _check_traces(self, sampler_name, shared) -> None:
        """Refuse a third-party sampler whose Dr.Jit values are not numpy's (checked once per
        sampler configuration; the built-ins are tested for it)."""
        key = (sampler_name, json.dumps(shared.describe(), sort_keys=True, default=str))
        cache = self.__dict__.setdefault("_traces_ok", {})
        if key not in cache:
            import sys

            from samplers.contract import drjit_mismatch

            mi = self._mitsuba()
            cache[key] = drjit_mismatch(shared, sys.modules[type(mi.UInt32(0)).__module__])
        if cache[key]:
            raise RendererError(
                f"sampler {sampler_name!r} cannot run on Mitsuba: {cache[key]}",
                key="sampler",
                allowed="the embree renderer for this sampler",
            )

    def _check_native_count(self, mi, sampler_name, sampler_obj, spp):
        got = sampler_obj.sample_count()
        if got != spp:
            plugin = sampler_name[len(NATIVE_PREFIX) :]
            raise RendererError(
                f"{sampler_name} cannot draw spp={spp} (Mitsuba would use {got})",
                key="spp",
                allowed=NATIVE_SAMPLERS[plugin]["rule"],
            )

    # -- scenes -----------------------------------------------------------------
    def mitsuba_scene(self, scene, scene_hash: str | None = None):
        """The loaded ``mi.Scene`` for ``scene`` (cached by content hash and variant)."""
        mi = self._mitsuba()
        if self.scene_source == "xml":
            from harness.scenes.mitsuba_xml import original_scene_text

            text = original_scene_text(self._xml_path(scene))
            key = f"{self.variant}:xml:{hashlib.sha256(text.encode()).hexdigest()}"
            if key not in self._scene_cache:
                self._scene_cache[key] = self._load_xml_text(mi, text)
            return self._scene_cache[key]
        key = f"{self.variant}:{scene_hash or scene.content_hash()}"
        if key not in self._scene_cache:
            d = scene_dict(mi, scene)
            # The sensor/integrator are created per render call; keep the scene's own small.
            # optimize=False keeps the dict's order of the emitters (light samples pick by
            # it; Mitsuba's reordering would put the ready meshes' area lights first)
            self._scene_cache[key] = mi.load_dict(d, optimize=False)
        return self._scene_cache[key]

    def _load_xml_text(self, mi, text: str):
        """``mi.load_string(text, optimize=False)``, with Dr.Jit's pool at two threads while it runs if ``threads`` <= 1.

        Mitsuba reads an EXR file (an ``envmap``'s image) through OpenEXR's threaded
        reader, whose tasks it hands to Dr.Jit's pool; its provider reports one thread
        when the pool has none (``dr.set_thread_count(1)``: the calling thread only), so
        OpenEXR takes its threaded path and its first task, run synchronously inside
        the call that queues it, waits on a line buffer the caller holds: the load never
        returns.  A second thread for the load only avoids that; the render itself keeps
        the thread count asked for.

        ``optimize=False``: Mitsuba's default load moves the file's meshes into its
        ``merge`` shape, which lists them and their area lights in the order of a hash
        table keyed by pointers, another order in each load; light samples pick an
        emitter by its place in that list, so the same seed would trace other paths in
        each process.  Unmerged, the file's order holds in every load.
        """
        if self.threads is None or int(self.threads) >= 2:
            return mi.load_string(text, optimize=False)
        import drjit as dr

        dr.set_thread_count(2)
        try:
            return mi.load_string(text, optimize=False)
        finally:
            dr.set_thread_count(int(self.threads))

    @staticmethod
    def _xml_path(scene) -> Path:
        path = Path(scene.source)
        if path.suffix.lower() != ".xml" or not path.is_file():
            raise RendererError(
                f"scene {scene.name!r} ({scene.source}) is not a Mitsuba XML file: "
                "scene_source 'xml' renders XML scenes only",
                key="options.scene_source",
                allowed="converted (any scene), xml (XML scenes)",
            )
        return path

    def _sensor(self, mi, scene, sampler: dict):
        """The sensor of one render: the spec's camera, or the XML's own sensor (``scene_source``)."""
        if self.scene_source == "xml":
            from harness.scenes.mitsuba_xml import original_sensor_text

            cam = scene.camera
            doc = mi.load_string(original_sensor_text(self._xml_path(scene), cam.width, cam.height, sampler))
            return doc.sensors()[0]
        return mi.load_dict(sensor_dict(mi, scene.camera, sampler))

    # -- rendering ---------------------------------------------------------------
    def render(self, scene, sampler_name: str, sampler_params: dict | None, spp: int, seed: int):
        """Render ``scene`` with ``spp`` samples per pixel and return an Image.

        Returns
        -------
        harness.images.Image
            float32 (H, W, 3) linear RGB, box filter, metadata as in
            ``docs/ARCHITECTURE.md``; ``nan_count`` counts NaN/Inf *pixels* (see the
            class notes).
        """
        return self._render(scene, sampler_name, sampler_params, spp, seed, [spp])[0]

    def render_levels(self, scene, sampler_name: str, sampler_params: dict | None, levels, seed: int):
        """Images at every spp in ``levels`` from one bridged render at the largest.

        Only for nested shared samplers (``samplers.facts(name).nested``): the bridge's
        chunked passes, each given its sample offset, end at every level, and level
        ``n`` is the sample-weighted mean of the passes before it, i.e. the same samples
        as a render at ``spp = n`` up to float accumulation order.  A level's
        ``render_seconds`` is what a render of its own would take, from the passes' times
        (:func:`level_seconds`): each pass is a whole ``mi.render`` call, whose fixed cost
        (tracing the kernels, launching them) a share ``n / N`` of the job's time would
        charge every level once per pass of the job.
        """
        import samplers

        if is_native(sampler_name) or not samplers.facts(sampler_name, sampler_params).nested:
            raise RendererError(
                f"sampler {sampler_name!r} is not a nested shared sampler: render each level", key="sampler"
            )
        levels = sorted({int(n) for n in levels})
        return self._render(scene, sampler_name, sampler_params, levels[-1], seed, levels)

    def _render(self, scene, sampler_name, sampler_params, spp, seed, levels):
        if not isinstance(spp, (int, np.integer)) or isinstance(spp, bool) or spp < 1:
            raise RendererError(f"spp must be a positive integer, got {spp!r}", key="spp")
        if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool) or not 0 <= seed < 2**32:
            raise RendererError(f"seed must be an integer in [0, 2**32), got {seed!r}", key="seed")
        spp, seed = int(spp), int(seed)
        user_params = dict(sampler_params or {})
        sampler_params = self.effective_params(sampler_name, user_params, scene.camera)
        self.check_sampler(sampler_name, sampler_params)
        if is_native(sampler_name) and not native_spp_ok(sampler_name, spp):
            raise RendererError(
                f"{sampler_name} cannot draw spp={spp} (Mitsuba would round it up)",
                key="spp",
                allowed=NATIVE_SAMPLERS[sampler_name[len(NATIVE_PREFIX) :]]["rule"],
            )
        if not is_native(sampler_name):
            import samplers

            # Surfaces SamplerError / ValueError for bad parameters here, as one line,
            # rather than from inside Mitsuba's plugin constructor.
            shared = samplers.create(sampler_name, seed=seed, spp=spp, **dict(sampler_params or {}))
            if not samplers.is_builtin(sampler_name):
                self._check_traces(sampler_name, shared)
        mi = self._mitsuba()
        if not self.variant.startswith("scalar"):
            bridge_class(mi)  # registers the plugin for this variant
        cam = scene.camera
        npix = int(cam.width) * int(cam.height)
        scene_hash = scene.content_hash()
        mscene = self.mitsuba_scene(scene, scene_hash)
        lanes_spp = max(1, self.max_lanes // npix)  # samples per pixel one launch may hold
        t0 = time.perf_counter()
        # Mitsuba warns when it rounds a native sample count (we refuse instead) and
        # on the deprecated 'samples_per_pass', which is what makes it call
        # Sampler.advance() between passes; neither belongs in every render's log.
        with _quiet_log(mi):
            if is_native(sampler_name):
                # Native samplers keep their own sample bookkeeping across passes only
                # inside one mi.render call: use Mitsuba's equal-sized passes.
                per_pass = _largest_divisor_at_most(spp, lanes_spp)
                n_passes = spp // per_pass
                sd = self.sampler_dict(sampler_name, sampler_params, spp, seed, npix)
                sensor = self._sensor(mi, scene, sd)
                self._check_native_count(mi, sampler_name, sensor.sampler(), spp)
                integ = mi.load_dict(integrator_dict(scene.integrator, per_pass if n_passes > 1 else None))
                img = mi.render(mscene, sensor=sensor, integrator=integ, spp=spp, seed=seed)
                pixels = np.array(img, dtype=np.float32)
            else:
                # The bridge: one mi.render call per chunk of at most lanes_spp samples,
                # each told its sample offset, so indices [0, spp) are used exactly once
                # whatever spp's divisors (the shared sampler sees spp = the total).
                integ = mi.load_dict(integrator_dict(scene.integrator))
                acc = None
                n_passes = 0
                passes = []  # (samples, seconds) of each pass: a progressive job's levels
                setup = time.perf_counter() - t0
                # passes end at every level (progressive renders: level n is the mean of
                # the passes before it); one level: chunks of lanes_spp samples
                bounds = sorted({*range(0, spp, lanes_spp), *levels[:-1]})
                ends = bounds[1:] + [spp]
                level_pixels = {}
                for offset, end in zip(bounds, ends):
                    t_pass = time.perf_counter()
                    chunk = end - offset
                    sd = self.sampler_dict(
                        sampler_name,
                        sampler_params,
                        chunk,
                        seed,
                        npix,
                        sample_offset=offset,
                        total_spp=spp,
                        bounce_blocks=bounce_blocks(sampler_name, scene.integrator, npix * spp),
                    )
                    sensor = self._sensor(mi, scene, sd)
                    part = np.array(
                        mi.render(mscene, sensor=sensor, integrator=integ, spp=chunk, seed=seed), dtype=np.float64
                    )
                    acc = part * chunk if acc is None else acc + part * chunk
                    n_passes += 1
                    passes.append((chunk, time.perf_counter() - t_pass))
                    if end in levels:
                        level_pixels[end] = ((acc / end).astype(np.float32), n_passes)
        seconds = time.perf_counter() - t0
        if is_native(sampler_name):
            level_pixels = {spp: (pixels, n_passes)}
        charged = [seconds] if len(levels) == 1 else level_seconds(passes, levels, lanes_spp, setup, seconds)
        images = []
        for n, secs in zip(levels, charged):
            pixels, n_passes = level_pixels[n]
            images.append(
                self._image(
                    scene,
                    scene_hash,
                    sampler_name,
                    user_params,
                    sampler_params,
                    n,
                    seed,
                    pixels,
                    n_passes,
                    secs,
                    progressive_spp=spp if len(levels) > 1 else None,
                )
            )
        return images

    def _image(
        self,
        scene,
        scene_hash,
        sampler_name,
        user_params,
        sampler_params,
        spp,
        seed,
        pixels,
        n_passes,
        seconds,
        progressive_spp=None,
    ):
        from harness.images import Image

        cam = scene.camera
        if pixels.ndim != 3 or pixels.shape[2] < 3:
            raise RendererError(f"Mitsuba returned an image of shape {pixels.shape}")
        pixels = np.ascontiguousarray(pixels[..., :3])
        bad = ~np.isfinite(pixels).all(axis=2)
        nan_count = int(bad.sum())
        if nan_count:
            pixels[bad] = 0.0  # counted, and kept out of downstream means as 0

        meta = {
            "scene": scene.name,
            "scene_hash": scene_hash,
            "renderer": self.name,
            "renderer_version": self.version(),
            "sampler": sampler_name,
            "sampler_params": user_params,
            "spp": spp,
            "seed": seed,
            "max_depth": int(scene.integrator.max_depth),
            "rr_depth": int(scene.integrator.rr_depth),
            "width": int(cam.width),
            "height": int(cam.height),
            "versions": self.versions(),
            "passes": n_passes,
            "nan_count_unit": "pixels",
        }
        if self.scene_source != "converted":
            meta["scene_source"] = self.scene_source
        if sampler_params != user_params:
            meta["sampler_params_effective"] = sampler_params
        if progressive_spp is not None:
            meta["progressive_spp"] = int(progressive_spp)
        return Image(pixels=pixels, metadata=meta, nan_count=nan_count, render_seconds=seconds)
