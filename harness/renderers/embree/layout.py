"""Dimension layout of a path: which sampler dimension drives which decision.

A path is one point of the sampler's high-dimensional space (docs/ARCHITECTURE.md,
"Dimension layout of a path").  The layout is fixed, so a path's decision at bounce ``k`` always reads the
same dimension whatever happened before (counter-based, no per-lane counters)::

    dim 0, 1                 position inside the pixel (film x, film y), box filter
    dim 2, 3  LENS           thin-lens cameras only: point on the aperture
                             (concentric disk map); Mitsuba draws it right after the
                             pixel position (``SamplingIntegrator::render_sample``)
    then vertex k = 0, 1, ... (k = 0 is the first surface the camera ray hits)
    takes the block  bounce_base(lens) + BOUNCE_STRIDE * k + offset:
      + 0  LIGHT_CHOICE      which emitter (uniform), remainder reused for the
                             triangle (area-proportional) inside that emitter
      + 1, 2  LIGHT_POINT    uniform point on that triangle, or the direction toward
                             an environment (next-event estimation); point, spot,
                             directional lights and projectors read neither
      + 2  BSDF_LOBE         reflect or refract at a dielectric, reflect or pass at a
                             thin dielectric (delta BSDFs take no light sample, so the
                             offset is free there); at a plastic or rough plastic the
                             specular or the diffuse lobe, at a rough dielectric
                             reflection or refraction, at a mask its base or straight
                             through (Mitsuba's sample1), although
                             their light sample reads this offset too (see below)
      + 3, 4  BSDF_DIR       BSDF direction: cosine-weighted (concentric disk map) or
                             a microfacet normal (GGX or Beckmann, visible normals or
                             all normals, isotropic or anisotropic)
      + 5  RUSSIAN_ROULETTE  survival test (used once depth >= rr_depth)

Texture lookups (a textured albedo, a plastic's textured diffuse reflectance, a textured
roughness, a mesh attribute) are deterministic functions of the hit and read no
dimension.

The lens dimensions, the block size and the BSDF/RR offsets coincide with the order in which Mitsuba 3's
``path`` integrator consumes its sampler per bounce (emitter 2D, BSDF lobe 1D, BSDF
direction 2D, RR 1D), so both renderers give a sampler's dimensions 3-4 / 5 of each
block the same role; Mitsuba spends offsets 0-1 on the emitter sample (choice reused
from the first value) and 2 on the lobe choice, which is where the tracer's dielectric
reads it.

Mitsuba's ``direct`` integrator (one emitter and one BSDF sample, ``spec.Integrator``
``type: direct``) has only vertex 0 and draws its BSDF sample's direction before its
lobe choice (its ``bsdf->sample(ctx, si, next_1d(), next_2d())`` as the Mitsuba build
evaluates the arguments: last first), so there the columns read the offsets of
:data:`DIRECT_OFFSETS`::

    column 0, 1, 2 (LIGHT_CHOICE, LIGHT_POINT)  offsets 0, 1, 4
    column 2       (BSDF_LOBE)                  offset 4
    column 3, 4    (BSDF_DIR)                   offsets 2, 3

Mitsuba's light sample is offsets 0-1 and its BSDF direction offsets 2-3, as here;
the light point's second coordinate shares offset 4 with the lobe choice, as offset 2
does on a ``path`` bounce.  No Russian roulette.  With BSDF sampling only
(``emitter_samples`` 0) Mitsuba draws the BSDF direction at offsets 0-1 and the lobe at
2 (:data:`DIRECT_BSDF_OFFSETS`); the light columns then read offsets 3-4 and the light
sample is not used.  With light sampling only (``bsdf_samples`` 0) Mitsuba draws the
light sample at offsets 0-1 only; the columns read :data:`DIRECT_OFFSETS` (the light
point's second coordinate at offset 4, which Mitsuba does not draw there; the BSDF
columns are drawn and not used).

Plastics and rough dielectrics both sample a light and choose a lobe, so their offset 2 serves as the light
point's second coordinate and as the lobe choice.  The two uses enter different terms
of the path's estimate (the light sample's contribution at this vertex; the
continuation through the chosen lobe), and within each term every dimension is read
once, so each term stays unbiased; the two decisions are correlated, which changes
the variance only.  (Reading the lobe from the Russian-roulette offset instead would
bias: the continuation depends on both.)
"""

from __future__ import annotations

PIXEL_X = 0
PIXEL_Y = 1
LENS = 2  # 2D: LENS, LENS + 1 (thin-lens cameras)
BOUNCE_BASE = 2  # perspective cameras; thin lens: BOUNCE_BASE + 2
BOUNCE_STRIDE = 6
LIGHT_CHOICE = 0
LIGHT_POINT = 1  # 2D: LIGHT_POINT, LIGHT_POINT + 1
BSDF_LOBE = 2  # lobe choice: dielectrics, thin and rough dielectrics, plastics
BSDF_DIR = 3  # 2D: BSDF_DIR, BSDF_DIR + 1
RUSSIAN_ROULETTE = 5


# Russian roulette is the block's last offset, so a bounce without it samples a prefix
assert RUSSIAN_ROULETTE == BOUNCE_STRIDE - 1


def bounce_offsets(russian_roulette: bool) -> range:
    """The block offsets one bounce samples, in the column order of its sample array.

    The tracer draws a bounce's values in one call into an array whose column ``c``
    holds offset ``c`` (so the kernels index it with the constants above); without
    Russian roulette the last offset is left out.
    """
    return range(BOUNCE_STRIDE if russian_roulette else RUSSIAN_ROULETTE)


#: offset read by each column of vertex 0's sample array under Mitsuba's ``direct``
DIRECT_OFFSETS = (0, 1, 4, 2, 3)
# the same five offsets as a path bounce without Russian roulette, another order
assert sorted(DIRECT_OFFSETS) == list(range(RUSSIAN_ROULETTE))


#: the same for Mitsuba's ``direct`` with BSDF sampling only (``emitter_samples`` 0)
DIRECT_BSDF_OFFSETS = (3, 4, 2, 0, 1)
assert sorted(DIRECT_BSDF_OFFSETS) == list(range(RUSSIAN_ROULETTE))


def vertex_dims(
    vertex: int, russian_roulette: bool, lens: bool = False, direct: bool = False, emitter_samples: int = 1
) -> list[int]:
    """The dimensions of vertex ``vertex``'s sample array, column by column."""
    if direct:
        if vertex != 0 or russian_roulette:
            raise ValueError("the direct integrator samples vertex 0 only, without Russian roulette")
        return [bounce_dim(0, o, lens) for o in (DIRECT_OFFSETS if emitter_samples else DIRECT_BSDF_OFFSETS)]
    return [bounce_dim(vertex, o, lens) for o in bounce_offsets(russian_roulette)]


def bounce_base(lens: bool = False) -> int:
    """First dimension of vertex 0's block: after the pixel (and the lens) dimensions."""
    return BOUNCE_BASE + (2 if lens else 0)


def camera_dims(lens: bool = False) -> list[int]:
    """The dimensions the camera ray reads: pixel position, then the aperture point."""
    return [PIXEL_X, PIXEL_Y, LENS, LENS + 1] if lens else [PIXEL_X, PIXEL_Y]


def bounce_dim(vertex: int, offset: int, lens: bool = False) -> int:
    """Sampler dimension of ``offset`` (one of the constants above) at path vertex ``vertex``."""
    if vertex < 0 or not 0 <= offset < BOUNCE_STRIDE:
        raise ValueError(f"invalid vertex {vertex} / offset {offset}")
    return bounce_base(lens) + BOUNCE_STRIDE * vertex + offset


def dims_used(max_depth: int, lens: bool = False) -> int:
    """Number of dimensions a path of at most ``max_depth`` segments can read.

    With ``max_depth = d`` there are at most ``d - 1`` scattering vertices that
    sample lights and directions.  ``-1`` (unbounded) returns ``None``.
    """
    if max_depth < 0:
        return None
    return bounce_base(lens) + BOUNCE_STRIDE * max(max_depth - 1, 0)
