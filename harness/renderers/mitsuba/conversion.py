"""Scene spec -> Mitsuba scene dict.

Meshes are built from the scene's exact vertex/face/uv arrays (and their mesh
attributes); two-sided (or, where the material says so, one-sided) diffuse (RGB,
checkerboard, bitmap or mesh_attribute texture), conductor, roughconductor (Beckmann or GGX,
anisotropic, roughness textured), plastic and roughplastic BSDFs (diffuse
reflectance textured), normal and bump maps around them, a ``blendbsdf`` of two diffuse BSDFs and the smooth, thin and rough
dielectrics (interfaces, not wrapped; rough ones' roughness textured); one-sided area, point, spot, directional,
constant and envmap emitters, spot textures and projectors; a ``perspective``, ``thinlens`` or ``orthographic``
sensor with an ``hdrfilm`` and a **box** reconstruction filter; the ``path``
integrator with the scene's ``max_depth``/``rr_depth``, or ``direct`` (its ``emitter_samples``
and ``bsdf_samples``) where the scene's integrator is.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from harness import RendererError


def _rgb(value) -> dict:
    return {"type": "rgb", "value": [float(x) for x in value]}


def _texture_bitmap(mi, data):
    """A ``mi.Bitmap`` of linear float32 RGB texels (no sRGB conversion on load)."""
    return mi.Bitmap(np.ascontiguousarray(data, dtype=np.float32), mi.Bitmap.PixelFormat.RGB)


def _microfacet(material) -> dict:
    """The microfacet keys of a rough material: distribution, roughness (numbers or
    textures), sample_visible."""
    import mitsuba as mi

    d = {"distribution": material.distribution, "sample_visible": bool(material.sample_visible)}
    if getattr(material, "alpha_v", None) is not None:
        d["alpha_u"], d["alpha_v"] = _value(mi, material.alpha, True), _value(mi, material.alpha_v, True)
    else:
        d["alpha"] = _value(mi, material.alpha, True)
    return d


def _to_uv(mi, material):
    """Mitsuba's ``to_uv`` of a texture: ``(s, t) = uv * uv_scale + uv_offset``."""
    sx, sy = (float(s) for s in material.uv_scale)
    ox, oy = (float(o) for o in getattr(material, "uv_offset", (0.0, 0.0)))
    m = mi.ScalarTransform4f().scale([sx, sy, 1.0])
    if ox or oy:
        m = mi.ScalarTransform4f().translate([ox, oy, 0.0]) @ m
    return m


def texture_dict(mi, tex, scalar: bool = False) -> dict:
    """Mitsuba texture dict of a spec texture (``checkerboard``, ``bitmap``, ``mesh_attribute``).

    ``scalar``: read with ``eval_1`` (a roughness): a checkerboard's grey colours are
    handed over as numbers (Mitsuba's uniform texture returns the number itself; an
    ``rgb`` value's ``eval_1`` is its channels' mean, which can round otherwise).
    """
    kind = tex.type
    if kind == "checkerboard":

        def color(c):
            return float(c[0]) if scalar and c[0] == c[1] == c[2] else _rgb(c)

        return {
            "type": "checkerboard",
            "color0": color(tex.color0),
            "color1": color(tex.color1),
            "to_uv": _to_uv(mi, tex),
        }
    if kind == "bitmap":
        return _bitmap_texture(mi, tex)
    if kind == "mesh_attribute":
        return {"type": "mesh_attribute", "name": tex.name, "scale": float(tex.scale)}
    raise RendererError(f"Mitsuba adapter: unsupported texture {tex!r}", allowed="checkerboard, bitmap, mesh_attribute")


def _value(mi, v, scalar: bool = False):
    """A material parameter: a texture's dict, a number (scalar) or an RGB value."""
    from harness.scenes.spec import is_texture

    if is_texture(v):
        return texture_dict(mi, v, scalar)
    return float(v) if scalar else _rgb(v)


def bsdf_dict(material) -> dict:
    """Mitsuba BSDF dict for a scene material.

    Diffuse, conductor and plastic BSDFs are wrapped in ``twosided`` (our convention)
    unless the material is ``one_sided`` (Mitsuba's bare plugin, black from the back);
    the dielectrics are two-sided interfaces by themselves.  Textures are handed over as
    in-memory bitmaps of the spec's linear texels (``raw``: Mitsuba converts nothing).
    """
    d = _bsdf_dict(material)
    if getattr(material, "one_sided", False) and d["type"] == "twosided":
        return d["bsdf"]
    return d


def _bsdf_dict(material) -> dict:
    import mitsuba as mi

    kind = getattr(material, "type", None)
    if kind == "diffuse":
        reflectance = _rgb(material.albedo)
    elif kind in ("checkerboard", "bitmap", "mesh_attribute"):
        reflectance = texture_dict(mi, material)
    elif kind == "conductor":
        return {"type": "twosided", "bsdf": {"type": "conductor", "eta": _rgb(material.eta), "k": _rgb(material.k)}}
    elif kind == "roughconductor":
        return {
            "type": "twosided",
            "bsdf": {
                "type": "roughconductor",
                **_microfacet(material),
                "eta": _rgb(material.eta),
                "k": _rgb(material.k),
            },
        }
    elif kind == "dielectric":
        return {"type": "dielectric", "int_ior": float(material.int_ior), "ext_ior": float(material.ext_ior)}
    elif kind == "mask":
        if material.opacity_texture is not None:
            opacity = _bitmap_texture(mi, material.opacity_texture)
        else:
            opacity = float(material.opacity)
        return {"type": "mask", "opacity": opacity, "bsdf": bsdf_dict(material.bsdf)}
    elif kind == "blendbsdf":
        # Mitsuba's blendbsdf takes its children in the order they are given: bsdf_0 first
        return {
            "type": "blendbsdf",
            "weight": _value(mi, material.weight, True),
            "bsdf_0": bsdf_dict(material.bsdf_0),
            "bsdf_1": bsdf_dict(material.bsdf_1),
        }
    elif kind in ("normalmap", "bumpmap"):
        # Mitsuba's twosided mirrors the frame before the map perturbs it: around the
        # map for a two-sided nested BSDF (spec.NormalMap)
        inner = {"type": kind, "bsdf": bsdf_dict(dataclasses.replace(material.bsdf, one_sided=True))}
        tex = material.normalmap if kind == "normalmap" else material.height
        if tex is None:
            inner["normalmap"] = {"type": "rawconstant", "value": [float(x) for x in material.value]}
        else:
            inner["normalmap" if kind == "normalmap" else "height"] = _bitmap_texture(mi, tex)
        if kind == "bumpmap":
            inner["scale"] = float(material.scale)
        return inner if material.one_sided else {"type": "twosided", "bsdf": inner}
    elif kind in ("thindielectric", "roughdielectric"):
        d = {
            "type": kind,
            "int_ior": float(material.int_ior),
            "ext_ior": float(material.ext_ior),
            "specular_reflectance": _rgb(material.specular_reflectance),
            "specular_transmittance": _rgb(material.specular_transmittance),
        }
        if kind == "roughdielectric":
            d.update(_microfacet(material))
        return d
    elif kind in ("plastic", "roughplastic"):
        d = {
            "type": kind,
            "diffuse_reflectance": _value(mi, material.diffuse_reflectance),
            "specular_reflectance": _rgb(material.specular_reflectance),
            "int_ior": float(material.int_ior),
            "ext_ior": float(material.ext_ior),
            "nonlinear": bool(material.nonlinear),
        }
        if kind == "roughplastic":
            d.update(_microfacet(material))
        return {"type": "twosided", "bsdf": d}
    else:
        raise RendererError(
            f"Mitsuba adapter: unsupported material {material!r}",
            allowed="diffuse, checkerboard, bitmap, conductor, roughconductor, dielectric, "
            "thindielectric, roughdielectric, plastic, roughplastic, mask, normalmap, bumpmap, blendbsdf",
        )
    return {"type": "twosided", "bsdf": {"type": "diffuse", "reflectance": reflectance}}


def _bitmap_texture(mi, t) -> dict:
    """Mitsuba's ``bitmap`` texture of a spec :class:`~harness.scenes.spec.Bitmap`
    (its texels in memory, ``raw``: Mitsuba converts nothing; its filter and wrap mode)."""
    return {
        "type": "bitmap",
        "bitmap": _texture_bitmap(mi, t.data),
        "raw": True,
        "filter_type": t.filter_type,
        "wrap_mode": t.wrap_mode,
        "to_uv": _to_uv(mi, t),
    }


def _frame_transform(mi, r, o):
    """``to_world`` with rotation ``r`` (columns: the frame's axes) and translation ``o``."""
    m = np.eye(4)
    m[:3, :3] = np.asarray(r, np.float64)
    m[:3, 3] = o
    return mi.ScalarTransform4f(m.tolist())


def emitter_dicts(mi, scene) -> dict:
    """Mitsuba dicts of the scene's point lights and environment emitter (by scene key)."""
    out = {}
    for i, p in enumerate(scene.point_lights):
        if p.type == "directional":
            out[f"point_{i:03d}"] = {
                "type": "directional",
                "direction": [float(x) for x in p.direction],
                "irradiance": _rgb(p.irradiance),
            }
        elif p.type == "spot":
            o = np.asarray(p.position, np.float64)
            d = np.asarray(p.direction, np.float64)
            up = np.eye(3)[int(np.argmin(np.abs(d)))]  # any axis not along d
            out[f"point_{i:03d}"] = {
                "type": "spot",
                "intensity": _rgb(p.intensity),
                "cutoff_angle": float(p.cutoff_angle),
                "beam_width": float(p.beam_width),
                "to_world": mi.ScalarTransform4f().look_at(origin=o.tolist(), target=(o + d).tolist(), up=up.tolist()),
            }
            if getattr(p, "texture", None) is not None:
                # the texture's orientation: the light's own frame
                out[f"point_{i:03d}"]["to_world"] = _frame_transform(mi, p.frame(), o)
                out[f"point_{i:03d}"]["texture"] = _bitmap_texture(mi, p.texture)
        elif p.type == "projector":
            out[f"point_{i:03d}"] = {
                "type": "projector",
                "fov": float(p.fov),
                "scale": float(p.scale),
                "irradiance": _rgb(p.irradiance) if p.texture is None else _bitmap_texture(mi, p.texture),
                "to_world": _frame_transform(mi, p.to_world, np.asarray(p.position, np.float64)),
            }
        else:
            out[f"point_{i:03d}"] = {
                "type": "point",
                "position": [float(x) for x in p.position],
                "intensity": _rgb(p.intensity),
            }
    env = scene.environment
    if env is not None and env.type == "constant":
        out["environment"] = {"type": "constant", "radiance": _rgb(env.radiance)}
    elif env is not None:
        m = np.eye(4)
        m[:3, :3] = env.to_world
        out["environment"] = {
            "type": "envmap",
            "bitmap": _texture_bitmap(mi, env.data),
            "scale": float(env.scale),
            "to_world": mi.ScalarTransform4f(m),
        }
    k = getattr(scene, "environment_index", None)
    if k is not None and "environment" in out:
        # Mitsuba lists a scene's emitters in the order of its children (light samples
        # pick by that order): the environment where the XML file had it
        items = [(key, v) for key, v in out.items() if key != "environment"]
        items.insert(int(k), ("environment", out["environment"]))
        out = dict(items)
    return out


def mesh_from_shape(mi, shape):
    """A ``mi.Mesh`` with the shape's exact world-space arrays (and vertex normals where it has them)."""
    import drjit as dr

    v = np.ascontiguousarray(shape.vertices, dtype=np.float32)
    f = np.ascontiguousarray(shape.faces, dtype=np.uint32)
    has_uv = shape.uv is not None
    props = mi.Properties()
    props["bsdf"] = mi.load_dict(bsdf_dict(shape.material))
    if shape.emitter is not None:
        props["emitter"] = mi.load_dict({"type": "area", "radiance": _rgb(shape.emitter)})
    mesh = mi.Mesh(
        shape.name,
        len(v),
        len(f),
        props=props,
        has_vertex_normals=shape.normals is not None,
        has_vertex_texcoords=has_uv,
    )
    params = mi.traverse(mesh)
    params["vertex_positions"] = dr.ravel(mi.TensorXf(v))
    params["faces"] = dr.ravel(mi.TensorXu(f))
    if shape.normals is not None:
        params["vertex_normals"] = dr.ravel(mi.TensorXf(np.ascontiguousarray(shape.normals, np.float32)))
    if has_uv:
        params["vertex_texcoords"] = dr.ravel(mi.TensorXf(np.ascontiguousarray(shape.uv, np.float32)))
    params.update()
    for name, a in sorted((getattr(shape, "attributes", None) or {}).items()):
        a = np.ascontiguousarray(a, np.float32)
        mesh.add_attribute(name, int(a.shape[1]), a.ravel().tolist())
    return mesh


def sensor_dict(mi, camera, sampler: dict | None = None) -> dict:
    """``perspective``, ``thinlens`` or ``orthographic`` sensor + ``hdrfilm`` (box filter, float32 RGB)."""
    d = {
        "type": "thinlens" if camera.has_lens else "perspective",
        "fov": float(camera.fov),
        "fov_axis": camera.fov_axis,
        "near_clip": float(camera.near_clip),
        "far_clip": float(camera.far_clip),
        "to_world": mi.ScalarTransform4f().look_at(
            origin=[float(x) for x in camera.origin],
            target=[float(x) for x in camera.target],
            up=[float(x) for x in camera.up],
        ),
        "film": {
            "type": "hdrfilm",
            "width": int(camera.width),
            "height": int(camera.height),
            "rfilter": {"type": "box"},
            "pixel_format": "rgb",
            "component_format": "float32",
        },
    }
    if camera.has_lens:
        d["aperture_radius"] = float(camera.aperture_radius)
        d["focus_distance"] = float(camera.focus_distance)
    if camera.kind == "orthographic":
        del d["fov"], d["fov_axis"]
        d["type"] = "orthographic"
        sx, sy = (float(x) for x in camera.ortho_scale)
        d["to_world"] = d["to_world"] @ mi.ScalarTransform4f().scale([sx, sy, 1.0])
    if getattr(camera, "to_world", None) is not None:
        # a Mitsuba XML sensor's own matrix (the look_at above differs by float rounding)
        d["to_world"] = mi.ScalarTransform4d(np.asarray(camera.to_world, np.float64).reshape(4, 4).tolist())
    if sampler is not None:
        d["sampler"] = sampler
    return d


def integrator_dict(integrator, samples_per_pass: int | None = None) -> dict:
    if getattr(integrator, "type", "path") == "direct":
        d = {
            "type": "direct",
            "emitter_samples": int(getattr(integrator, "emitter_samples", 1)),
            "bsdf_samples": int(getattr(integrator, "bsdf_samples", 1)),
            "hide_emitters": False,
        }
    else:
        d = {
            "type": "path",
            "max_depth": int(integrator.max_depth),
            "rr_depth": int(integrator.rr_depth),
            "hide_emitters": False,
        }
    if samples_per_pass is not None:
        d["samples_per_pass"] = int(samples_per_pass)
    return d


def scene_dict(mi, scene, sampler: dict | None = None) -> dict:
    """Full Mitsuba scene dict for ``scene`` (meshes are ready ``mi.Mesh`` objects)."""
    d = {
        "type": "scene",
        "integrator": integrator_dict(scene.integrator),
        "sensor": sensor_dict(mi, scene.camera, sampler),
    }
    # a scene read from a Mitsuba XML file: Mitsuba's parser puts the file's emitters
    # before its shapes (whose area lights then follow), and light samples pick
    # emitters by that order, so the same order traces the file's paths
    xml_order = getattr(scene, "xml_sha256", None) is not None
    order = getattr(scene, "emitter_order", None)
    shapes = {f"shape_{i:03d}_{shape.name}": shape for i, shape in enumerate(scene.shapes)}
    if order is not None:
        # the file's emitter list as Mitsuba loaded it (Scene.emitter_order), kept by
        # load_dict(optimize=False): area lights, point lights and environment interleaved
        area = [k for k, shape in shapes.items() if shape.emitter is not None]
        lights = emitter_dicts(mi, scene)
        named = area + [f"point_{i:03d}" for i in range(len(scene.point_lights))] + ["environment"]
        for j in order:
            key = named[int(j)]
            d[key] = mesh_from_shape(mi, shapes.pop(key)) if key in shapes else lights[key]
    elif xml_order:
        d.update(emitter_dicts(mi, scene))
    for key, shape in shapes.items():
        d[key] = mesh_from_shape(mi, shape)
    if not xml_order and order is None:
        d.update(emitter_dicts(mi, scene))
    return d
