"""The report's sections, one module each, registered once here in page order.

A section module has ``ID`` (the anchor), ``TITLE``, ``build(builder) -> html`` and
optionally ``applies(builder) -> bool`` (absent: always shown) and ``LAST = True`` (built
after every other section, shown in its place: the headline links its cells to the
viewer groups that the image grid writes, and lists the plots the others could not draw).
Adding a section is one module and one entry of :data:`SECTIONS`.
"""

from __future__ import annotations

from . import agreement, artifacts, convergence, headline, images, integrands, lecture, samplers, summary

#: Page order.
SECTIONS = (headline, summary, lecture, convergence, images, artifacts, samplers, agreement, integrands)


def page_sections(builder) -> list:
    """The sections this run's page has, in page order."""
    return [s for s in SECTIONS if getattr(s, "applies", lambda b: True)(builder)]


def build_order(sections: list) -> list:
    """Page order, with the ``LAST`` sections moved to the end (their page place is kept)."""
    return sorted(sections, key=lambda s: bool(getattr(s, "LAST", False)))
