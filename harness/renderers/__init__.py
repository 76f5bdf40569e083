"""The Renderer protocol and the renderer registry.

A renderer turns (scene, sampler, spp, seed) into an :class:`harness.images.Image`:
float32 (H, W, 3) linear RGB, box-filtered per pixel, NaN/Inf samples counted in
``Image.nan_count`` and excluded from the mean.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from harness import RendererError


@runtime_checkable
class Renderer(Protocol):
    """What every renderer implements."""

    name: str
    #: independent sampler this renderer's references are rendered with
    reference_sampler: str

    def version(self) -> str:
        """Renderer version string (goes into cache keys and metadata)."""

    def supports_sampler(self, sampler_name: str) -> bool:
        """Whether this renderer can run the named sampler (shared or native)."""

    def render(self, scene, sampler_name: str, sampler_params: dict, spp: int, seed: int):
        """Render ``scene`` with ``spp`` samples per pixel; returns an Image."""


RENDERERS = {
    "embree": "harness.renderers.embree:EmbreeRenderer",
    "mitsuba": "harness.renderers.mitsuba:MitsubaRenderer",
    "analytic": "harness.renderers.analytic:AnalyticRenderer",
}


def names() -> list[str]:
    return sorted(RENDERERS)


def get_renderer(name: str, **options) -> Renderer:
    """Instantiate a renderer by name (``options`` are renderer-specific, e.g. variant)."""
    import importlib

    if name not in RENDERERS:
        raise RendererError(f"unknown renderer {name!r}", allowed=", ".join(names()))
    modname, clsname = RENDERERS[name].split(":")
    cls = getattr(importlib.import_module(modname), clsname)
    return cls(**options)
