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

Mitsuba's ``direct`` integrator (``spec.Integrator`` ``type: direct``) has only vertex 0.
It draws, after the camera's dimensions, its ``emitter_samples`` light samples (2D each),
then its ``bsdf_samples`` BSDF samples, each its direction (2D) before its lobe choice
(1D: its ``bsdf->sample(ctx, si, next_1d(), next_2d())`` as the Mitsuba build evaluates
the arguments, last first).  With ``n_e`` light and ``n_b`` BSDF samples, at offsets from
vertex 0's base (:func:`direct_offsets`)::

    light sample i   offsets 2 i, 2 i + 1          (Mitsuba's 2D emitter sample)
    BSDF sample j    offsets 2 n_e + 3 j, + 1      direction
                     offset  2 n_e + 3 j + 2       lobe choice

The tracer shades vertex 0 in ``max(n_e, n_b)`` rounds, round ``r`` taking light sample
``r`` (if ``r < n_e``) and BSDF sample ``r`` (if ``r < n_b``) in one sample array of a
bounce's five columns::

    column 0, 1 (LIGHT_CHOICE, LIGHT_POINT)  offsets 2 r, 2 r + 1
    column 2    (BSDF_LOBE, LIGHT_POINT + 1) offset 2 n_e + 3 r + 2
    column 3, 4 (BSDF_DIR)                   offsets 2 n_e + 3 r, + 1

The light point's second coordinate shares the lobe's offset, as offset 2 does on a
``path`` bounce; for ``r >= n_b`` Mitsuba draws no dimension there (and the BSDF
columns are drawn and not used).  A round without a light sample (``r >= n_e``) reads
offsets ``2 n_e + 3 r + 3``, ``+ 4`` in columns 0-1, not used.  One emitter and one BSDF
sample (the default) is :data:`DIRECT_OFFSETS`: the light sample at 0-1 (and 4), the
BSDF direction at 2-3, the lobe at 4; BSDF sampling only (``n_e`` 0, ``n_b`` 1)
:data:`DIRECT_BSDF_OFFSETS`; light sampling only (1, 0) :data:`DIRECT_OFFSETS` again.
No Russian roulette.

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


def direct_offsets(round_: int, emitter_samples: int = 1, bsdf_samples: int = 1) -> tuple[int, ...]:
    """Offset from vertex 0's base read by each column of round ``round_``'s sample array
    under Mitsuba's ``direct`` with these counts (the module docstring's table)."""
    n_e, n_b = int(emitter_samples), int(bsdf_samples)
    if n_e < 0 or n_b < 0 or not 0 <= round_ < max(n_e, n_b):
        raise ValueError(f"no round {round_} of direct with {n_e} emitter and {n_b} BSDF samples")
    bsdf = 2 * n_e + 3 * round_  # the round's BSDF direction (Mitsuba draws it if round_ < n_b)
    light = (2 * round_, 2 * round_ + 1) if round_ < n_e else (bsdf + 3, bsdf + 4)
    return (*light, bsdf + 2, bsdf, bsdf + 1)


#: offset read by each column of vertex 0's sample array under Mitsuba's ``direct``
#: with one emitter and one BSDF sample (and with light sampling only)
DIRECT_OFFSETS = (0, 1, 4, 2, 3)
# the same five offsets as a path bounce without Russian roulette, another order
assert sorted(DIRECT_OFFSETS) == list(range(RUSSIAN_ROULETTE))
assert DIRECT_OFFSETS == direct_offsets(0) == direct_offsets(0, 1, 0)


#: the same for Mitsuba's ``direct`` with BSDF sampling only (``emitter_samples`` 0)
DIRECT_BSDF_OFFSETS = (3, 4, 2, 0, 1)
assert sorted(DIRECT_BSDF_OFFSETS) == list(range(RUSSIAN_ROULETTE))
assert DIRECT_BSDF_OFFSETS == direct_offsets(0, 0, 1)


def direct_dims(round_: int, emitter_samples: int = 1, bsdf_samples: int = 1, lens: bool = False) -> list[int]:
    """The dimensions of round ``round_``'s sample array under Mitsuba's ``direct``, column by column."""
    base = bounce_base(lens)
    return [base + o for o in direct_offsets(round_, emitter_samples, bsdf_samples)]


def vertex_dims(
    vertex: int, russian_roulette: bool, lens: bool = False, direct: bool = False, emitter_samples: int = 1
) -> list[int]:
    """The dimensions of vertex ``vertex``'s sample array, column by column (``direct``:
    its first round with ``emitter_samples`` light samples and one BSDF sample)."""
    if direct:
        if vertex != 0 or russian_roulette:
            raise ValueError("the direct integrator samples vertex 0 only, without Russian roulette")
        return direct_dims(0, emitter_samples, 1, lens)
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
