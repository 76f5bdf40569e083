"""Wavefront unidirectional path tracer over Embree (embreex) and numba kernels.

All paths of a chunk advance together, bounce by bounce: one Embree call intersects
every live path, compiled kernels (:mod:`.kernels`, GIL-free) shade them, one Embree
call traces all shadow rays.  The path state the kernels share is named
(:mod:`.state`); the numpy oracles the kernels are tested against are in
:mod:`.reference`.  The estimator matches
Mitsuba 3's ``path`` integrator in expectation: next-event estimation on area lights
and BSDF sampling combined by multiple importance sampling with the power heuristic
[Veach & Guibas 1995], cosine-weighted diffuse sampling, Russian roulette from
``rr_depth`` with survival probability ``min(max(throughput), 0.95)``, and
``max_depth`` counting path segments (1: emitters seen directly; 2: direct light).

Every random decision reads the shared sampler at the fixed dimension given by
:mod:`harness.renderers.embree.layout`.

References
----------
.. [1] E. Veach, L. J. Guibas, "Optimally Combining Sampling Techniques for Monte
   Carlo Rendering", SIGGRAPH 1995.
.. [2] P. Shirley, K. Chiu, "A Low Distortion Map Between Disk and Square",
   Journal of Graphics Tools 2(3), 1997.
.. [3] T. Duff et al., "Building an Orthonormal Basis, Revisited", JCGT 6(1), 2017.
.. [4] S. Laine, T. Karras, T. Aila, "Megakernels Considered Harmful: Wavefront Path
   Tracing on GPUs", HPG 2013.
"""

from __future__ import annotations

import functools
import threading
import time
from collections import OrderedDict

import numpy as np

from . import layout as L
from .constants import MAT_BLEND as BLEND_CODE, P_ONE_SIDED
from .state import PathState, SceneTables, ShadowRays, allocate, head

# Embree's default (non-watertight) triangle test, as Mitsuba builds its Embree scenes,
# instead of embreex's default robust=True: cheaper per query.  On the rays of a 64^2,
# 512-spp Cornell box render the two modes disagree on 4 of 12.6 M rays, each meeting a
# triangle within 1e-4 (barycentric) of an edge: which of the two triangles sharing an
# edge is hit, a ray slipping out at a corner, a grazing shadow ray
# (tests/test_tracer_robust.py replays renders through both).
EMBREE_ROBUST = False


def coordinate_frames(n: np.ndarray):
    """Tangents (s, t) with (s, t, n) orthonormal, Duff et al. 2017 (Mitsuba's coordinate_system)."""
    n = n.astype(np.float64)
    sign = np.where(n[:, 2] >= 0, 1.0, -1.0)
    a = -1.0 / (sign + n[:, 2])
    b = n[:, 0] * n[:, 1] * a
    s = np.stack([1 + sign * n[:, 0] ** 2 * a, sign * b, -sign * n[:, 0]], axis=1)
    t = np.stack([b, sign + n[:, 1] ** 2 * a, -n[:, 1]], axis=1)
    return s.astype(np.float32), t.astype(np.float32)


def shading_frames(n64: np.ndarray, e1: np.ndarray, e2: np.ndarray, uv: np.ndarray):
    """Mitsuba's per-triangle shading frame (s, t): ``s`` = dp/du made orthogonal to n
    and normalized, ``t = n x s``.

    dp/du comes from the triangle's texture coordinates (``uv`` (F, 3, 2), all zeros
    where the mesh has none), or is the edge ``e1`` where they are missing or
    degenerate, as Mitsuba's mesh parameterizes such triangles barycentrically.
    Anisotropic BSDFs orient their roughness in this frame.
    """
    e1, e2 = e1.astype(np.float64), e2.astype(np.float64)
    uv = uv.astype(np.float64)
    d0, d1 = uv[:, 1] - uv[:, 0], uv[:, 2] - uv[:, 0]
    det = d0[:, 0] * d1[:, 1] - d0[:, 1] * d1[:, 0]
    ok = det != 0
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    dpdu = (d1[:, 1, None] * e1 - d0[:, 1, None] * e2) * inv[:, None]
    dpdu = np.where(ok[:, None], dpdu, e1)
    s = dpdu - n64 * np.einsum("ij,ij->i", n64, dpdu)[:, None]
    ln = np.linalg.norm(s, axis=1)
    bad = ~(ln > 1e-30)
    if bad.any():  # dp/du along the normal: any tangent
        s[bad] = coordinate_frames(n64[bad].astype(np.float32))[0]
        ln[bad] = np.linalg.norm(s[bad], axis=1)
    s /= ln[:, None]
    t = np.cross(n64, s)
    return s.astype(np.float32), t.astype(np.float32)


def uv_partials(e1, e2, n, uv, has_uv):
    """Mitsuba's per-triangle dp/du, dp/dv (``Mesh::compute_surface_interaction``): from
    the texture coordinates ``uv`` (F, 3, 2) where the mesh has them (``has_uv``), the
    basis ``coordinate_system(n)`` where they are degenerate, the edges e1, e2 (the
    barycentric parameterization) where there are none."""
    e1, e2 = e1.astype(np.float64), e2.astype(np.float64)
    uv = uv.astype(np.float64)
    d0, d1 = uv[:, 1] - uv[:, 0], uv[:, 2] - uv[:, 0]
    det = d0[:, 0] * d1[:, 1] - d0[:, 1] * d1[:, 0]
    ok = (det != 0)[:, None]
    inv = (1.0 / np.where(ok[:, 0], det, 1.0))[:, None]
    cs, ct = coordinate_frames(n)
    du = np.where(ok, (d1[:, 1, None] * e1 - d0[:, 1, None] * e2) * inv, cs)
    dv = np.where(ok, (d0[:, 0, None] * e2 - d1[:, 0, None] * e1) * inv, ct)
    du = np.where(has_uv[:, None], du, e1)
    dv = np.where(has_uv[:, None], dv, e2)
    return np.ascontiguousarray(du, np.float32), np.ascontiguousarray(dv, np.float32)


def height_gradient(tex, uv) -> np.ndarray:
    """(N, 2) float32 gradient over (u, v) of a bitmap's bilinear luminance at ``uv``
    (Mitsuba's bitmap ``eval_1_grad``: the interpolant's slopes in texels times the
    resolution, through the ``to_uv`` scale; the four texels wrapped by the bitmap's
    ``wrap_mode``; zero for ``nearest``, as Mitsuba returns)."""
    from harness.scenes.spec import wrap_texel

    h, w = tex.data.shape[:2]
    f32 = np.float32
    if tex.filter_type == "nearest":
        return np.zeros((len(uv), 2), f32)
    lum = (
        tex.data[..., 0] * f32(0.212671) + tex.data[..., 1] * f32(0.715160) + tex.data[..., 2] * f32(0.072169)
    ).astype(f32)
    st = np.asarray(uv, np.float32) * np.asarray(tex.uv_scale, np.float32) + np.asarray(tex.uv_offset, np.float32)
    x = st[:, 0] * f32(w) - f32(0.5)
    y = st[:, 1] * f32(h) - f32(0.5)
    x0, y0 = np.floor(x), np.floor(y)
    fx, fy = x - x0, y - y0
    ix, iy = x0.astype(np.int64), y0.astype(np.int64)
    xi, yi = wrap_texel(ix, w, tex.wrap_mode), wrap_texel(iy, h, tex.wrap_mode)
    xj, yj = wrap_texel(ix + 1, w, tex.wrap_mode), wrap_texel(iy + 1, h, tex.wrap_mode)
    f00, f10, f01, f11 = lum[yi, xi], lum[yi, xj], lum[yj, xi], lum[yj, xj]
    gx = (f32(1) - fy) * (f10 - f00) + fy * (f11 - f01)
    gy = (f32(1) - fx) * (f01 - f00) + fx * (f11 - f10)
    return np.stack([gx * f32(tex.uv_scale[0]) * f32(w), gy * f32(tex.uv_scale[1]) * f32(h)], axis=1).astype(f32)


class SceneData:
    """The scene flattened to per-triangle arrays plus one Embree BVH."""

    def __init__(self, scene):
        from embreex import rtcore_scene as rtcs
        from embreex.mesh_construction import TriangleMesh

        from harness.scenes.spec import is_texture

        from .textures import SLOT_BLEND, SLOT_PAIR, SLOT_RGB

        tris, shape_of, uvs, vnormals, smooth_tri, has_uv = [], [], [], [], [], []
        attrs = []  # per triangle: the corner values of the mesh attribute its material reads
        tex_index: dict = {}  # id(texture) -> its index in self.checkers
        self.tex_slots: list = []  # (SLOT_*, texture ids, constants) per textured material
        rough_rows: dict = {}  # roughplastic transmittance tables, by (distribution, alpha, eta)
        blend_rows: list = []  # (codes, parameters, albedos) of each blend's two children
        albedo, checker_id, le, mtype, mparam = [], [], [], [], []
        self.checkers: list = []  # the texture of each textured material (eval(uv))
        self.opacity_textures: list = []  # the opacity texture of each textured mask
        opacity, opacity_id = [], []
        frame_kind, frame_id = [], []
        self.frame_maps: list = []  # the normal or bump map of each perturbed material
        emitter_shapes = []
        for i, sh in enumerate(scene.shapes):
            f = sh.faces
            tris.append(sh.vertices[f])
            nf = len(f)
            shape_of.append(np.full(nf, i, np.int32))
            uvs.append(sh.uv[f] if sh.uv is not None else np.zeros((nf, 3, 2), np.float32))
            has_uv.append(np.full(nf, sh.uv is not None))
            vnormals.append(sh.normals[f].reshape(nf, 9) if sh.normals is not None else np.zeros((nf, 9), np.float32))
            smooth_tri.append(np.full(nf, sh.normals is not None, np.uint8))
            mat = sh.material
            if mat.type in ("normalmap", "bumpmap"):  # the nested BSDF in a perturbed frame
                frame_kind.append(np.full(nf, 1 if mat.type == "normalmap" else 2, np.uint8))
                frame_id.append(np.full(nf, len(self.frame_maps), np.int32))
                self.frame_maps.append(mat)
                mat = mat.bsdf
            else:
                frame_kind.append(np.zeros(nf, np.uint8))
                frame_id.append(np.full(nf, -1, np.int32))
            if mat.type == "mask":  # per-triangle opacity around the base material
                opacity.append(np.full(nf, mat.opacity, np.float32))
                opacity_id.append(
                    np.full(nf, len(self.opacity_textures) if mat.opacity_texture is not None else -1, np.int32)
                )
                if mat.opacity_texture is not None:
                    self.opacity_textures.append(mat.opacity_texture)
                mat = mat.bsdf
            else:
                opacity.append(np.ones(nf, np.float32))
                opacity_id.append(np.full(nf, -1, np.int32))
            mt, mp = material_row(mat, rough_rows, blend_rows)
            mtype.append(np.full(nf, mt, np.int32))
            mparam.append(np.tile(mp, (nf, 1)))

            def tex_id(t):
                if id(t) not in tex_index:
                    tex_index[id(t)] = len(self.checkers)
                    self.checkers.append(t)
                return tex_index[id(t)]

            slot = None
            if mat.type == "blendbsdf" and not mat.diffuse_only:
                if is_texture(mat.weight):  # the weight's eval_1 per hit (kernels.shade clips it)
                    slot = (SLOT_PAIR, (tex_id(mat.weight), -1), (0.0, 0.0))
            elif mat.type == "blendbsdf" and mat.textured:  # two diffuse reflectances mixed per hit
                parts = (mat.weight, mat.bsdf_0, mat.bsdf_1)
                const = [0.0 if is_texture(mat.weight) else float(mat.weight)]
                for c in parts[1:]:
                    const += [0.0] * 3 if is_texture(c) else [float(x) for x in c.albedo]
                slot = (SLOT_BLEND, tuple(tex_id(t) if is_texture(t) else -1 for t in parts), tuple(const))
            elif is_texture(mat):  # a diffuse texture
                slot = (SLOT_RGB, (tex_id(mat), -1), (0.0, 0.0))
            elif mat.type in ("plastic", "roughplastic") and is_texture(mat.diffuse_reflectance):
                slot = (SLOT_RGB, (tex_id(mat.diffuse_reflectance), -1), (0.0, 0.0))
            elif mat.type in ("roughconductor", "roughdielectric") and mat.textured:
                pair = (mat.alpha, mat.alpha if mat.alpha_v is None else mat.alpha_v)
                slot = (
                    SLOT_PAIR,
                    tuple(tex_id(a) if is_texture(a) else -1 for a in pair),
                    tuple(0.0 if is_texture(a) else float(a) for a in pair),
                )
            if slot is not None:
                names = [self.checkers[k].name for k in slot[1] if k >= 0 and self.checkers[k].type == "mesh_attribute"]
                attrs.append(mesh_attribute_corners(sh, names[0]) if names else np.zeros((nf, 9), np.float32))
                checker_id.append(np.full(nf, len(self.tex_slots), np.int32))
                self.tex_slots.append(slot)
                albedo.append(np.zeros((nf, 3), np.float32))
            else:
                attrs.append(np.zeros((nf, 9), np.float32))
                checker_id.append(np.full(nf, -1, np.int32))
                albedo.append(np.tile(np.asarray(getattr(mat, "albedo", (0.0, 0.0, 0.0)), np.float32), (nf, 1)))
            le.append(np.tile(sh.emitter if sh.emitter is not None else np.zeros(3, np.float32), (nf, 1)))
            if sh.emitter is not None and np.any(sh.emitter > 0):
                emitter_shapes.append(i)
        tri = np.concatenate(tris).astype(np.float32)  # (F, 3, 3)
        self.num_triangles = len(tri)
        self.v0 = np.ascontiguousarray(tri[:, 0])
        self.e1 = np.ascontiguousarray(tri[:, 1] - tri[:, 0])
        self.e2 = np.ascontiguousarray(tri[:, 2] - tri[:, 0])
        cross = np.cross(self.e1.astype(np.float64), self.e2.astype(np.float64))
        area = 0.5 * np.linalg.norm(cross, axis=1)
        n64 = cross / (2 * area[:, None])
        self.normal = n64.astype(np.float32)
        self.tan_s, self.tan_t = coordinate_frames(self.normal)
        self.sh_s, self.sh_t = shading_frames(n64, self.e1, self.e2, np.concatenate(uvs))
        self.shape_of = np.concatenate(shape_of)
        # smooth shading: per-triangle corner normals where a mesh has them
        self.smooth_tri = np.concatenate(smooth_tri)
        self.smooth = bool(self.smooth_tri.any())
        self.vnormal = np.ascontiguousarray(np.concatenate(vnormals), dtype=np.float32)
        self.uv = np.concatenate(uvs).astype(np.float32)
        self.albedo = np.concatenate(albedo)
        self.checker_id = np.concatenate(checker_id)
        self.has_checker = bool(self.checkers)
        self.attr = np.ascontiguousarray(np.concatenate(attrs), np.float32) if self.has_checker else None
        self.opacity = np.ascontiguousarray(np.concatenate(opacity), np.float32)
        self.opacity_id = np.concatenate(opacity_id)
        self.has_mask = bool(np.any(self.opacity < 1) or self.opacity_textures)
        self.frame_kind = np.concatenate(frame_kind)
        self.frame_id = np.concatenate(frame_id)
        self.perturbed = bool(self.frame_maps)
        if self.perturbed:
            self.dpdu, self.dpdv = uv_partials(self.e1, self.e2, self.normal, self.uv, np.concatenate(has_uv))
        else:
            self.dpdu = self.dpdv = np.zeros((0, 3), np.float32)
        self.le = np.concatenate(le).astype(np.float32)
        self.mat_type = np.concatenate(mtype)
        mparam = np.concatenate(mparam).astype(np.float32)
        one_sided = bool(np.any(mparam[:, P_ONE_SIDED] != 0))
        if blend_rows:
            # each blend's two children as rows after the triangles' (their parameters,
            # albedo in columns 12-14, material code in 15: kernels.blend_child_eval); a
            # blend triangle's column 0 becomes the index of its first child row
            children = []
            for codes, params, albedos in blend_rows:
                for code, prm, alb in zip(codes, params, albedos):
                    row = np.array(prm, np.float32)
                    row[12:15], row[15] = alb, code
                    children.append(row)
            blend = self.mat_type == BLEND_CODE
            mparam[blend, 0] = len(mparam) + 2 * mparam[blend, 0]
            mparam = np.concatenate([mparam, np.asarray(children, np.float32)])
        self.mat_param = np.ascontiguousarray(mparam, dtype=np.float32)
        self.rough_table = np.ascontiguousarray(
            [t for _, t in sorted(rough_rows.values(), key=lambda r: r[0])] or np.zeros((1, ROUGH_TABLE_RES)),
            np.float32,
        )
        # emitters, in the order the light choice indexes them: area shapes, point
        # lights, the environment
        self.num_area = len(emitter_shapes)
        # projectors' and spots' bitmaps, one row each of the light-texture tables
        self.light_textures = [p.texture for p in scene.point_lights if getattr(p, "texture", None) is not None]
        rows, k = [], 0
        for p in scene.point_lights:
            textured = getattr(p, "texture", None) is not None
            rows.append(delta_light_row(p, k if textured else -1))
            k += textured
        self.point_table = np.ascontiguousarray(rows or np.zeros((0, DELTA_LIGHT_COLS)), np.float32)
        from .textures import TextureTables

        self.light_tex = TextureTables.pack(self.light_textures)
        self.has_light_textures = any(p.type == "projector" for p in scene.point_lights) or bool(self.light_textures)
        self.env = EnvironmentTables(scene.environment)
        self.num_emitters = self.num_area + len(self.point_table) + (scene.environment is not None)
        self.is_emitter = np.isin(self.shape_of, emitter_shapes) & np.any(self.le > 0, axis=1)

        # Emitter sampling: uniform choice of the emitter (as Mitsuba's Scene::sample_emitter),
        # then a triangle in proportion to its area, then a uniform point on it; the area
        # density over the chosen shape is 1 / A_shape.  light_cdf holds emitter e's
        # normalized cumulative triangle areas shifted by e, so u * num_emitters finds both
        # the emitter (integer part) and the triangle (fraction, reused) in one search.
        self.pdf_area = np.zeros(self.num_triangles, np.float32)
        cdfs, ids, starts, ends = [], [], [], []
        offset = 0
        for e, i in enumerate(emitter_shapes):
            t_ids = np.nonzero(self.shape_of == i)[0]
            a = area[t_ids]
            total = a.sum()
            self.pdf_area[t_ids] = 1.0 / (self.num_emitters * total)
            c = np.cumsum(a) / total
            c[-1] = 1.0
            cdfs.append(e + c)
            ids.append(t_ids)
            starts.append(offset)
            offset += len(t_ids)
            ends.append(offset)
        self.light_cdf = np.concatenate(cdfs) if cdfs else np.zeros(0)
        self.light_tri = np.concatenate(ids).astype(np.int32) if ids else np.zeros(0, np.int32)
        self.light_start = np.asarray(starts, np.int64)
        self.light_end = np.asarray(ends, np.int64)

        self.embree = rtcs.EmbreeScene(robust=EMBREE_ROBUST)
        TriangleMesh(self.embree, tri)
        # commit the BVH now (embreex commits on the first run call, which is not
        # thread-safe): a cached SceneData is shared by concurrent renders
        self.embree.run(np.zeros((1, 3), np.float32), np.float32([[0, 0, 1]]))

        # per-triangle (F, k) tables read by the kernels; v0 also in float64 for the
        # kernels' Moeller-Trumbore distance
        self.v0_f64 = self.v0.astype(np.float64)
        # planes n . x = d of the triangles in float64 (hit distances of untextured hits)
        self.plane = np.ascontiguousarray(
            np.concatenate([n64, np.einsum("ij,ij->i", n64, self.v0_f64)[:, None]], axis=1)
        )
        self.le_rows = np.ascontiguousarray(self.le)
        lt = self.light_tri
        # per light triangle: v0, e1, e2, normal, area density, radiance (L, 16)
        self.light_table = np.ascontiguousarray(
            np.concatenate(
                [self.v0[lt], self.e1[lt], self.e2[lt], self.normal[lt], self.pdf_area[lt][:, None], self.le[lt]],
                axis=1,
            ),
            dtype=np.float32,
        )
        self.light_cdf = np.ascontiguousarray(self.light_cdf, np.float64)
        # per light triangle: its corners' normals and 1 where its mesh is smooth (the
        # interpolated normal decides the side it emits to, as in Mitsuba)
        self.light_vnormal = np.ascontiguousarray(
            np.concatenate([self.vnormal[lt], self.smooth_tri[lt, None]], axis=1), np.float32
        )
        self.smooth_lights = bool(np.any(self.smooth_tri[lt]))
        self.tables = SceneTables(
            v0_f64=self.v0_f64,
            e1=self.e1,
            e2=self.e2,
            plane=self.plane,
            normal=self.normal,
            tan_s=self.tan_s,
            tan_t=self.tan_t,
            sh_s=self.sh_s,
            sh_t=self.sh_t,
            albedo=self.albedo,
            is_emitter=self.is_emitter,
            le=self.le_rows,
            pdf_area=self.pdf_area,
            light_cdf=self.light_cdf,
            light_start=self.light_start,
            light_end=self.light_end,
            light_table=self.light_table,
            num_emitters=int(self.num_emitters),
            textured=bool(self.has_checker or self.opacity_textures or self.perturbed),
            has_mask=self.has_mask,
            opacity=self.opacity,
            mat_type=self.mat_type,
            mat_param=self.mat_param,
            rough_table=self.rough_table,
            num_area=int(self.num_area),
            point_table=self.point_table,
            env_kind=self.env.kind,
            env_rgb=self.env.rgb,
            env_data=self.env.data,
            env_rot=self.env.rot,
            env_cdf_rows=self.env.cdf_rows,
            env_cdf_cols=self.env.cdf_cols,
            env_pdf=self.env.pdf,
            smooth=self.smooth,
            smooth_tri=self.smooth_tri,
            vnormal=self.vnormal,
            materials=int(np.bitwise_or.reduce(np.left_shift(1, np.unique(self.mat_type)))),
            one_sided=one_sided,
            perturbed=self.perturbed,
            smooth_lights=self.smooth_lights,
            light_vnormal=self.light_vnormal,
            frame_kind=self.frame_kind,
            dpdu=self.dpdu,
            dpdv=self.dpdv,
            light_textures=self.has_light_textures,
            light_tex_p64=self.light_tex.p64,
            light_tex_shape=self.light_tex.shape,
            light_texels=self.light_tex.texels,
            textured_alpha=any(slot[0] == SLOT_PAIR for slot in self.tex_slots),
        )
        # shared by renders (scene cache): read-only from here on
        for a in (
            self.v0,
            self.e1,
            self.e2,
            self.normal,
            self.tan_s,
            self.tan_t,
            self.sh_s,
            self.sh_t,
            self.albedo,
            self.le,
            self.le_rows,
            self.pdf_area,
            self.is_emitter,
            self.light_table,
            self.light_cdf,
            self.light_start,
            self.light_end,
            self.v0_f64,
            self.plane,
            self.uv,
            self.checker_id,
            self.light_tri,
            self.mat_type,
            self.mat_param,
            self.rough_table,
            self.point_table,
            self.smooth_tri,
            self.vnormal,
            self.frame_kind,
            self.frame_id,
            self.dpdu,
            self.dpdv,
            self.light_vnormal,
        ):
            a.flags.writeable = False

    def reaches_near_clip(self, camera) -> bool:
        """Whether any triangle comes nearer to ``camera`` than its near-clip plane.

        Camera rays start at camera-space depth ``near_clip`` (Mitsuba's sensors); a
        triangle can only be hit before that plane if one of its vertices has a smaller
        depth (a triangle's depth range is its vertices').  Cached per camera pose.
        """
        fwd = camera.frame()[:, 2]
        key = (tuple(camera.origin), tuple(fwd), float(camera.near_clip))
        cache = self.__dict__.setdefault("_near_cache", {})
        if key not in cache:
            z0 = (self.v0.astype(np.float64) - np.asarray(camera.origin, np.float64)) @ fwd
            zmin = np.minimum(z0, np.minimum(z0 + self.e1 @ fwd, z0 + self.e2 @ fwd))
            cache[key] = bool(len(zmin)) and float(zmin.min()) < camera.near_clip
        return cache[key]

    def near_clip_triangles(self, camera):
        """The triangles a camera ray of ``camera`` could hit before its near-clip plane:
        bool (F,), or None where there are none (cached per camera pose and lens).

        A triangle qualifies if it reaches nearer than the plane (:meth:`reaches_near_clip`'s
        test) and its plane passes within twice ``R = r + near_clip / cos_min`` of the
        camera origin: a ray starts within the aperture radius ``r`` of the origin (0 for a
        pinhole) and a hit before the plane lies within ``near_clip / d_z`` of its start,
        ``d_z >= cos_min`` the smallest forward component of a camera ray's direction (film
        corner, widened by the aperture).  The rays on every other triangle are far past the
        plane, so :meth:`clip_camera_rays` skips them and restarts the same rays: the
        factor 2 dwarfs float rounding of the distances.
        """
        if not self.reaches_near_clip(camera):
            return None
        fwd = camera.frame()[:, 2]
        key = (tuple(camera.origin), tuple(fwd), float(camera.near_clip), camera.x_fov(), camera.width, camera.height)
        lens = camera.has_lens
        key += (float(camera.aperture_radius), float(camera.focus_distance)) if lens else ()
        cache = self.__dict__.setdefault("_near_tri_cache", {})
        if key not in cache:
            tx = np.tan(np.radians(camera.x_fov()) / 2)
            lateral = np.hypot(tx, tx / (camera.width / camera.height))  # film corner, z = 1
            r = float(camera.aperture_radius) if lens else 0.0
            if lens and camera.focus_distance > 0:
                lateral += r / float(camera.focus_distance)
            elif lens:
                lateral = np.inf
            reach = r + float(camera.near_clip) * np.sqrt(1.0 + lateral**2)
            o = np.asarray(camera.origin, np.float64)
            zmin_ok = self._near_depths(camera) < camera.near_clip
            plane_dist = np.abs(self.plane[:, :3] @ o - self.plane[:, 3])
            tris = zmin_ok & ~(plane_dist > 2 * reach)
            cache[key] = tris if tris.any() else None
        return cache[key]

    def _near_depths(self, camera) -> np.ndarray:
        """Each triangle's smallest camera-space depth (its vertices')."""
        fwd = camera.frame()[:, 2]
        z0 = (self.v0.astype(np.float64) - np.asarray(camera.origin, np.float64)) @ fwd
        return np.minimum(z0, np.minimum(z0 + self.e1 @ fwd, z0 + self.e2 @ fwd))

    def clip_camera_rays(self, camera, ps, prim, stats, tris=None):
        """Mitsuba's near clip: camera rays whose closest hit lies before the plane
        ``z = near_clip`` (camera space) start again on that plane (``o + d near_clip / d_z``,
        as ``perspective.cpp`` / ``thinlens.cpp`` start every ray); ``prim`` updated in place.
        ``tris`` (:meth:`near_clip_triangles`): only rays on these triangles are tested."""
        hit = np.flatnonzero(prim >= 0)
        if tris is not None:
            hit = hit[tris[prim[hit]]]
        if not len(hit):
            return prim
        d = ps.D[hit].astype(np.float64)
        near_t = camera.near_clip / (d @ camera.frame()[:, 2])
        pl = self.plane[prim[hit]]
        t = (pl[:, 3] - np.einsum("ij,ij->i", pl[:, :3], ps.O[hit])) / np.einsum("ij,ij->i", pl[:, :3], d)
        close = hit[t < near_t]
        if len(close):
            ps.O[close] += ps.D[close] * near_t[t < near_t, None].astype(np.float32)
            prim[close] = self.intersect(ps.O[close], ps.D[close], stats)
        return prim

    def reaches_far_clip(self, camera) -> bool:
        """Whether any triangle reaches beyond ``camera``'s far-clip plane (cached per pose)."""
        fwd = camera.frame()[:, 2]
        key = (tuple(camera.origin), tuple(fwd), float(camera.far_clip))
        cache = self.__dict__.setdefault("_far_cache", {})
        if key not in cache:
            z0 = (self.v0.astype(np.float64) - np.asarray(camera.origin, np.float64)) @ fwd
            zmax = np.maximum(z0, np.maximum(z0 + self.e1 @ fwd, z0 + self.e2 @ fwd))
            cache[key] = bool(len(zmax)) and float(zmax.max()) > camera.far_clip
        return cache[key]

    def far_clip_camera_rays(self, camera, ps, prim):
        """Mitsuba's far clip: a camera ray ends on the plane ``z = far_clip`` (camera
        space; ``maxt = (far_clip - near_clip) / d_z`` from the near plane in
        ``perspective.cpp`` / ``thinlens.cpp``), so a closest hit beyond it is a miss;
        ``prim`` updated in place."""
        hit = np.flatnonzero(prim >= 0)
        if not len(hit):
            return prim
        d = ps.D[hit].astype(np.float64)
        o = ps.O[hit].astype(np.float64)
        pl = self.plane[prim[hit]]
        t = (pl[:, 3] - np.einsum("ij,ij->i", pl[:, :3], o)) / np.einsum("ij,ij->i", pl[:, :3], d)
        fwd = camera.frame()[:, 2]
        depth = (o + d * t[:, None] - np.asarray(camera.origin, np.float64)) @ fwd
        prim[hit[depth > camera.far_clip]] = -1
        return prim

    # -- Embree calls (timed: the benchmark reports the share of wall time inside them)
    def intersect(self, o, d, stats):
        """Triangle ids (int32, -1: miss) of the closest hits of (N, 3) float32 rays."""
        t0, c0 = time.perf_counter(), time.thread_time()
        r = self.embree.run(o, d)
        stats.count(len(o), time.perf_counter() - t0, time.thread_time() - c0)
        if stats.record_budget > 0:
            stats.record("INTERSECT", o, d, None)
        return r

    def occluded(self, o, d, tfar, stats):
        """Embree's occlusion result (-1: unoccluded) of (N, 3) float32 rays of lengths ``tfar``."""
        t0, c0 = time.perf_counter(), time.thread_time()
        r = self.embree.run(o, d, dists=tfar, query="OCCLUDED")
        stats.count(len(o), time.perf_counter() - t0, time.thread_time() - c0)
        if stats.record_budget > 0:
            stats.record("OCCLUDED", o, d, tfar)
        return r

    def texture_opacity(self, tri, bu, bv):
        """Opacity (N,) float32 at hits: the mask's texture luminance (Mitsuba's eval_1) or constant."""
        op = np.take(self.opacity, tri)
        oid = np.take(self.opacity_id, tri)
        for k, tex in enumerate(self.opacity_textures):
            m = np.flatnonzero(oid == k)
            if len(m):
                uvt = self.uv[tri[m]]
                a, b = bu[m][:, None], bv[m][:, None]
                uv = uvt[:, 0] * (1 - a - b) + uvt[:, 1] * a + uvt[:, 2] * b
                rgb = tex.eval(uv)
                op[m] = (
                    rgb[:, 0] * np.float32(0.212671)
                    + rgb[:, 1] * np.float32(0.715160)
                    + rgb[:, 2] * np.float32(0.072169)
                )
        return op

    def texture_frame(self, tri, bu, bv):
        """(N, 3) float32 at hits for :func:`kernels.perturbed_frame`: a normal map's raw RGB
        (or its constant), a bump map's height gradient ``scale * (d/du, d/dv)`` of the
        bilinear interpolant's luminance (Mitsuba's ``eval_1_grad``); zeros elsewhere."""
        out = np.zeros((len(tri), 3), np.float32)
        fid = np.take(self.frame_id, tri)
        for k, mat in enumerate(self.frame_maps):
            m = np.flatnonzero(fid == k)
            if not len(m):
                continue
            tex = mat.normalmap if mat.type == "normalmap" else mat.height
            if tex is None:
                out[m] = np.asarray(mat.value, np.float32)
                continue
            uvt = self.uv[tri[m]]
            a, b = bu[m][:, None], bv[m][:, None]
            uv = uvt[:, 0] * (1 - a - b) + uvt[:, 1] * a + uvt[:, 2] * b
            if mat.type == "normalmap":
                out[m] = tex.eval(uv)
            else:
                out[m, :2] = np.float32(mat.scale) * height_gradient(tex, uv)
        return out

    def texture_albedo(self, tri, bu, bv):
        """Albedo (N, 3) float32 at hits (triangle, barycentrics), textures evaluated
        (compiled: :func:`.textures.texture_albedo`)."""
        from .textures import texture_albedo

        return texture_albedo(self, tri, bu, bv)


#: columns of ``SceneTables.mat_param``
MAT_PARAMS = 16


def mesh_attribute_corners(shape, name: str) -> np.ndarray:
    """(F, 9) float32: each triangle's three corner values (RGB; one channel repeated)
    of the shape's mesh attribute ``name`` (a ``face_*`` attribute: the face's value at
    every corner), for :func:`.textures.texture_albedo_kernel`."""
    a = np.asarray((shape.attributes or {})[name], np.float32)
    a = np.repeat(a, 3, axis=1) if a.shape[1] == 1 else a
    if name.startswith("face_"):
        return np.ascontiguousarray(np.tile(a, (1, 3)), np.float32)
    return np.ascontiguousarray(a[shape.faces].reshape(len(shape.faces), 9), np.float32)


#: entries of a roughplastic's external-transmittance table (Mitsuba's MI_ROUGH_TRANSMITTANCE_RES)
ROUGH_TABLE_RES = 64


@functools.lru_cache(maxsize=64)
def rough_coating_terms(dist: int, alpha: float, eta: float) -> tuple[np.ndarray, float]:
    """(external transmittance (ROUGH_TABLE_RES,) over cos theta_i in [0, 1], internal
    diffuse reflectance) of a rough dielectric coating, as Mitsuba's roughplastic
    precomputes them: Gauss-Legendre over the visible normals (32^2 nodes where the
    relative IOR exceeds 1, else 128^2), the reflectance cosine-weighted over the same
    64 directions."""
    from . import kernels as K

    f32 = np.float32
    mu = np.maximum(f32(1e-6), np.linspace(0, 1, ROUGH_TABLE_RES, dtype=f32)).astype(f32)

    def rule(e):
        x, w = np.polynomial.legendre.leggauss(32 if e > 1 else 128)
        return x.astype(f32), w.astype(f32)

    a, e = f32(max(alpha, 1e-4)), f32(eta)
    table = K.rough_interface_integrals(dist, a, e, mu, *rule(e), True)
    inv = f32(1) / e
    refl = K.rough_interface_integrals(dist, a, inv, mu, *rule(inv), False)
    return table, float(np.mean(refl * mu, dtype=f32) * f32(2))


#: columns of ``SceneTables.point_table``
DELTA_LIGHT_COLS = 27


def delta_light_row(light, texture: int = -1) -> list[float]:
    """A delta light as a kernel row: position (0-2), intensity (3-5), kind (6: 0 point,
    1 spot, 2 directional, 3 projector); a spot's unit axis (7-9), cos(cutoff) and
    cos(beam width) (10, 11), the cutoff in radians and 1 / (cutoff - beam width) (12,
    13), in float32 as Mitsuba's spot precomputes them; a directional light's travel
    direction in 0-2 and irradiance in 3-5.  A textured spot or a projector adds its
    frame's axes (14-22, ``constants.DL_FRAME``), its bitmap's row ``texture`` of the
    light textures (23), the spot's tan(cutoff) or the projector's cot(fov / 2) (24), the
    projector's aspect (25) and pi * scale (26); ``texture`` -1: none (a projector's
    constant irradiance is in 3-5)."""
    f32 = np.float32
    zeros = [0.0] * (DELTA_LIGHT_COLS - 7)
    if light.type == "point":
        return [*light.position, *light.intensity, 0.0, *zeros]
    if light.type == "directional":
        return [*light.direction, *light.irradiance, 2.0, *zeros]
    if light.type == "projector":
        r = np.asarray(light.to_world, np.float64)
        half = f32(light.fov) * f32(np.pi / 360)
        return [
            *light.position,
            *(light.irradiance if light.texture is None else (1.0, 1.0, 1.0)),
            3.0,
            *[0.0] * 7,
            *r[:, 0],
            *r[:, 1],
            *r[:, 2],
            float(texture),
            float(f32(1) / np.tan(half, dtype=f32)),
            float(f32(light.aspect())),
            float(f32(np.pi) * f32(light.scale)),
        ]
    cutoff = f32(light.cutoff_angle) * f32(np.pi / 180)
    beam = f32(light.beam_width) * f32(np.pi / 180)
    row = [
        *light.position,
        *light.intensity,
        1.0,
        *light.direction,
        float(np.cos(cutoff, dtype=f32)),
        float(np.cos(beam, dtype=f32)),
        float(cutoff),
        float(f32(1) / (cutoff - beam)),
    ]
    if getattr(light, "texture", None) is None:
        return row + [0.0] * 9 + [-1.0, 0.0, 0.0, 0.0]
    fr = light.frame()
    return row + [*fr[:, 0], *fr[:, 1], *fr[:, 2], float(texture), float(np.tan(cutoff, dtype=f32)), 0.0, 0.0]


def material_row(material, rough_rows: dict | None = None, blend_rows: list | None = None) -> tuple[int, np.ndarray]:
    """(kernel material code, float32 (MAT_PARAMS,) parameters) of a scene material.

    Parameters: conductors ``eta`` (0-2), ``k`` (3-5); rough conductors also
    ``alpha_u`` (6), ``alpha_v`` (7), the distribution (8: constants.MF_GGX or
    MF_BECKMANN) and 1 where all normals are sampled instead of the visible ones (9);
    the dielectric its relative IOR ``int_ior / ext_ior`` (0); diffuse materials none
    (albedo and textures have their own tables); column ``constants.P_ONE_SIDED`` (15)
    is 1 for a one-sided opaque material.  Roughness is clamped to >= 1e-4 as
    Mitsuba's microfacet distribution clamps it; a textured roughness leaves its
    columns 0 and sets ``constants.P_ROUGHCONDUCTOR_TEXTURED`` (10) /
    ``P_ROUGHDIELECTRIC_TEXTURED`` (11): the kernel reads it per hit from the texture
    slot (clamped there).  A blend of two diffuse children is a diffuse material (its
    blended albedo in the albedo table or a texture slot); another blend appends its
    children's codes, parameters and albedos to ``blend_rows`` (rows of
    ``SceneTables.mat_param`` after the triangles') and its columns are those
    :mod:`.kernels` describes above ``blend_child_eval``.
    """
    from harness.scenes.spec import value_mean

    from . import constants as C

    p = np.zeros(MAT_PARAMS, np.float32)
    kind = material.type
    if getattr(material, "one_sided", False):  # black from the back (kernels.shade)
        p[C.P_ONE_SIDED] = 1.0
    if kind in ("diffuse", "checkerboard", "bitmap", "mesh_attribute") or (
        kind == "blendbsdf" and material.diffuse_only
    ):
        # a blendbsdf of two diffuse children (spec.Blend): a diffuse of the blended albedo
        return C.MAT_DIFFUSE, p
    if kind == "blendbsdf":
        from harness.scenes.spec import is_texture

        rows = [] if blend_rows is None else blend_rows
        children = (material.bsdf_0, material.bsdf_1)
        got = [material_row(c, rough_rows) for c in children]
        albedo = [np.asarray(getattr(c, "albedo", (0.0, 0.0, 0.0)), np.float32) for c in children]
        p[0] = len(rows)
        rows.append(([g[0] for g in got], [g[1] for g in got], albedo))
        if is_texture(material.weight):
            p[2] = 1.0
        else:
            p[1] = material.weight
        # Mitsuba's shading frame where a child is anisotropic; light samples where a
        # child has a smooth lobe (all but the smooth conductor)
        p[3] = float(any(g[0] == C.MAT_ROUGH_CONDUCTOR and g[1][6] != g[1][7] for g in got))
        p[4] = float(any(g[0] != C.MAT_CONDUCTOR for g in got))
        return C.MAT_BLEND, p
    if kind in ("conductor", "roughconductor"):
        p[0:3], p[3:6] = material.eta, material.k
        if kind == "roughconductor":
            if material.textured:  # per hit from the texture slot (kernels.shade)
                p[C.P_ROUGHCONDUCTOR_TEXTURED] = 1.0
            else:
                p[6] = max(material.alpha_u, 1e-4)
                p[7] = max(material.alpha if material.alpha_v is None else material.alpha_v, 1e-4)
            p[8] = C.MF_BECKMANN if material.distribution == "beckmann" else C.MF_GGX
            p[9] = 0.0 if material.sample_visible else 1.0
            return C.MAT_ROUGH_CONDUCTOR, p
        return C.MAT_CONDUCTOR, p
    if kind == "dielectric":
        p[0] = material.int_ior / material.ext_ior
        return C.MAT_DIELECTRIC, p
    if kind in ("roughdielectric", "thindielectric"):
        p[0] = np.float32(material.int_ior) / np.float32(material.ext_ior)
        p[5:8] = material.specular_reflectance
        p[8:11] = material.specular_transmittance
        if kind == "thindielectric":
            return C.MAT_THIN_DIELECTRIC, p
        if material.textured:  # per hit from the texture slot (kernels.shade)
            p[C.P_ROUGHDIELECTRIC_TEXTURED] = 1.0
        else:
            p[1] = max(material.alpha, 1e-4)
            p[2] = max(material.alpha if material.alpha_v is None else material.alpha_v, 1e-4)
        p[3] = C.MF_BECKMANN if material.distribution == "beckmann" else C.MF_GGX
        p[4] = 0.0 if material.sample_visible else 1.0
        return C.MAT_ROUGH_DIELECTRIC, p
    if kind in ("plastic", "roughplastic"):
        f32 = np.float32
        eta = f32(material.int_ior) / f32(material.ext_ior)
        p[0] = eta
        p[1] = f32(1) / (eta * eta)
        d_mean = value_mean(material.diffuse_reflectance)  # a texture's Mitsuba mean()
        s_mean = np.mean(np.asarray(material.specular_reflectance, f32), dtype=f32)
        p[3] = s_mean / (d_mean + s_mean)
        p[4] = 1.0 if material.nonlinear else 0.0
        p[5:8] = material.specular_reflectance
        if kind == "plastic":
            p[2] = fresnel_diffuse_reflectance(f32(1) / eta)
            return C.MAT_PLASTIC, p
        dist = C.MF_BECKMANN if material.distribution == "beckmann" else C.MF_GGX
        p[8] = max(material.alpha, 1e-4)
        p[9] = dist
        p[10] = 0.0 if material.sample_visible else 1.0
        table, p[2] = rough_coating_terms(dist, float(p[8]), float(eta))
        rows = {} if rough_rows is None else rough_rows
        key = (dist, float(p[8]), float(eta))
        if key not in rows:
            rows[key] = (len(rows), table)
        p[11] = rows[key][0]
        return C.MAT_ROUGH_PLASTIC, p
    raise ValueError(f"embree tracer: unsupported material {kind!r}")


def fresnel_diffuse_reflectance(eta: float) -> float:
    """Hemispherical average of the dielectric Fresnel reflectance at relative IOR ``eta``
    (Mitsuba's fresnel_diffuse_reflectance: the fits of Egan and Hilgeman 1973 for
    eta < 1 and of d'Eon and Irving 2011 otherwise), in float32."""
    f32 = np.float32
    eta = f32(eta)
    inv = f32(1) / eta
    if eta < 1:
        return float(f32(0.0636) * inv + (eta * (eta * f32(-1.4399) + f32(0.7099)) + f32(0.6681)))
    c = [f32(x) for x in (0.919317, -3.4793, 6.75335, -7.80989, 4.98554, -1.36881)]
    r = c[-1]
    for x in c[-2::-1]:
        r = r * inv + x
    return float(r)


class EnvironmentTables:
    """The environment emitter as kernel tables, and its importance-sampling distribution.

    ``kind``: 0 none, 1 ``constant`` (``rgb``; NEE samples the sphere uniformly), 2
    ``envmap`` (``data`` (H, W, 3) float32 times its scale, ``rot`` its rotation).
    The envmap's NEE picks a cell of the (u, t) grid (W x H equal cells) with
    probability proportional to the largest texel value of the 3 x 3 texels around it
    (every texel a bilinear lookup in that cell can reach) times ``sin(theta)`` at
    the cell center, then a uniform point in the cell: a density over directions of
    ``pdf_cell W H / (2 pi^2 sin theta)``, positive wherever the radiance is, so the
    estimator is unbiased whatever the image.  ``cdf_rows`` (H,) / ``cdf_cols`` (H, W)
    are the marginal and conditional CDFs, ``pdf`` (H, W) the cells' ``pdf_cell W H``.
    """

    def __init__(self, env):
        self.kind = 0
        self.rgb = np.zeros(3, np.float32)
        self.data = np.zeros((1, 1, 3), np.float32)
        self.rot = np.eye(3, dtype=np.float32)
        self.cdf_rows = np.ones(1)
        self.cdf_cols = np.ones((1, 1))
        self.pdf = np.ones((1, 1), np.float32)
        if env is None:
            return
        if env.type == "constant":
            self.kind = 1
            self.rgb = np.asarray(env.radiance, np.float32)
            return
        self.kind = 2
        data = np.asarray(env.data, np.float64) * env.scale
        self.data = np.ascontiguousarray(data, np.float32)
        self.rot = np.ascontiguousarray(env.to_world, np.float32)
        h, w = data.shape[:2]
        peak = data.max(axis=2)
        pad = np.pad(peak, ((1, 1), (0, 0)), mode="edge")
        pad = np.concatenate([pad[:, -1:], pad, pad[:, :1]], axis=1)  # columns wrap
        near = np.max([pad[1 + dy : 1 + dy + h, 1 + dx : 1 + dx + w] for dy in (-1, 0, 1) for dx in (-1, 0, 1)], axis=0)
        sin_t = np.sin(np.pi * (np.arange(h) + 0.5) / h)[:, None]
        weight = near * sin_t
        total = weight.sum()
        if not total > 0:
            weight = np.broadcast_to(sin_t, (h, w)).copy()  # black map: any positive density
            total = weight.sum()
        p_cell = weight / total
        rows = p_cell.sum(axis=1)
        self.cdf_rows = np.cumsum(rows)
        self.cdf_rows[-1] = 1.0
        with np.errstate(invalid="ignore", divide="ignore"):
            cols = np.cumsum(p_cell, axis=1) / rows[:, None]
        cols[~np.isfinite(cols)] = 1.0
        cols[:, -1] = 1.0
        self.cdf_cols = np.ascontiguousarray(cols)
        self.pdf = np.ascontiguousarray(p_cell * (w * h), np.float32)
        for a in (self.data, self.rot, self.cdf_rows, self.cdf_cols, self.pdf):
            a.flags.writeable = False


class RayStats:
    """Per-render counters of the Embree calls (chunks run on several threads: locked)."""

    def __init__(self, record_budget: int = 0):
        self._lock = threading.Lock()
        self.ray_count = 0
        self.embree_seconds = 0.0
        self.embree_cpu_seconds = 0.0
        # benchmarks set a ray budget to keep copies of the traced batches for replay
        self.record_budget = record_budget
        self.recorded: list[tuple] = []

    def count(self, rays, seconds, cpu_seconds):
        with self._lock:
            self.ray_count += rays
            self.embree_seconds += seconds
            self.embree_cpu_seconds += cpu_seconds

    def record(self, query, o, d, tfar):
        with self._lock:
            n = min(len(o), self.record_budget)
            self.record_budget -= n
            self.recorded.append(
                (query, o[:n].copy(), d[:n].copy(), None if tfar is None else np.array(tfar[:n], np.float32))
            )


_SCENE_CACHE: OrderedDict = OrderedDict()
_SCENE_CACHE_LOCK = threading.Lock()
SCENE_CACHE_SIZE = 4


def scene_data(scene, key: str | None = None) -> SceneData:
    """The :class:`SceneData` of ``scene``, built once per content hash in this process.

    The harness renders one scene hundreds of times; the BVH and tables are read-only
    after construction, so renders (also concurrent ones) share them.  A small LRU
    (``SCENE_CACHE_SIZE`` scenes) bounds the memory.
    """
    key = scene.content_hash() if key is None else key
    with _SCENE_CACHE_LOCK:
        sd = _SCENE_CACHE.get(key)
        if sd is not None:
            _SCENE_CACHE.move_to_end(key)
            return sd
        sd = SceneData(scene)
        _SCENE_CACHE[key] = sd
        while len(_SCENE_CACHE) > SCENE_CACHE_SIZE:
            _SCENE_CACHE.popitem(last=False)
        return sd


def camera_constants(camera) -> np.ndarray:
    """(4, 4) float32 for :func:`kernels.init_paths`: row 0 the film-to-camera scale and
    offset (c_x, s_x, c_y, s_y), rows 1-3 the camera frame (columns left, up, forward)."""
    w, h = camera.width, camera.height
    out = np.zeros((4, 4), np.float32)
    if camera.kind == "orthographic":
        # camera-space offsets of the ray origin: x = s_x (1 - 2 p_x), y = s_y (1 - 2 p_y) / aspect
        sx, sy = camera.ortho_scale
        out[0] = [sx, 2 * sx / w, sy / (w / h), 2 * sy / (w / h) / h]
        out[1:, :3] = camera.frame()
        return out
    tx = np.tan(np.radians(camera.x_fov()) / 2)
    out[0] = [tx, 2 * tx / w, tx / (w / h), 2 * tx / (w / h) / h]
    out[1:, :3] = camera.frame()
    return out


_WORKSPACE = threading.local()


def _workspace(n: int) -> tuple[PathState, ShadowRays]:
    """This thread's path state for ``n`` paths, reused from chunk to chunk.

    Fresh arrays per chunk cost a page fault per 4 kB on first touch (~4% of the
    render); a thread keeps one set, grown when a larger chunk comes.
    """
    ws = getattr(_WORKSPACE, "state", None)
    if ws is None or len(ws[0].pixel) < n:
        ws = allocate(n)
        _WORKSPACE.state = ws
    return head(ws[0], n), head(ws[1], n)


def trace_chunk(sd: SceneData, camera, integrator, sampler, pixel, index, stats: RayStats | None = None):
    """Radiance (N, 3) float32 of the paths (pixel, index); NaN/Inf left in place.

    Path state is kept as (N, 3) arrays (Embree's ray layout) and compacted after
    every Embree call by the kernels of :mod:`.kernels`, so work is proportional to
    the live paths.  A bounce is: Embree closest hits, :func:`kernels.hits` (retire
    misses, emitted radiance), the sampler's values for the bounce's dimensions,
    :func:`kernels.shade` (light sample, next direction), Embree occlusion of the
    light samples, :func:`kernels.finish` (their contribution, Russian roulette).
    """
    from . import kernels as K

    f32 = np.float32
    stats = RayStats() if stats is None else stats
    n = len(pixel)
    out = np.zeros((n, 3), f32)
    ps, shadow = _workspace(n)
    ps.pixel[:] = pixel  # compacted in place
    ps.index[:] = index
    lens = camera.has_lens
    u = sampler.sample_dims(ps.pixel, ps.index, L.camera_dims(lens))
    K.init_paths(
        n,
        u,
        camera.width,
        camera_constants(camera),
        np.asarray(camera.origin, f32),
        np.float32(
            [
                camera.aperture_radius if lens else 0.0,
                camera.focus_distance,
                camera.near_clip if camera.kind == "orthographic" else -1.0,
            ]
        ),
        ps,
    )
    tables = sd.tables
    # Mitsuba's path integrator (valid_ray) counts a path whose every vertex passed
    # through a mask (and that met no emitter) as 0, its light samples at those
    # vertices too, unless the scene has an environment; Mitsuba's direct integrator
    # returns its sum unmasked
    direct = getattr(integrator, "type", "path") == "direct"
    ps.valid[:n] = 0 if sd.has_mask and sd.env.kind == 0 and not direct else 1
    no_tex = np.empty((0, 3), f32)
    no_op = np.empty(0, f32)
    max_depth = 2 if direct else integrator.max_depth
    rr_depth = integrator.rr_depth
    depth = 0
    live = n
    # rays that may hit before the near-clip plane (ortho rays start on it)
    near_tris = sd.near_clip_triangles(camera) if camera.kind != "orthographic" else None
    far = sd.reaches_far_clip(camera)
    while live:
        prim = sd.intersect(ps.O[:live], ps.D[:live], stats)
        if depth == 0 and near_tris is not None:
            prim = sd.clip_camera_rays(camera, ps, prim, stats, near_tris)
        if depth == 0 and far:
            prim = sd.far_clip_camera_rays(camera, ps, prim)
        m = K.hits(live, prim, depth, ps, out, tables)
        if max_depth >= 0 and depth + 1 >= max_depth:
            K.retire(m, ps, out, sd.texture_opacity(ps.tri[:m], ps.bu[:m], ps.bv[:m]) if sd.has_mask else no_op)
            break
        if not m:
            break
        if direct:
            _direct_vertex(sd, integrator, sampler, lens, m, ps, shadow, out, stats)
            break
        # one sample_dims call per bounce (samplers share per-lane work between dims);
        # Russian roulette's dimension is read only where it is used
        use_rr = depth + 1 >= rr_depth
        u = sampler.sample_dims(ps.pixel[:m], ps.index[:m], L.vertex_dims(depth, use_rr, lens))
        tex = sd.texture_albedo(ps.tri[:m], ps.bu[:m], ps.bv[:m]) if sd.has_checker else no_tex
        op = sd.texture_opacity(ps.tri[:m], ps.bu[:m], ps.bv[:m]) if sd.opacity_textures else no_op
        fr = sd.texture_frame(ps.tri[:m], ps.bu[:m], ps.bv[:m]) if sd.perturbed else None
        ns = K.shade(m, ps, u, tex, tables, shadow, op, fr)
        occ = sd.occluded(shadow.org[:ns], shadow.dir[:ns], shadow.tfar[:ns], stats) if ns else shadow.lane[:0]
        depth += 1
        live = K.finish(m, ns, occ, shadow, use_rr, u, ps, out, sd.has_mask)
    return out


def _direct_vertex(sd: SceneData, integrator, sampler, lens: bool, m: int, ps, shadow, out, stats) -> None:
    """Mitsuba's ``direct`` at the first ``m`` paths' camera hits (``spec.Integrator``).

    ``out`` holds their emitted radiance seen from the camera (``ps.acc``); this adds
    ``emitter_samples`` light samples and ``bsdf_samples`` BSDF samples, shaded in
    ``max(emitter_samples, bsdf_samples)`` rounds of one light and one BSDF sample
    each (:func:`layout.direct_offsets`), every round from the camera hit.  Mitsuba's
    weights: a light sample's mis(n_e p_l, n_b p_b) / n_e (the kernel's
    ``light_weights``; 1 for a delta light, whatever n_e), a BSDF sample's
    mis(n_b p_b, n_e p_l) / n_b (its density scaled by n_b / n_e, its throughput by
    1 / n_b; 1 / n_b after a delta lobe); with n_e = 0 a BSDF sample meets emitters
    with weight 1 / n_b, with n_b = 0 a light sample weighs 1 / n_e.  One emitter and
    one BSDF sample leave every scale 1 (no code): the estimate of ``path`` with
    ``max_depth`` 2.
    """
    from . import kernels as K

    f32 = np.float32
    tables = sd.tables
    no_op = np.empty(0, f32)
    n_e = int(getattr(integrator, "emitter_samples", 1))
    n_b = int(getattr(integrator, "bsdf_samples", 1))
    if n_e < 0 or n_b < 0 or n_e + n_b == 0:
        raise ValueError(f"direct needs emitter_samples, bsdf_samples >= 0, not both 0 (got {n_e}, {n_b})")
    light_only = n_b == 0
    if light_only:
        weights = (1.0 / n_e, 1.0)
    elif n_e:
        weights = (1.0 / n_b, n_e / n_b)
    else:
        weights = (1.0, 1.0)  # its light samples are not used
    pdf_ratio = f32(n_b / n_e) if n_e else f32(1)
    tex = sd.texture_albedo(ps.tri[:m], ps.bu[:m], ps.bv[:m]) if sd.has_checker else np.empty((0, 3), f32)
    op = sd.texture_opacity(ps.tri[:m], ps.bu[:m], ps.bv[:m]) if sd.opacity_textures else no_op
    fr = sd.texture_frame(ps.tri[:m], ps.bu[:m], ps.bv[:m]) if sd.perturbed else None
    rounds = max(n_e, n_b)
    # every round starts from the camera hits: the first adds to `out`, the others
    # gather into `part` (their paths start without the camera hit's emission)
    start = [a[:m].copy() for a in ps] if rounds > 1 else None
    part = np.zeros_like(out) if rounds > 1 else out
    for r in range(rounds):
        target = out if r == 0 else part
        if r:
            for a, saved in zip(ps, start):
                a[:m] = saved
            ps.acc[:m] = 0
            part[:] = 0
        u = sampler.sample_dims(ps.pixel[:m], ps.index[:m], L.direct_dims(r, n_e, n_b, lens))
        ns = K.shade(m, ps, u, tex, tables, shadow, op, fr, light_only, weights)
        if r >= n_e:
            ns = 0  # no light sample in this round
        if r < n_b:
            if not n_e:
                # BSDF sampling only: an emitter the BSDF sample meets counts in full
                # (as after a delta BSDF), times 1 / n_b
                ps.prev_delta[:m] = 1
            elif n_b != n_e:
                ps.prev_pdf[:m] *= pdf_ratio  # read only after a non-delta lobe
            if n_b > 1:
                ps.beta[:m] *= f32(1 / n_b)
        occ = sd.occluded(shadow.org[:ns], shadow.dir[:ns], shadow.tfar[:ns], stats) if ns else shadow.lane[:0]
        live = K.finish(m, ns, occ, shadow, False, u, ps, target, sd.has_mask)
        if r >= n_b:
            K.retire(live, ps, target, no_op)  # no BSDF sample in this round
        elif live:
            prim = sd.intersect(ps.O[:live], ps.D[:live], stats)
            hit = K.hits(live, prim, 1, ps, target, tables)
            op_hit = sd.texture_opacity(ps.tri[:hit], ps.bu[:hit], ps.bv[:hit]) if sd.has_mask else no_op
            K.retire(hit, ps, target, op_hit)
        if r:
            out += part
