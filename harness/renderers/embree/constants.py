"""Numeric constants shared by the tracer's numpy code and its numba kernels.

Kept apart from :mod:`.tracer` so that :mod:`.kernels` depends on this module and
:mod:`.layout` only (numba freezes module-level scalars into the compiled code).
"""

from __future__ import annotations

import numpy as np

f32 = np.float32

# Mitsuba 3's float32 ray epsilons (RayEpsilon = 1500 * 2^-24, ShadowEpsilon = 10x that):
# secondary rays start off the surface by (1 + max|p|) * RAY_EPS along the normal, and
# shadow rays stop SHADOW_EPS short of the light point, so neither re-hits its own surface.
RAY_EPS = f32(1500 * 2.0**-24)
SHADOW_EPS = f32(10 * RAY_EPS)
ONE_MINUS_SHADOW_EPS = f32(1) - SHADOW_EPS
INV_PI = f32(1 / np.pi)
PI_4 = f32(np.pi / 4)
PI_2 = f32(np.pi / 2)
ONE = f32(1)
TWO = f32(2)
ZERO = f32(0)
HALF = f32(0.5)
#: Russian roulette's largest survival probability (Mitsuba's ``path`` integrator)
RR_MAX = f32(0.95)
TWO_PI = f32(2 * np.pi)
INV_FOUR_PI = f32(1 / (4 * np.pi))
PI = f32(np.pi)

#: delta-light kinds (``SceneTables.point_table`` column 6) and the columns a textured
#: spot or a projector adds (see tracer.delta_light_row)
LIGHT_POINT_KIND = 0
LIGHT_SPOT_KIND = 1
LIGHT_DIRECTIONAL_KIND = 2
LIGHT_PROJECTOR_KIND = 3
DL_FRAME = 14  # frame x (14-16), y (17-19), z (20-22)
DL_TEXTURE = 23  # row of SceneTables.light_tex_* (-1: none)
DL_UV = 24  # spot: tan(cutoff); projector: cot(fov / 2)
DL_ASPECT = 25  # projector: the texture's width / height
DL_SCALE = 26  # projector: pi * scale

#: material codes of ``SceneTables.mat_type`` (see tracer.material_row)
MAT_DIFFUSE = 0
MAT_CONDUCTOR = 1
MAT_ROUGH_CONDUCTOR = 2
MAT_DIELECTRIC = 3
MAT_PLASTIC = 4
MAT_ROUGH_PLASTIC = 5
MAT_ROUGH_DIELECTRIC = 6
MAT_THIN_DIELECTRIC = 7
MAT_BLEND = 8  # a blendbsdf of other than two diffuse children (kernels.blend_sample)
#: ``mat_param`` column set to 1 for a one-sided opaque material (black from the back)
P_ONE_SIDED = 15
#: ``mat_param`` columns set to 1 where a rough conductor's / rough dielectric's
#: roughness is a texture: (alpha_u, alpha_v) come per hit from the texture slot
P_ROUGHCONDUCTOR_TEXTURED = 10
P_ROUGHDIELECTRIC_TEXTURED = 11

#: microfacet distribution codes of the kernels' generic microfacet functions
#: (``mat_param`` column 8 of rough materials; 0 is GGX, the tracer's original)
MF_GGX = 0
MF_BECKMANN = 1

#: a bitmap's wrap mode and filter (``TextureTables.shape`` columns 3 and 4; spec.Bitmap)
WRAP_REPEAT = 0
WRAP_MIRROR = 1
WRAP_CLAMP = 2
FILTER_BILINEAR = 0
FILTER_NEAREST = 1
