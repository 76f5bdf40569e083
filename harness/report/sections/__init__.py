"""The report's sections, one module each, registered once here in page order.

A section module has ``ID`` (the anchor), ``TITLE``, ``build(builder) -> html`` and
optionally ``applies(builder) -> bool`` (absent: always shown), ``FIRST = True`` (built
before the others, shown in its place: a section that hands its slow work to the pool, so
the workers start while this process builds the rest) and ``LAST = True`` (built after
every other section, shown in its place: the headline links its cells to the viewer
groups that the image grid writes, and lists the plots the others could not draw).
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
    """Page order, with the ``FIRST`` sections moved to the front and the ``LAST`` ones to
    the end (their page place is kept)."""
    return sorted(sections, key=lambda s: 2 if getattr(s, "LAST", False) else 0 if getattr(s, "FIRST", False) else 1)
