"""Named per-path state of the wavefront tracer, as numba-compatible named tuples.

The kernels of :mod:`.kernels` take these records instead of long positional array
lists, so a field is read by name and two arrays of one dtype cannot be swapped
silently.  numba compiles a named tuple of arrays into a struct of array views;
the arrays stay ordinary numpy arrays the tracer allocates and Embree reads.

The model is pbrt-v4's ``wavefront/workitems.h`` (``RayWorkItem``,
``ShadowRayWorkItem``): one record per queue, fields per path.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class PathState(NamedTuple):
    """The live paths of a chunk (row ``i`` = lane ``i``; live lanes are compacted to the front).

    ``O``/``D`` are the next ray (Embree's (N, 3) float32 layout); after
    :func:`kernels.hits` ``O`` holds the hit point, ``tri`` its triangle, ``cos_o``
    ``-n_g . d`` and ``bu``/``bv`` the barycentrics (textured scenes only).
    """

    pixel: np.ndarray  # uint32 (N,)   flat pixel id of the path
    index: np.ndarray  # uint32 (N,)   sample index within the pixel
    O: np.ndarray  # float32 (N, 3) ray origin / hit point
    D: np.ndarray  # float32 (N, 3) ray direction
    beta: np.ndarray  # float32 (N, 3) path throughput
    acc: np.ndarray  # float32 (N, 3) radiance gathered so far
    prev_pdf: np.ndarray  # float32 (N,)   solid-angle pdf of the BSDF sample that made D
    lane: np.ndarray  # int64 (N,)     output row of the path
    tri: np.ndarray  # int64 (N,)     triangle hit (after hits)
    cos_o: np.ndarray  # float32 (N,)   -n_g . d at the hit
    bu: np.ndarray  # float32 (N,)   barycentric u at the hit (textured scenes)
    bv: np.ndarray  # float32 (N,)   barycentric v at the hit (textured scenes)
    eta: np.ndarray  # float32 (N,)   product of the relative IORs crossed (Russian roulette)
    prev_delta: np.ndarray  # uint8 (N,)    1 if D was sampled from a delta BSDF (or is a camera ray)
    valid: np.ndarray  # uint8 (N,)    Mitsuba's valid_ray: 0 while every vertex so far passed
    #               through a mask (no environment); such a path counts 0


class ShadowRays(NamedTuple):
    """The light samples of one bounce (compacted), traced by one Embree occlusion call."""

    org: np.ndarray  # float32 (S, 3)
    dir: np.ndarray  # float32 (S, 3)
    tfar: np.ndarray  # float32 (S,)   ray length (stops short of the light point)
    contrib: np.ndarray  # float32 (S, 3) unoccluded contribution, MIS weight included
    lane: np.ndarray  # int64 (S,)     the PathState row the sample belongs to


class SceneTables(NamedTuple):
    """Read-only per-triangle and per-light tables the kernels read (built by SceneData)."""

    v0_f64: np.ndarray  # float64 (F, 3) first vertex (Moeller-Trumbore distance)
    e1: np.ndarray  # float32 (F, 3) v1 - v0
    e2: np.ndarray  # float32 (F, 3) v2 - v0
    plane: np.ndarray  # float64 (F, 4) unit normal and offset n . v0
    normal: np.ndarray  # float32 (F, 3) face normal from the winding
    tan_s: np.ndarray  # float32 (F, 3) tangent frame (Duff et al. 2017)
    tan_t: np.ndarray  # float32 (F, 3)
    sh_s: np.ndarray  # float32 (F, 3) Mitsuba's shading frame (s along dp/du): anisotropic BSDFs
    sh_t: np.ndarray  # float32 (F, 3)
    albedo: np.ndarray  # float32 (F, 3) constant diffuse albedo
    is_emitter: np.ndarray  # bool (F,)
    le: np.ndarray  # float32 (F, 3) emitted radiance
    pdf_area: np.ndarray  # float32 (F,)   area density of NEE on the triangle's emitter
    light_cdf: np.ndarray  # float64 (L,)   per-emitter cumulative areas, shifted by emitter id
    light_start: np.ndarray  # int64 (E,)   first light-table row of each emitter
    light_end: np.ndarray  # int64 (E,)     one past its last row
    light_table: np.ndarray  # float32 (L, 16) v0, e1, e2, normal, area density, radiance
    num_emitters: int  # area emitters + point lights + environment (uniform choice)
    textured: bool  # some material is a texture (hits computes barycentrics)
    has_mask: bool  # some triangle has an opacity below 1 (a mask)
    opacity: np.ndarray  # float32 (F,)   a mask's constant opacity (1: opaque)
    mat_type: np.ndarray  # int32 (F,)     constants.MAT_* of the triangle's material
    mat_param: np.ndarray  # float32 (F + 2B, 16) per-material parameters (tracer.material_row), then
    #                        the two children of each of B blends (kernels.blend_child_eval)
    rough_table: np.ndarray  # float32 (R, 64) roughplastic external transmittance over cos theta_i
    num_area: int  # area emitters (light ids 0 .. num_area - 1)
    point_table: np.ndarray  # float32 (P, 27) delta lights (tracer.delta_light_row; light ids num_area ..)
    env_kind: int  # 0 none, 1 constant, 2 envmap (the last light id)
    env_rgb: np.ndarray  # float32 (3,)   constant radiance
    env_data: np.ndarray  # float32 (H, W, 3) envmap radiance (scale applied)
    env_rot: np.ndarray  # float32 (3, 3) envmap to_world rotation
    env_cdf_rows: np.ndarray  # float64 (H,)  marginal CDF of the sampling cells' rows
    env_cdf_cols: np.ndarray  # float64 (H, W) conditional CDF of the columns in each row
    env_pdf: np.ndarray  # float32 (H, W) density of a cell in (u, t) space
    smooth: bool  # some mesh has vertex normals (hits computes barycentrics)
    smooth_tri: np.ndarray  # uint8 (F,)    1 where the triangle's mesh has vertex normals
    vnormal: np.ndarray  # float32 (F, 9) its corners' unit normals (zeros elsewhere)
    materials: int  # bit 1 << MAT_* set for each material code some triangle has (which shade variant)
    one_sided: bool  # some material is one-sided (mat_param column P_ONE_SIDED)
    perturbed: bool = False  # some material is a normal or bump map (its shade variant)
    frame_kind: np.ndarray = np.zeros(0, np.uint8)  # uint8 (F,) 0 none, 1 normal map, 2 bump map
    dpdu: np.ndarray = np.zeros((0, 3), np.float32)  # float32 (F, 3) Mitsuba's dp/du (perturbed scenes)
    dpdv: np.ndarray = np.zeros((0, 3), np.float32)  # float32 (F, 3) and dp/dv
    light_textures: bool = False  # some delta light is a projector or a textured spot (which shade variant)
    light_tex_p64: np.ndarray = np.zeros((0, 4), np.float64)  # float64 (T, 4) their bitmaps' uv_scale, uv_offset
    light_tex_shape: np.ndarray = np.zeros(
        (0, 5), np.int64
    )  # int64 (T, 5) each bitmap's texel start, H, W, wrap, filter
    light_texels: np.ndarray = np.zeros(0, np.float32)  # float32 every bitmap's (H, W, 3) texels, flattened
    smooth_lights: bool = False  # some area emitter is a smooth mesh
    light_vnormal: np.ndarray = np.zeros((0, 10), np.float32)  # float32 (L, 10) corner normals, 1 if smooth
    textured_alpha: bool = False  # some rough material's roughness is a texture (the shade variant)


# Sub-records of SceneTables for the inlined per-lane functions of :mod:`.kernels`, which take these
# (built once per kernel call by kernels.env_tables ...) rather than the whole record: see
# the note above kernels.env_tables on numba's reference counting.


class EnvTables(NamedTuple):
    """The environment's fields of ``SceneTables`` (``env_kind``, ``env_rgb``, ``env_data`` ...)."""

    kind: int
    rgb: np.ndarray
    data: np.ndarray
    rot: np.ndarray
    cdf_rows: np.ndarray
    cdf_cols: np.ndarray
    pdf: np.ndarray


class LightTables(NamedTuple):
    """The fields of ``SceneTables`` that next-event estimation reads (kernels.sample_emitter)."""

    num_emitters: int
    num_area: int
    light_cdf: np.ndarray
    light_start: np.ndarray
    light_end: np.ndarray
    light_table: np.ndarray
    light_vnormal: np.ndarray
    point_table: np.ndarray
    tex_p64: np.ndarray
    tex_shape: np.ndarray
    texels: np.ndarray


class FrameTables(NamedTuple):
    """The fields of ``SceneTables`` a normal or bump map's frame reads (kernels.perturbed_frame)."""

    smooth_tri: np.ndarray
    vnormal: np.ndarray
    normal: np.ndarray
    dpdu: np.ndarray
    dpdv: np.ndarray


_PATH_DTYPES = (
    (np.uint32, 0),
    (np.uint32, 0),
    (np.float32, 3),
    (np.float32, 3),
    (np.float32, 3),
    (np.float32, 3),
    (np.float32, 0),
    (np.int64, 0),
    (np.int64, 0),
    (np.float32, 0),
    (np.float32, 0),
    (np.float32, 0),
    (np.float32, 0),
    (np.uint8, 0),
    (np.uint8, 0),
)
_SHADOW_DTYPES = ((np.float32, 3), (np.float32, 3), (np.float32, 0), (np.float32, 3), (np.int64, 0))
assert len(_PATH_DTYPES) == len(PathState._fields) and len(_SHADOW_DTYPES) == len(ShadowRays._fields)


def _alloc(dtypes, n):
    return [np.empty((n, w) if w else n, dt) for dt, w in dtypes]


def allocate(n: int) -> tuple[PathState, ShadowRays]:
    """Uninitialized state for ``n`` paths (and up to ``n`` shadow rays)."""
    return PathState(*_alloc(_PATH_DTYPES, n)), ShadowRays(*_alloc(_SHADOW_DTYPES, n))


def head(state, n: int):
    """The first ``n`` rows of every array of a PathState / ShadowRays (views)."""
    return type(state)(*(a[:n] for a in state))
