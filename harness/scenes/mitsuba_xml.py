"""Mitsuba 3 XML scenes -> the common scene spec (:class:`harness.scenes.spec.Scene`).

The file is read as Mitsuba reads it: :func:`harness.scenes.mitsuba_parse.parse` vets
the file and everything it includes (size, regular file, no DTD/entity, include
cycles; each refusal names ``file:line``), then Mitsuba's own parser
(``mitsuba.parser``) resolves includes, ``<path>`` folders, ``$name`` defaults
anywhere (``type=`` attributes too), named references and upgrades files written
for older versions (``version="0.6.0"``).  This module converts the resulting node
graph.  Values are Mitsuba's: each supported BSDF, emitter and texture is
instantiated alone in Mitsuba's ``scalar_rgb`` variant and its parameters are read
back (spectra given by wavelengths, named IORs, conductor presets and every default
come out as Mitsuba's RGB variants compute them).  The supported subset is converted
into the same dictionary a YAML scene file gives and built by
:func:`harness.scenes.loader.parse_scene`, so both kinds of scene files obey one set
of checks (alpha > 0, IOR > 0, finite values, existing files, ...).

Supported (``docs/SCENES.md`` has the table):

=====================  ==========================================================
element                plugins and parameters
=====================  ==========================================================
``integrator``         ``path`` (``max_depth``, ``rr_depth``; ``hide_emitters``
                       false), ``direct`` (``emitter_samples``, ``bsdf_samples``,
                       ``shading_samples``: 0 to 64, not both 0; ``hide_emitters``
                       false), ``moment`` around one of them
``sensor``             ``perspective``, ``thinlens`` (``fov``, ``fov_axis``,
                       ``focal_length``, ``aperture_radius``, ``focus_distance``,
                       ``near_clip``, ``far_clip``, ``to_world``); ``film``
                       ``hdrfilm`` (``width``, ``height``; any ``rfilter`` becomes
                       the box filter both renderers use); ``sampler`` ignored
                       (the harness supplies the samplers)
``bsdf``               ``diffuse`` (``reflectance``: rgb/spectrum/``checkerboard``/
                       ``bitmap``/``mesh_attribute``/``rawconstant``), ``conductor``,
                       ``roughconductor`` (``beckmann``, ``ggx``, anisotropic
                       ``alpha_u``/``alpha_v``, roughness numbers or textures),
                       ``dielectric``, ``thindielectric``, ``roughdielectric``
                       (roughness textured too), ``plastic``, ``roughplastic``
                       (``diffuse_reflectance`` RGB or a texture), ``twosided``
                       around one of them, ``mask`` (``opacity``: a number or a
                       ``bitmap``) around a diffuse one, ``normalmap`` (a raw
                       ``bitmap`` or ``rawconstant``) and ``bumpmap`` (a ``bitmap``,
                       ``scale``) around an opaque one; textures' ``to_uv``: a scale and a
                       translation of (u, v); ``bitmap``'s ``wrap_mode`` (``repeat``,
                       ``mirror``, ``clamp``) and ``filter_type`` (``bilinear``,
                       ``nearest``)
``shape``              ``obj`` (read by Mitsuba's own ``obj`` reader; ``flip_tex_coords``),
                       ``ply``, ``serialized`` (``shape_index``),
                       ``rectangle``, ``cube``, ``disk``,
                       ``sphere`` (``center``, ``radius``), ``to_world``,
                       ``flip_normals``, an ``area`` emitter (nested or by id);
                       ``shapegroup`` and ``instance`` (flattened at load: each
                       instance gets the group's shapes moved by its ``to_world``,
                       within ``limits.MAX_FLATTENED_TRIANGLES``)
``emitter``            ``point``, ``spot`` (a ``bitmap`` ``texture``),
                       ``directional``, ``projector`` (``fov``, ``irradiance`` RGB or
                       ``bitmap``, ``scale``, ``to_world``), ``constant``, ``envmap``
                       (``filename``, ``scale``, ``to_world``), ``area`` on a shape
=====================  ==========================================================

Everything else (another plugin, a parameter the converter does not know, a
textured parameter where only a value is converted, a ``to_uv`` that rotates,
a blackbody spectrum, which Mitsuba's RGB variants do not render) is refused with
one line naming the plugin, its ``id`` and ``file:line``.  A ``diffuse``, conductor or
plastic BSDF outside ``twosided`` is one-sided (``one_sided``: black from the back, as
Mitsuba's plugin), inside a ``mask`` too.  Mesh
files keep the vertex normals Mitsuba's plugin shades with (unless ``face_normals``).
"""

from __future__ import annotations

import copy
import hashlib
import math
import re
from pathlib import Path

import numpy as np

from harness import SceneError

from . import limits, mitsuba_parse as mp
from .spec import BLEND_ALLOWED, FILTER_TYPES, MAX_DIRECT_SAMPLES, PERTURBABLE, WRAP_MODES, blend_refusal

#: Mitsuba 3.9's defaults of the parameters the converter reads from the parsed file
#: itself (the others are read from the loaded plugin); a test compares each with the
#: loaded Mitsuba object
DEFAULTS = {
    "path.max_depth": -1,
    "path.rr_depth": 5,
    "path.hide_emitters": False,
    "direct.hide_emitters": False,
    "direct.shading_samples": 1,
    "sensor.fov_axis": "x",
    "sensor.focal_length": "50mm",
    "sensor.near_clip": 1e-2,
    "sensor.far_clip": 1e4,
    "hdrfilm.width": 768,
    "hdrfilm.height": 576,
    "roughconductor.distribution": "beckmann",
    "roughconductor.sample_visible": True,
    "plastic.int_ior": 1.49,
    "dielectric.int_ior": 1.5046,
    "dielectric.ext_ior": 1.000277,
    "bitmap.raw": False,
    "bitmap.filter_type": "bilinear",
    "bitmap.wrap_mode": "repeat",
    "bitmap.format": "variant",
    "sphere.radius": 1.0,
    "sphere.center": [0.0, 0.0, 0.0],
    "envmap.scale": 1.0,
    "shape.flip_normals": False,
    "mesh.face_normals": False,
    "serialized.shape_index": 0,
    "obj.flip_tex_coords": True,
}

_TAGS = {"BSDF": "bsdf", "ReconstructionFilter": "rfilter", "PhaseFunction": "phase"}


def _tag(node) -> str:
    name = str(node.type).rsplit(".", 1)[-1]
    return _TAGS.get(name, name.lower())


# kinds of parameter values: property types Mitsuba's parser gives them
_KINDS = {
    "float": ("Float", "Integer"),
    "int": ("Integer",),
    "bool": ("Bool",),
    "string": ("String",),
    "color": ("Color", "Float", "Integer", "Spectrum"),
    "vector": ("Vector",),
    "transform": ("Transform",),
    "ior": ("Float", "Integer", "String"),
    "focal": ("String", "Float", "Integer"),
}
_REF_KINDS = ("bsdf", "emitter", "texture", "film", "sampler", "rfilter", "integrator", "shape", "sensor")


class _Reader:
    def __init__(self, parsed: mp.Parsed):
        self.P = parsed
        self.mi = parsed.mi
        self.source = parsed.source
        self.cache: dict = {}
        self.instances = 0  # instance shapes flattened so far
        self.flattened = 0  # and the triangles of their copies

    # -- errors -------------------------------------------------------------------------
    def error(self, node, message: str, allowed: str | None = None) -> SceneError:
        what = f"<{_tag(node)}"
        if node.props.plugin_name() and _tag(node) != "scene":
            what += f" type={node.props.plugin_name()!r}"
        if node.props.id():
            what += f" id={node.props.id()!r}"
        return SceneError(f"{what}>: {message}", file=self.P.where(node), allowed=allowed)

    def unsupported(self, node, allowed: str) -> SceneError:
        return self.error(
            node,
            f"unsupported Mitsuba plugin {node.props.plugin_name()!r} (the converter never substitutes another)",
            allowed=allowed,
        )

    # -- parameters ---------------------------------------------------------------------
    def params(self, node, allowed: dict) -> dict:
        """{name: value or child node} of a node's parameters; others refused in one line.

        ``allowed`` maps a parameter name (``'#bsdf'`` etc. for unnamed nested objects)
        to the kinds it may take (``_KINDS`` names, or object tags for nested objects).
        """
        props = node.props
        T = self.mi.Properties.Type
        out = {}
        for k in props.keys():
            t = props.type(k)
            if t == T.ResolvedReference:
                child = self.P.state.nodes[props[k].index()]
                tag = _tag(child)
                name = f"#{tag}" if k.startswith("_arg_") else k
                kinds = allowed.get(name, ())
                if tag == "texture" and child.props.plugin_name() == "blackbody":
                    raise self.error(
                        node,
                        f"parameter {name!r} is a blackbody spectrum, which Mitsuba's "
                        "RGB variants do not implement (they refuse to render it)",
                        allowed="rgb, spectrum values",
                    )
                if tag not in kinds:
                    if name not in allowed:
                        raise self.error(
                            child,
                            f"nested <{tag}> of <{_tag(node)} type={node.props.plugin_name()!r}> "
                            "is not supported by the converter"
                            if name.startswith("#")
                            else f"parameter {name!r} of <{_tag(node)} type={node.props.plugin_name()!r}> "
                            "is not supported by the converter",
                            allowed=", ".join(a.lstrip("#") for a in allowed) or "none",
                        )
                    raise self.error(
                        node,
                        f"parameter {name!r} given as a nested <{tag} type={child.props.plugin_name()!r}>",
                        allowed=", ".join(str(x) for x in allowed[name]),
                    )
                if name in out:
                    raise self.error(child, f"more than one nested <{tag}>")
                out[name] = child
                continue
            tname = str(t).rsplit(".", 1)[-1]
            if k not in allowed:
                raise self.error(
                    node,
                    f"parameter {k!r} of <{_tag(node)} type={node.props.plugin_name()!r}> "
                    "is not supported by the converter",
                    allowed=", ".join(a.lstrip("#") for a in allowed) or "none",
                )
            ok = [kd for kd in allowed[k] if kd in _KINDS and tname in _KINDS[kd]]
            if not ok:
                raise self.error(
                    node,
                    f"parameter {k!r} given as a {tname.lower()} value",
                    allowed=", ".join(str(x) for x in allowed[k]),
                )
            out[k] = props[k]
        return out

    def value(self, node, name: str, v, kind: str):
        """A plain Python value of a parameter read by :meth:`params`."""
        if kind == "float":
            x = float(v)
            if not math.isfinite(x):
                raise self.error(node, f"{name} must be finite, got {v!r}")
            return x
        if kind == "int":
            return int(v)
        if kind == "bool":
            return bool(v)
        if kind == "string":
            return str(v)
        if kind == "vector":
            return [float(x) for x in v]
        if kind == "transform":
            m = np.array(v.matrix, dtype=np.float64)
            if not np.isfinite(m).all():
                raise self.error(node, f"{name} has NaN or infinite values")
            return m
        raise AssertionError(kind)

    def loaded(self, node, keep: dict, plugin_name: str | None = None) -> dict:
        """traverse() parameters of the node's plugin loaded alone with the ``keep`` properties."""
        q = self.mi.Properties(plugin_name or node.props.plugin_name())
        for k in keep:
            q[k] = node.props[k]
        return mp.params(mp.plugin(self.P, node, q))

    def pick(self, node, name: str, got: dict, key: str | None = None):
        """A parameter as written where it is a number or an RGB value, else the loaded plugin's.

        Mitsuba stores values in float32; a number written in the file is kept in full
        (the float32 rounding happens in each renderer).  Spectra, named presets and
        defaults come from the loaded plugin (``got``, its ``traverse()``).
        """
        T = self.mi.Properties.Type
        props = node.props
        if name in props.keys() and props.type(name) in (T.Float, T.Integer, T.Color):
            v = props[name]
            return [float(x) for x in v] if props.type(name) == T.Color else float(v)
        return got[key or f"{name}.value"]

    @staticmethod
    def rgb(v) -> list[float]:
        return [float(x) for x in v] if isinstance(v, list) else [float(v)] * 3

    # -- plugins ------------------------------------------------------------------------
    def texture(self, node) -> dict:
        key = ("texture", node.file_index, node.offset)  # the node's place: unique
        if key in self.cache:
            return dict(self.cache[key])
        typ = node.props.plugin_name()
        if typ == "checkerboard":
            p = self.params(node, {"color0": ("color",), "color1": ("color",), "to_uv": ("transform",)})
            got = self.loaded(node, p)
            d = {
                "type": "checkerboard",
                "color0": self.rgb(self.pick(node, "color0", got)),
                "color1": self.rgb(self.pick(node, "color1", got)),
            }
        elif typ == "bitmap":
            p = self.params(
                node,
                {
                    "filename": ("string",),
                    "raw": ("bool",),
                    "to_uv": ("transform",),
                    "filter_type": ("string",),
                    "wrap_mode": ("string",),
                    "format": ("string",),
                },
            )
            if "filename" not in p:
                raise self.error(node, "missing parameter 'filename'")
            if "format" in p and p["format"] != DEFAULTS["bitmap.format"]:
                raise self.error(node, f"format {p['format']!r} is not supported", allowed=DEFAULTS["bitmap.format"])
            d = {
                "type": "bitmap",
                "file": str(self.P.resolve_file(p["filename"], node)),
                "raw": bool(p.get("raw", DEFAULTS["bitmap.raw"])),
            }
            for k, allowed in (("wrap_mode", WRAP_MODES), ("filter_type", FILTER_TYPES)):
                if k in p and str(p[k]) not in allowed:
                    raise self.error(node, f"{k} {p[k]!r} is not supported", allowed=", ".join(allowed))
                if k in p and str(p[k]) != DEFAULTS[f"bitmap.{k}"]:  # only when set: the dict stays as it was
                    d[k] = str(p[k])
            # to_uv as Mitsuba's textures read it, asked of a texture that opens no file
            got = self.loaded(node, {k: 1 for k in p if k == "to_uv"}, "checkerboard") if "to_uv" in p else {}
        elif typ == "mesh_attribute":
            p = self.params(node, {"name": ("string",), "scale": ("float",)})
            if "name" not in p:
                raise self.error(node, "missing parameter 'name'")
            name = str(p["name"])
            if not name.startswith(("vertex_", "face_")):
                raise self.error(node, f"attribute name {name!r}", allowed="a name starting with vertex_ or face_")
            d = {"type": "mesh_attribute", "name": name}
            if "scale" in p:
                d["scale"] = self.value(node, "scale", p["scale"], "float")
        elif typ == "rawconstant":
            # Mitsuba's raw constant: the number or vector as it is (no colour conversion)
            p = self.params(node, {"value": ("float", "vector")})
            if "value" not in p:
                raise self.error(node, "missing parameter 'value'")
            v = p["value"]
            d = {
                "type": "rawconstant",
                "value": self.value(node, "value", v, "vector" if not isinstance(v, (int, float)) else "float"),
            }
        else:
            raise self.unsupported(node, "checkerboard, bitmap, mesh_attribute, rawconstant")
        if "to_uv" in p:
            m = np.array(got["to_uv"].matrix, dtype=np.float64) if not isinstance(got["to_uv"], list) else None
            if m is None or not np.isfinite(m).all():
                raise self.error(node, "to_uv could not be read")
            if m[0, 1] != 0 or m[1, 0] != 0:
                raise self.error(
                    node,
                    "to_uv rotates or shears (u, v); only a scale and a translation of u and v are converted",
                    allowed="<scale>, <translate> of u and v",
                )
            d["uv_scale"] = [float(m[0, 0]), float(m[1, 1])]
            if m[0, 2] or m[1, 2]:
                d["uv_offset"] = [float(m[0, 2]), float(m[1, 2])]
        self.cache[key] = d
        return dict(d)

    def bsdf(self, node, wrapped: bool = False) -> dict:
        key = ("bsdf", node.file_index, node.offset, wrapped)
        if key not in self.cache:
            self.cache[key] = self._bsdf(node, wrapped)
        return dict(self.cache[key])

    def _bsdf(self, node, wrapped: bool) -> dict:
        typ = node.props.plugin_name()
        if typ == "twosided":
            p = self.params(node, {"#bsdf": ("bsdf",)})
            if "#bsdf" not in p:
                raise self.error(node, "twosided takes exactly one nested <bsdf> (one for both sides)")
            d = self.bsdf(p["#bsdf"], wrapped=True)
            if d["type"] == "dielectric":
                raise self.error(node, "a twosided dielectric is not supported")
            return d
        if typ == "diffuse":
            p = self.params(node, {"reflectance": ("color", "texture")})
            r = p.get("reflectance")
            if type(r).__name__ == "SceneNode":
                d = self.texture(r)
                if d["type"] == "rawconstant":
                    d = {"type": "diffuse", "albedo": self.rgb(d["value"])}
            else:
                got = self.loaded(node, p)
                d = {"type": "diffuse", "albedo": self.rgb(self.pick(node, "reflectance", got))}
        elif typ in ("conductor", "roughconductor"):
            keys = {"eta": ("color",), "k": ("color",), "material": ("string",), "specular_reflectance": ("color",)}
            if typ == "roughconductor":
                keys.update(
                    alpha=("float", "texture"),
                    alpha_u=("float", "texture"),
                    alpha_v=("float", "texture"),
                    distribution=("string",),
                    sample_visible=("bool",),
                )
            p = self.params(node, keys)
            textured = self.textured_roughness(p)
            # a textured roughness is read from the file (roughness()), not the loaded plugin
            skip = {"alpha", "alpha_u", "alpha_v"} if textured else set()
            got = self.loaded(node, {k: v for k, v in p.items() if k not in skip})
            sr = got.get("specular_reflectance.value", 1.0)
            if self.rgb(sr) != [1.0, 1.0, 1.0]:
                raise self.error(node, "specular_reflectance other than 1 is not supported", allowed="1")
            d = {"type": typ, "eta": self.rgb(self.pick(node, "eta", got)), "k": self.rgb(self.pick(node, "k", got))}
            if typ == "roughconductor":
                dist = str(p.get("distribution", DEFAULTS["roughconductor.distribution"]))
                if dist not in ("beckmann", "ggx"):
                    raise self.error(
                        node,
                        f"microfacet distribution {dist!r} is not supported",
                        allowed="beckmann (Mitsuba's default), ggx",
                    )
                d["distribution"] = dist
                d["sample_visible"] = bool(p.get("sample_visible", DEFAULTS["roughconductor.sample_visible"]))
                if textured:
                    d.update(self.roughness(node, p))
                elif "alpha.value" in got:
                    d["alpha"] = float(self.pick(node, "alpha", got))
                else:
                    au, av = float(self.pick(node, "alpha_u", got)), float(self.pick(node, "alpha_v", got))
                    if au == av:
                        d["alpha"] = au
                    else:
                        d["alpha_u"], d["alpha_v"] = au, av
        elif typ == "dielectric":
            p = self.params(
                node,
                {
                    "int_ior": ("ior",),
                    "ext_ior": ("ior",),
                    "specular_reflectance": ("color",),
                    "specular_transmittance": ("color",),
                },
            )
            for k in ("specular_reflectance", "specular_transmittance"):
                if k in p:
                    got = self.loaded(node, {k: 1})
                    if self.rgb(got[f"{k}.value"]) != [1.0, 1.0, 1.0]:
                        raise self.error(node, f"{k} other than 1 is not supported", allowed="1")
            # Mitsuba keeps only eta = int / ext: ask for each side against an IOR of 1
            q = self.mi.Properties("dielectric")
            if "int_ior" in p:
                q["int_ior"] = node.props["int_ior"]
            q["ext_ior"] = 1.0
            int_ior = self.pick(node, "int_ior", mp.params(mp.plugin(self.P, node, q)), "eta")
            q = self.mi.Properties("dielectric")
            if "ext_ior" in p:
                q["ext_ior"] = node.props["ext_ior"]
            q["int_ior"] = 1.0
            got = mp.params(mp.plugin(self.P, node, q))
            ext_ior = self.pick(node, "ext_ior", {"eta": 1.0 / got["eta"]}, "eta")
            int_ior, ext_ior = float(int_ior), float(ext_ior)
            d = {"type": "dielectric", "int_ior": int_ior, "ext_ior": ext_ior}
        elif typ in ("plastic", "roughplastic", "thindielectric", "roughdielectric"):
            d = self.coated(node, typ)
        elif typ == "mask":
            d = self.mask(node, wrapped)
        elif typ in ("normalmap", "bumpmap"):
            return self.perturbed(node, typ, wrapped)
        elif typ == "blendbsdf":
            return self.blend(node, wrapped)
        else:
            raise self.unsupported(
                node,
                "diffuse, conductor, roughconductor, dielectric, twosided, "
                "plastic, roughplastic, thindielectric, roughdielectric, mask, normalmap, bumpmap, blendbsdf",
            )
        if not wrapped and typ in ("diffuse", "conductor", "roughconductor", "plastic", "roughplastic"):
            d["one_sided"] = True  # Mitsuba's bare plugin: black from the back
        return d

    def mask(self, node, wrapped: bool) -> dict:
        """Mitsuba's mask: an opacity (number, Mitsuba's default 0.5, or a bitmap) around one BSDF."""
        p = self.params(node, {"opacity": ("float", "texture"), "#bsdf": ("bsdf",)})
        if "#bsdf" not in p:
            raise self.error(node, "mask needs one nested <bsdf>")
        base = self.bsdf(p["#bsdf"], wrapped=wrapped)
        if base["type"] not in ("diffuse", "checkerboard", "bitmap"):
            raise self.error(
                node,
                f"a mask around a {base['type']} BSDF is not converted",
                allowed="a mask around diffuse (or twosided diffuse)",
            )
        op = p.get("opacity", 0.5)
        if type(op).__name__ == "SceneNode":
            t = self.texture(op)
            if t["type"] != "bitmap" or "uv_offset" in t:
                raise self.error(
                    op,
                    "a mask's opacity texture is converted as a bitmap with a to_uv scale only",
                    allowed='<texture type="bitmap">, to_uv a scale',
                )
            op = {k: t[k] for k in ("file", "raw", "uv_scale", "wrap_mode", "filter_type") if k in t}
        else:
            op = self.value(node, "opacity", op, "float")
            if not 0 <= op <= 1:
                raise self.error(node, f"opacity must lie in [0, 1], got {op}")
        return {"type": "mask", "opacity": op, "bsdf": base}

    def blend(self, node, wrapped: bool) -> dict:
        """Mitsuba's blendbsdf: ``weight`` (a number, Mitsuba's default 0.5, or a texture
        read with ``eval_1``) and two nested BSDFs, ``bsdf_0`` and ``bsdf_1`` in the order
        the plugin takes them (its properties' order); a ``twosided`` around it makes both
        children two-sided (the same BSDF for the opaque children the spec blends)."""
        T = self.mi.Properties.Type
        props = node.props
        weight, children = 0.5, []
        for k in props.keys():
            t = props.type(k)
            if t == T.ResolvedReference:
                child = self.P.state.nodes[props[k].index()]
                if _tag(child) == "bsdf":
                    children.append(child)
                    continue
                if k == "weight" and _tag(child) == "texture":
                    weight = self.scalar_texture(child)
                    if isinstance(weight, dict) and weight["type"] not in ("checkerboard", "bitmap", "mesh_attribute"):
                        raise self.error(child, f"a blendbsdf weight of type {weight['type']!r} is not converted")
                    continue
                raise self.error(child, f"parameter {k!r} of <bsdf type='blendbsdf'> is not supported by the converter")
            if k == "weight" and t in (T.Float, T.Integer):
                weight = self.value(node, "weight", props[k], "float")
                if not 0 <= weight <= 1:
                    raise self.error(node, f"weight must lie in [0, 1], got {weight}")
                continue
            raise self.error(
                node,
                f"parameter {k!r} of <bsdf type='blendbsdf'> is not supported by the converter",
                allowed="weight (a number or a texture), two nested <bsdf>",
            )
        if len(children) != 2:
            raise self.error(node, f"blendbsdf takes two nested <bsdf>, got {len(children)} (as Mitsuba requires)")
        c0, c1 = (self.bsdf(c, wrapped=wrapped) for c in children)
        textured = tuple(
            c["type"] in ("checkerboard", "bitmap", "mesh_attribute") or any(isinstance(v, dict) for v in c.values())
            for c in (c0, c1)
        )
        why = blend_refusal((c0["type"], c1["type"]), textured)
        if why:
            raise self.error(node, why, allowed=BLEND_ALLOWED)
        return {"type": "blendbsdf", "weight": weight, "bsdf_0": c0, "bsdf_1": c1}

    def perturbed(self, node, typ: str, wrapped: bool) -> dict:
        """Mitsuba's normalmap (``normalmap``: a bitmap or ``rawconstant`` texture) or bumpmap
        (one texture of any name, ``scale``) around one opaque BSDF; a ``twosided`` around
        it makes the nested BSDF two-sided (a ``twosided`` inside it is refused: Mitsuba
        mirrors the frame there after the perturbation, which the spec does not model)."""
        T = self.mi.Properties.Type
        allowed = {"#bsdf": ("bsdf",), "flip_invalid_normals": ("bool",), "use_shadowing_function": ("bool",)}
        if typ == "normalmap":
            allowed["normalmap"] = ("texture",)
        else:
            allowed["scale"] = ("float",)
            for k in node.props.keys():  # Mitsuba's bumpmap takes its one texture by any name
                if node.props.type(k) == T.ResolvedReference:
                    child = self.P.state.nodes[node.props[k].index()]
                    if _tag(child) == "texture":
                        allowed[k] = ("texture",)
        p = self.params(node, allowed)
        for k in ("flip_invalid_normals", "use_shadowing_function"):
            if k in p and not bool(p[k]):
                raise self.error(node, f"{k} false is not supported", allowed="true (Mitsuba's default)")
        if "#bsdf" not in p:
            raise self.error(node, f"{typ} needs one nested <bsdf>")
        child = p["#bsdf"]
        if child.props.plugin_name() == "twosided":
            raise self.error(
                child,
                f"a twosided BSDF inside a {typ} is not converted",
                allowed=f"a twosided around the {typ}, or a bare BSDF inside it",
            )
        base = self.bsdf(child, wrapped=wrapped)
        if base["type"] not in PERTURBABLE:
            raise self.error(
                node, f"a {typ} around a {base['type']} BSDF is not converted", allowed=", ".join(PERTURBABLE)
            )
        texs = [v for k, v in p.items() if type(v).__name__ == "SceneNode" and k != "#bsdf"]
        if len(texs) != 1:
            raise self.error(node, f"{typ} needs exactly one texture")
        tex = texs[0]
        if typ == "normalmap" and tex.props.plugin_name() == "rawconstant":
            q = self.params(tex, {"value": ("color", "vector", "float")})
            v = q.get("value", 1.0)
            v = [float(x) for x in v] if hasattr(v, "__len__") else [float(v)] * 3
            return {"type": "normalmap", "bsdf": base, "normalmap": v}
        t = self.texture(tex)
        if t["type"] != "bitmap":
            raise self.error(tex, f"a {typ}'s texture is converted as a bitmap", allowed='<texture type="bitmap">')
        t = {k: t[k] for k in ("file", "raw", "uv_scale", "uv_offset", "wrap_mode", "filter_type") if k in t}
        if typ == "normalmap":
            return {"type": "normalmap", "bsdf": base, "normalmap": t}
        return {
            "type": "bumpmap",
            "bsdf": base,
            "height": t,
            "scale": self.value(node, "scale", p.get("scale", 1.0), "float"),
        }

    @staticmethod
    def textured_roughness(p: dict) -> set:
        """The roughness parameters of ``p`` given as nested textures."""
        return {k for k in ("alpha", "alpha_u", "alpha_v") if type(p.get(k)).__name__ == "SceneNode"}

    def scalar_texture(self, node):
        """A nested texture read as a number (Mitsuba's ``eval_1``): its spec dict, or a
        rawconstant's number."""
        t = self.texture(node)
        if t["type"] == "rawconstant":
            if isinstance(t["value"], list):
                raise self.error(node, "a rawconstant roughness must be a number (Mitsuba's eval_1)")
            return t["value"]
        return t

    def roughness(self, node, p: dict) -> dict:
        """Spec keys of a roughness where some of it is a texture (evaluated per hit, as
        Mitsuba's microfacet models do): ``alpha`` or ``alpha_u`` and ``alpha_v``, each a
        texture dict or the number as written (its range is checked by the spec)."""
        out = {}
        names = ("alpha_u", "alpha_v") if ("alpha_u" in p or "alpha_v" in p) else ("alpha",)
        for k in names:
            if k not in p:
                raise self.error(node, "both alpha_u and alpha_v must be specified (as Mitsuba requires)")
            v = p[k]
            out[k] = self.scalar_texture(v) if type(v).__name__ == "SceneNode" else self.value(node, k, v, "float")
        if "alpha" in p and len(names) == 2:
            raise self.error(node, "give either alpha or alpha_u/alpha_v (as Mitsuba requires)")
        return out

    def ior(self, node, p: dict, name: str, default: float) -> float:
        """An IOR parameter as written (number) or as Mitsuba looks up a named one."""
        if name not in p:
            return default
        q = self.mi.Properties("dielectric")
        q[name] = node.props[name]
        q["ext_ior" if name == "int_ior" else "int_ior"] = 1.0
        eta = mp.params(mp.plugin(self.P, node, q))["eta"]
        return float(self.pick(node, name, {"eta": eta if name == "int_ior" else 1.0 / eta}, "eta"))

    def coated(self, node, typ: str) -> dict:
        """plastic, roughplastic, thindielectric, roughdielectric (RGB reflectances only)."""
        plastic = typ in ("plastic", "roughplastic")
        keys = {"int_ior": ("ior",), "ext_ior": ("ior",), "specular_reflectance": ("color",)}
        if plastic:
            keys.update(diffuse_reflectance=("color", "texture"), nonlinear=("bool",))
        else:
            keys.update(specular_transmittance=("color",))
        if typ.startswith("rough"):
            keys.update(alpha=("float",), distribution=("string",), sample_visible=("bool",))
            if typ == "roughdielectric":
                keys.update(alpha=("float", "texture"), alpha_u=("float", "texture"), alpha_v=("float", "texture"))
        p = self.params(node, keys)
        nested = {k for k, v in p.items() if type(v).__name__ == "SceneNode"}
        # a textured roughness is read from the file (roughness()), not the loaded plugin
        skip = nested | ({"alpha", "alpha_u", "alpha_v"} if self.textured_roughness(p) else set())
        got = self.loaded(node, {k: v for k, v in p.items() if k not in skip})
        d = {
            "type": typ,
            "int_ior": self.ior(node, p, "int_ior", DEFAULTS["plastic.int_ior" if plastic else "dielectric.int_ior"]),
            "ext_ior": self.ior(node, p, "ext_ior", DEFAULTS["dielectric.ext_ior"]),
        }
        refl = ["specular_reflectance"] + (["diffuse_reflectance"] if plastic else ["specular_transmittance"])
        for k in refl:
            if k in nested:  # a texture (a plastic's diffuse reflectance)
                t = self.texture(p[k])
                d[k] = self.rgb(t["value"]) if t["type"] == "rawconstant" else t
            elif f"{k}.value" in got:
                d[k] = self.rgb(self.pick(node, k, got))
        if plastic:
            d["nonlinear"] = bool(p.get("nonlinear", False))
        if typ.startswith("rough"):
            dist = str(p.get("distribution", DEFAULTS["roughconductor.distribution"]))
            if dist not in ("beckmann", "ggx"):
                raise self.error(
                    node,
                    f"microfacet distribution {dist!r} is not supported",
                    allowed="beckmann (Mitsuba's default), ggx",
                )
            d["distribution"] = dist
            d["sample_visible"] = bool(p.get("sample_visible", DEFAULTS["roughconductor.sample_visible"]))
            if self.textured_roughness(p):
                d.update(self.roughness(node, p))
            elif "alpha" in got or "alpha.value" in got:
                d["alpha"] = float(self.pick(node, "alpha", got, "alpha" if "alpha" in got else None))
            else:
                au, av = float(self.pick(node, "alpha_u", got)), float(self.pick(node, "alpha_v", got))
                if au == av:
                    d["alpha"] = au
                else:
                    d["alpha_u"], d["alpha_v"] = au, av
        return d

    def emitter(self, node) -> dict:
        typ = node.props.plugin_name()
        if typ == "point":
            p = self.params(node, {"position": ("vector",), "intensity": ("color",), "to_world": ("transform",)})
            got = self.loaded(node, p)
            pos = np.asarray(p["position"] if "position" in p else [0.0, 0.0, 0.0], dtype=np.float64)
            if "to_world" in p:
                m = self.value(node, "to_world", p["to_world"], "transform")
                pos = m[:3, :3] @ pos + m[:3, 3]
            # (the loaded plugin's position, float32, is what the test compares with)
            return {"type": "point", "position": pos.tolist(), "intensity": self.rgb(self.pick(node, "intensity", got))}
        if typ == "constant":
            p = self.params(node, {"radiance": ("color",)})
            got = self.loaded(node, p)
            return {"type": "constant", "radiance": self.rgb(self.pick(node, "radiance", got))}
        if typ == "envmap":
            p = self.params(node, {"filename": ("string",), "scale": ("float",), "to_world": ("transform",)})
            if "filename" not in p:
                raise self.error(node, "missing parameter 'filename'")
            d = {
                "type": "envmap",
                "file": str(self.P.resolve_file(p["filename"], node)),
                "scale": self.value(node, "scale", p.get("scale", DEFAULTS["envmap.scale"]), "float"),
            }
            if "to_world" in p:
                d["to_world"] = [{"matrix": self.value(node, "to_world", p["to_world"], "transform").tolist()}]
            return d
        if typ in ("spot", "directional"):
            return self.delta_light(node, typ)
        if typ == "projector":
            return self.projector(node)
        raise self.unsupported(node, "point, spot, directional, projector, constant, envmap (area on a <shape>)")

    def projector(self, node) -> dict:
        """projector: to_world (rotation and translation), fov, irradiance (RGB or bitmap), scale."""
        p = self.params(
            node,
            {"to_world": ("transform",), "fov": ("float",), "irradiance": ("color", "texture"), "scale": ("float",)},
        )
        irr = p.get("irradiance")
        got = self.loaded(node, {k: v for k, v in p.items() if k != "irradiance" or type(irr).__name__ != "SceneNode"})
        m = self.value(node, "to_world", p["to_world"], "transform") if "to_world" in p else np.eye(4)
        r = m[:3, :3]
        if not (np.allclose(r.T @ r, np.eye(3), atol=1e-6) and np.linalg.det(r) > 0):
            raise self.error(
                node, "the projector's to_world scales or shears", allowed="a rotation (look_at) and translation"
            )
        if "fov" not in p:  # Mitsuba's default is a 50mm focal length along the diagonal
            raise self.error(node, "missing parameter 'fov'", allowed="fov (degrees along the frame's x axis)")
        d = {
            "type": "projector",
            "to_world": [{"matrix": m.tolist()}],
            "fov": self.value(node, "fov", p["fov"], "float"),
            "scale": float(self.pick(node, "scale", got, "scale")),
        }
        if type(irr).__name__ == "SceneNode":
            t = self.texture(irr)
            if t["type"] != "bitmap":
                raise self.error(irr, "a projector's irradiance texture must be a bitmap", allowed="bitmap, rgb")
            d["irradiance"] = {k: v for k, v in t.items() if k != "type"}
        else:
            d["irradiance"] = self.rgb(self.pick(node, "irradiance", got))
        return d

    def delta_light(self, node, typ: str) -> dict:
        """spot (position and axis from to_world, cutoff_angle, beam_width) or directional."""
        keys = {"to_world": ("transform",)}
        keys.update(
            {"intensity": ("color",), "cutoff_angle": ("float",), "beam_width": ("float",), "texture": ("texture",)}
            if typ == "spot"
            else {"irradiance": ("color",), "direction": ("vector",)}
        )
        p = self.params(node, keys)
        got = self.loaded(node, {k: v for k, v in p.items() if k != "texture"})
        m = self.value(node, "to_world", p["to_world"], "transform") if "to_world" in p else np.eye(4)
        r = m[:3, :3]
        g = r.T @ r
        if not np.allclose(g, np.eye(3) * g[0, 0], rtol=1e-5, atol=1e-9 * max(g[0, 0], 1e-300)):
            raise self.error(
                node,
                f"the {typ} emitter's to_world shears or scales unevenly",
                allowed="a rotation (look_at), translation and uniform scale",
            )
        if typ == "directional":
            d = (
                np.asarray(self.value(node, "direction", p["direction"], "vector"))
                if "direction" in p
                else r @ np.array([0.0, 0.0, 1.0])
            )
            return {
                "type": "directional",
                "direction": (d / np.linalg.norm(d)).tolist(),
                "irradiance": self.rgb(self.pick(node, "irradiance", got)),
            }
        d = r @ np.array([0.0, 0.0, 1.0])
        cutoff = float(self.pick(node, "cutoff_angle", got, "cutoff_angle"))
        out = {
            "type": "spot",
            "position": m[:3, 3].tolist(),
            "direction": (d / np.linalg.norm(d)).tolist(),
            "intensity": self.rgb(self.pick(node, "intensity", got)),
            "cutoff_angle": cutoff,
            "beam_width": float(self.pick(node, "beam_width", got, "beam_width")),
        }
        if "texture" in p:
            if np.linalg.det(r) <= 0:
                raise self.error(node, "a textured spot's to_world mirrors", allowed="a rotation (look_at)")
            t = self.texture(p["texture"])
            if t["type"] != "bitmap":
                raise self.error(p["texture"], "a spot's texture must be a bitmap", allowed="bitmap")
            out["texture"] = t
            # the frame's y axis: the loader's x = up x direction is the frame's x
            out["up"] = (r[:, 1] / np.linalg.norm(r[:, 1])).tolist()
        return out

    def area(self, node) -> dict:
        if node.props.plugin_name() != "area":
            raise self.unsupported(node, "area (on a shape)")
        p = self.params(node, {"radiance": ("color",)})
        got = self.loaded(node, p)
        return {"radiance": self.rgb(self.pick(node, "radiance", got))}

    def shape(self, node) -> dict:
        typ = node.props.plugin_name()
        keys = {
            "to_world": ("transform",),
            "flip_normals": ("bool",),
            "#bsdf": ("bsdf",),
            "bsdf": ("bsdf",),
            "#emitter": ("emitter",),
        }
        meshes = ("obj", "ply", "serialized")
        if typ in meshes:
            keys.update(filename=("string",), face_normals=("bool",))
        if typ == "obj":
            keys.update(flip_tex_coords=("bool",))
        if typ == "serialized":
            keys.update(shape_index=("int",))
        elif typ == "sphere":
            keys.update(center=("vector",), radius=("float",))
        elif typ == "cylinder":
            keys.update(p0=("vector",), p1=("vector",), radius=("float",))
        elif typ not in ("obj", "ply", "rectangle", "cube", "disk"):
            raise self.unsupported(node, "obj, ply, serialized, rectangle, cube, disk, sphere, cylinder")
        p = self.params(node, keys)
        name = node.props.id() or f"{typ}@{self.P.where(node).rsplit(':', 1)[-1]}"
        d = {"type": typ, "name": name}
        if typ in meshes:
            if "filename" not in p:
                raise self.error(node, "missing parameter 'filename'")
            d = {"type": "mesh", "name": name, "file": str(self.P.resolve_file(p["filename"], node))}
            if typ == "serialized":
                if not d["file"].lower().endswith(".serialized"):
                    raise self.error(node, "a serialized mesh file must be named *.serialized")
                d["shape_index"] = int(p.get("shape_index", DEFAULTS["serialized.shape_index"]))
            if typ == "obj":
                # Mitsuba's obj reads v upside down unless told otherwise
                d["flip_tex_coords"] = bool(p.get("flip_tex_coords", DEFAULTS["obj.flip_tex_coords"]))
                # Mitsuba's own reader: the same vertex order and polygon triangulation (and
                # so the same light samples) as Mitsuba rendering the file
                d["mitsuba_obj"] = True
            if not p.get("face_normals", DEFAULTS["mesh.face_normals"]):
                d["vertex_normals"] = True  # the ones Mitsuba's plugin loads or computes
        m = self.value(node, "to_world", p["to_world"], "transform") if "to_world" in p else np.eye(4)
        if typ == "sphere":
            d["vertex_normals"] = True  # Mitsuba's analytic sphere: its exact normal shades
            r = self.value(node, "radius", p.get("radius", DEFAULTS["sphere.radius"]), "float")
            c = self.value(node, "center", p["center"], "vector") if "center" in p else DEFAULTS["sphere.center"]
            if not r > 0:
                raise self.error(node, f"radius must be positive, got {r}")
            pre = np.diag([r, r, r, 1.0])
            pre[:3, 3] = c
            m = m @ pre
        if typ == "cylinder":
            # Mitsuba's translate(p0) * to_frame(Frame(d / |d|)) * scale(r, r, |d|)
            r = self.value(node, "radius", p.get("radius", 1.0), "float")
            p0 = np.asarray(self.value(node, "p0", p["p0"], "vector") if "p0" in p else [0.0, 0.0, 0.0])
            p1 = np.asarray(self.value(node, "p1", p["p1"], "vector") if "p1" in p else [0.0, 0.0, 1.0])
            length = float(np.linalg.norm(p1 - p0))
            if not r > 0 or not length > 0:
                raise self.error(node, f"radius ({r}) and the length |p1 - p0| ({length}) must be positive")
            fr = self.mi.Frame3f(self.mi.ScalarVector3f(*((p1 - p0) / length)))
            pre = np.eye(4)
            pre[:3, :3] = np.stack([np.array(fr.s), np.array(fr.t), np.array(fr.n)], axis=1) @ np.diag([r, r, length])
            pre[:3, 3] = p0
            m = m @ pre
        d["to_world"] = [{"matrix": m.tolist()}]
        if "flip_normals" in p:
            d["flip_normals"] = bool(p["flip_normals"])
        if "#bsdf" in p and "bsdf" in p:
            raise self.error(node, "more than one BSDF")
        b = p.get("bsdf", p.get("#bsdf"))
        # Mitsuba's shapes default to a bare (one-sided) diffuse BSDF of reflectance 0.5,
        # 0 on an emitter (shape.cpp)
        d["material"] = (
            self.bsdf(b)
            if b is not None
            else {"type": "diffuse", "albedo": 0.0 if "#emitter" in p else 0.5, "one_sided": True}
        )
        if "#emitter" in p:
            d["emitter"] = self.area(p["#emitter"])
        d["_where"] = self.P.where(node)
        return d

    def sensor(self, node, out: dict) -> None:
        typ = node.props.plugin_name()
        if typ not in ("perspective", "thinlens", "orthographic"):
            raise self.unsupported(node, "perspective, thinlens, orthographic")
        p = self.params(
            node,
            {
                "fov": ("float",),
                "fov_axis": ("string",),
                "focal_length": ("focal",),
                "to_world": ("transform",),
                "aperture_radius": ("float",),
                "focus_distance": ("float",),
                "near_clip": ("float",),
                "far_clip": ("float",),
                "#film": ("film",),
                "#sampler": ("sampler",),
            },
        )
        m = self.value(node, "to_world", p["to_world"], "transform") if "to_world" in p else np.eye(4)
        r = m[:3, :3]
        scale = np.linalg.norm(r, axis=0)
        if typ == "orthographic":
            # to_world = look_at * scale(sx, sy, 1): the view's half width and height
            if not abs(scale[2] - 1) < 1e-5 or not np.all(scale > 0):
                raise self.error(
                    node,
                    "the orthographic sensor's to_world scales along the view axis",
                    allowed="a scale of x and y (the view's half extents) before the lookat",
                )
            r = r / scale
        if not np.allclose(r.T @ r, np.eye(3), atol=1e-5) or np.linalg.det(r) < 0:
            raise self.error(
                node, "the sensor's to_world must be a rotation and translation (Mitsuba refuses scale factors too)"
            )
        o = m[:3, 3]
        # the exact matrix for Mitsuba (spec Camera.to_world), origin/target/up for all
        cam = {
            "origin": o.tolist(),
            "target": (o + r[:, 2]).tolist(),
            "up": r[:, 1].tolist(),
            "to_world": m.ravel().tolist(),
        }
        if typ == "orthographic":
            for k in ("fov", "fov_axis", "focal_length"):
                if k in p:
                    raise self.error(node, f"an orthographic sensor has no {k}")
            cam["type"], cam["scale"] = "orthographic", [float(scale[0]), float(scale[1])]
        elif "fov" in p:
            if "focal_length" in p:
                raise self.error(node, "give either fov or focal_length, not both")
            cam["fov"] = self.value(node, "fov", p["fov"], "float")
            cam["fov_axis"] = str(p.get("fov_axis", DEFAULTS["sensor.fov_axis"])).lower()
        else:
            cam["fov"], cam["fov_axis"] = self.focal_length_fov(node, p.get("focal_length"))
        cam["near_clip"] = self.value(node, "near_clip", p.get("near_clip", DEFAULTS["sensor.near_clip"]), "float")
        cam["far_clip"] = self.value(node, "far_clip", p.get("far_clip", DEFAULTS["sensor.far_clip"]), "float")
        if not 0 < cam["near_clip"] < cam["far_clip"]:
            raise self.error(
                node,
                f"near_clip {cam['near_clip']} and far_clip {cam['far_clip']} must satisfy 0 < near_clip < far_clip",
            )
        if typ == "thinlens":
            cam["type"] = "thinlens"
            for k in ("aperture_radius", "focus_distance"):
                if k not in p:
                    raise self.error(node, f"missing parameter {k!r}")
                cam[k] = self.value(node, k, p[k], "float")
        w, h = DEFAULTS["hdrfilm.width"], DEFAULTS["hdrfilm.height"]
        if "#film" in p:
            f = p["#film"]
            if f.props.plugin_name() != "hdrfilm":
                raise self.unsupported(f, "hdrfilm")
            fp = self.params(
                f,
                {
                    "width": ("int",),
                    "height": ("int",),
                    "#rfilter": ("rfilter",),
                    "pixel_format": ("string",),
                    "component_format": ("string",),
                    "file_format": ("string",),
                    "sample_border": ("bool",),
                    "banner": ("bool",),
                },
            )
            w = int(fp.get("width", w))
            h = int(fp.get("height", h))
        cam["resolution"] = [w, h]
        out["camera"] = cam
        out["_camera_where"] = self.P.where(node)

    def focal_length_fov(self, node, value) -> tuple[float, str]:
        """(fov, 'diagonal') of a ``focal_length`` (Mitsuba's default "50mm") on a 36 x 24 mm film.

        Mitsuba's sensors measure the field of view of a focal length along the film's
        diagonal (``parse_fov`` in its ``sensor.h``; a test compares with the loaded sensor).
        """
        text = str(DEFAULTS["sensor.focal_length"] if value is None else value).strip()
        try:
            f = float(text[:-2] if text.lower().endswith("mm") else text)
        except ValueError:
            raise self.error(node, f"expected a focal length such as '50mm', got {text!r}") from None
        if not (math.isfinite(f) and f > 0):
            raise self.error(node, f"focal length must be positive, got {text!r}")
        return math.degrees(2 * math.atan(math.hypot(36.0, 24.0) / (2 * f))), "diagonal"

    def integrator(self, node, out: dict) -> None:
        typ = node.props.plugin_name()
        if typ == "moment":
            # Mitsuba's moment integrator renders its nested integrator's image (plus
            # the second moment, an AOV the harness does not use)
            p = self.params(node, {"#integrator": ("integrator",)})
            if "#integrator" not in p:
                raise self.error(node, "moment needs one nested <integrator>")
            return self.integrator(p["#integrator"], out)
        if typ == "direct":
            # Mitsuba's direct: emitter_samples light and bsdf_samples BSDF samples at the
            # camera hit (spec.Integrator), shading_samples the default of both
            p = self.params(
                node,
                {
                    "shading_samples": ("int",),
                    "emitter_samples": ("int",),
                    "bsdf_samples": ("int",),
                    "hide_emitters": ("bool",),
                },
            )
            if p.get("hide_emitters", DEFAULTS["direct.hide_emitters"]):
                raise self.error(node, "hide_emitters is not supported", allowed="false")
            if "shading_samples" in p and ("emitter_samples" in p or "bsdf_samples" in p):
                # Mitsuba's plugin refuses the file as well
                raise self.error(
                    node,
                    "shading_samples is given with emitter_samples or bsdf_samples",
                    allowed="shading_samples alone, or emitter_samples and/or bsdf_samples",
                )
            shading = int(p.get("shading_samples", DEFAULTS["direct.shading_samples"]))
            counts = {k: int(p.get(k, shading)) for k in ("emitter_samples", "bsdf_samples")}
            allowed = f"0 to {MAX_DIRECT_SAMPLES}, emitter_samples and bsdf_samples not both 0"
            for k, n in counts.items():
                key = k if k in p else "shading_samples"
                if n < 0:
                    raise self.error(node, f"{key} = {n} is negative", allowed=f"{key}: {allowed}")
                if n > MAX_DIRECT_SAMPLES:
                    raise self.error(
                        node,
                        f"{key} = {n} is not converted (each sample is traced into Mitsuba's render kernel"
                        " and shaded in a tracer pass of its own: spec.MAX_DIRECT_SAMPLES)",
                        allowed=f"{key}: {allowed}",
                    )
            if not sum(counts.values()):
                key = "emitter_samples" if "emitter_samples" in p else "shading_samples"
                raise self.error(node, "no emitter and no BSDF samples", allowed=f"{key}: {allowed}")
            out["integrator"] = {"type": "direct", **{k: n for k, n in counts.items() if n != 1}}
            out["_integrator_where"] = self.P.where(node)
            return None
        if typ != "path":
            raise self.unsupported(node, "path, direct, moment (around one of them)")
        p = self.params(node, {"max_depth": ("int",), "rr_depth": ("int",), "hide_emitters": ("bool",)})
        if p.get("hide_emitters", DEFAULTS["path.hide_emitters"]):
            raise self.error(node, "hide_emitters is not supported", allowed="false")
        out["integrator"] = {
            "max_depth": int(p.get("max_depth", DEFAULTS["path.max_depth"])),
            "rr_depth": int(p.get("rr_depth", DEFAULTS["path.rr_depth"])),
        }
        out["_integrator_where"] = self.P.where(node)

    def scene(self) -> dict:
        root = self.P.state.root
        out: dict = {"name": self.P.path.stem, "shapes": [], "emitters": [], "_emitter_where": []}
        T = self.mi.Properties.Type
        for k in root.props.keys():
            if root.props.type(k) != T.ResolvedReference:
                raise self.error(root, f"unsupported scene parameter {k!r}", allowed="none")
        for _, c in self.P.children(root):
            tag = _tag(c)
            if tag == "integrator":
                if "integrator" in out:
                    raise self.error(c, "more than one <integrator>")
                self.integrator(c, out)
            elif tag == "sensor":
                if "camera" not in out:  # Mitsuba renders the first sensor
                    self.sensor(c, out)
            elif tag == "bsdf":
                self.bsdf(c)
            elif tag == "texture":
                self.texture(c)
            elif tag == "shape" and c.props.plugin_name() == "shapegroup":
                self.shapegroup(c)  # drawn only through its instances
            elif tag == "shape" and c.props.plugin_name() == "instance":
                out["shapes"].extend(self.instance(c))
            elif tag == "shape":
                out["shapes"].append(self.shape(c))
            elif tag == "emitter":
                if c.props.plugin_name() == "area":
                    self.area(c)  # an area emitter by id, for the shapes that <ref> it
                    continue
                out["emitters"].append(self.emitter(c))
                out["_emitter_where"].append(self.P.where(c))
            elif tag == "sampler":
                continue  # the harness supplies the samplers
            else:
                raise self.error(
                    c,
                    f"unsupported element <{tag}>",
                    allowed="integrator, sensor, bsdf, texture, shape, emitter, sampler",
                )
        if "camera" not in out:
            raise self.error(root, "the scene has no <sensor>")
        if self.instances:
            # before any mesh is built: the flattened copies' triangles
            limits.check_flattened(self.flattened, self.instances, file=self.P.where(root))
        return out

    # -- instancing: flattened at load ----------------------------------------------------
    def shapegroup(self, node) -> list[dict]:
        """The spec dicts of a shapegroup's shapes (once per group) and their triangle count."""
        key = ("shapegroup", id(node))
        if key in self.cache:
            return self.cache[key]
        shapes = []
        for _, c in self.P.children(node):
            if _tag(c) != "shape":
                raise self.error(c, f"a shapegroup holds shapes only, got <{_tag(c)}>", allowed="shape")
            if c.props.plugin_name() in ("shapegroup", "instance"):
                raise self.error(
                    c,
                    "nested instancing is not permitted (as in Mitsuba)",
                    allowed="shapes other than shapegroup and instance",
                )
            d = self.shape(c)
            if "emitter" in d:
                raise self.error(
                    c,
                    "instancing of emitters is not supported (as in Mitsuba)",
                    allowed="shapes without an area emitter",
                )
            shapes.append(d)
        if not shapes:
            raise self.error(node, "the shapegroup holds no shape")
        tris = sum(self.triangles(d) for d in shapes)
        self.cache[key] = (shapes, tris)
        return self.cache[key]

    def triangles(self, d: dict) -> int:
        """Triangles the loader will build for one shape dict (a mesh file's cheap count)."""
        from . import primitives as pr

        if d["type"] != "mesh":
            make = {
                "rectangle": pr.rectangle_mesh,
                "cube": pr.cube_mesh,
                "disk": pr.disk_mesh,
                "sphere": pr.sphere_mesh,
                "cylinder": pr.cylinder_mesh,
            }[d["type"]]
            return len(make()[1])
        limits.check_mesh_file(d["file"], key="filename", file=d["_where"])
        n = limits.count_triangles_upper_bound(d["file"])
        if n is None:  # serialized: the one mesh, read within the mesh limits
            from .serialized import read_serialized

            n = len(read_serialized(d["file"], d.get("shape_index", 0), key="filename", file=d["_where"])[1])
        return int(n)

    def instance(self, node) -> list[dict]:
        """An instance's copy of its shapegroup's shapes, each moved by the instance's to_world."""
        p = self.params(node, {"to_world": ("transform",), "#shape": ("shape",)})
        group = p.get("#shape")
        if group is None or group.props.plugin_name() != "shapegroup":
            raise self.error(node, "an instance needs a <ref> to a shapegroup", allowed='<ref id="a shapegroup"/>')
        shapes, tris = self.shapegroup(group)
        m = self.value(node, "to_world", p["to_world"], "transform") if "to_world" in p else np.eye(4)
        if abs(np.linalg.det(m[:3, :3])) < 1e-12:
            raise self.error(node, "the instance's to_world is singular", allowed="an invertible transform")
        self.instances += 1
        self.flattened += tris
        name = node.props.id() or f"instance@{self.P.where(node).rsplit(':', 1)[-1]}"
        out = []
        for d in shapes:
            e = copy.deepcopy(d)
            e["name"] = f"{name}/{d['name']}"
            e["to_world"] = [{"matrix": (m @ np.array(d["to_world"][0]["matrix"])).tolist()}]
            out.append(e)
        return out


def read_xml(path, source: str | None = None):
    """The YAML-spec dict of a Mitsuba 3 XML scene file, and a function that relocates errors.

    :func:`harness.scenes.loader.load_scene` builds the scene from the dict with
    ``parse_scene`` (the same checks as YAML scenes) and passes a SceneError it raises
    through the returned function, which names the XML file and line of the element
    the spec key came from.  File names in the dict are absolute (resolved as
    Mitsuba's file resolver finds them).

    Raises
    ------
    harness.SceneError
        One line: ``file:line``, the plugin and its id, what is wrong or unsupported.
    """
    path = Path(path)
    source = source or str(path)
    parsed = mp.parse(path, source)
    with mp.variant():
        data = _Reader(parsed).scene()
    shape_where = [s.pop("_where") for s in data["shapes"]]
    emitter_where = data.pop("_emitter_where")
    camera_where = data.pop("_camera_where")
    integrator_where = data.pop("_integrator_where", None)
    if not data["emitters"]:
        data.pop("emitters")
    else:
        envs = [i for i, e in enumerate(data["emitters"]) if e["type"] in ("constant", "envmap")]
        if len(envs) == 1 and envs[0] < len(data["emitters"]) - 1:
            # the environment before some point lights: Mitsuba's emitter order (by XML order)
            data["environment_index"] = envs[0]

    def relocate(exc: SceneError) -> SceneError:
        key = exc.key or ""
        m = re.match(r"(shapes|emitters)\[(\d+)\]", key)
        where = None
        if m:
            lines = shape_where if m.group(1) == "shapes" else emitter_where
            where = lines[int(m.group(2))]
        elif key.startswith("camera"):
            where = camera_where
        elif key.startswith("integrator"):
            where = integrator_where
        if where is None or (exc.file and exc.file != source):
            return exc
        return SceneError(exc.message, file=where, key=key, allowed=exc.allowed)

    return data, relocate


# -- the original XML for Mitsuba itself ------------------------------------------------
def _document(path, keep_sensor_only: bool = False) -> str:
    """The scene as one document written by Mitsuba's parser (after :func:`mitsuba_parse.parse`).

    Includes are inlined, ``$name`` defaults substituted, older versions upgraded; file
    names are made absolute (where Mitsuba's file resolver finds them), because a
    document loaded from a string resolves them against the working folder.
    """
    import mitsuba.parser as mpp

    parsed = mp.parse(path)
    exact: dict[str, str] = {}
    with mp.variant() as mi:
        T = mi.Properties.Type
        for n in parsed.state.nodes:
            props = n.props
            if "filename" in props.keys() and props.type("filename") == T.String:
                props["filename"] = str(parsed.resolve_file(props["filename"], n))
            # Mitsuba's writer turns a transform into scale, rotate and translate (a
            # sensor's into a lookat) where that matches within 1e-6, which re-parses to
            # another matrix (a 1e-7 translation dropped, scales within 1e-6 made
            # uniform): each transform goes through as its exact 4x4 matrix instead
            for k in list(props.keys()):
                if props.type(k) == T.Transform:
                    m = np.array(props[k].matrix, dtype=np.float64)
                    token = f"__samplerbench_transform_{len(exact)}__"
                    exact[token] = " ".join(f"{x:.17g}" for x in m.ravel())
                    del props[k]
                    props[k] = token
        if keep_sensor_only:
            root = parsed.state.root.props
            sensors = [k for k, c in parsed.children(parsed.state.root) if _tag(c) == "sensor"]
            if not sensors:
                raise SceneError("the scene has no <sensor>", file=parsed.source)
            for k in list(root.keys()):
                if k != sensors[0]:
                    del root[k]
        text = mpp.write_string(parsed.state)
    return re.sub(
        r'<string name="([^"]+)" value="(__samplerbench_transform_\d+__)"\s*/>',
        lambda g: f'<transform name="{g.group(1)}"><matrix value="{exact[g.group(2)]}"/></transform>',
        text,
    )


def original_scene_text(path) -> str:
    """The XML scene document of ``path`` for ``mitsuba.load_string``, as Mitsuba reads the file.

    The file and its includes are vetted by :func:`harness.scenes.mitsuba_parse.parse`
    and parsed by Mitsuba's parser, which writes the scene back as one document; the
    only change is that relative ``filename`` values are made absolute, which is where
    ``mitsuba.load_file`` would look for them.
    """
    return _document(path)


def emitter_order(path, scene) -> tuple[int, ...] | None:
    """Mitsuba's emitter list of the file ``path`` as indices into ``scene``'s emitters.

    Indices count :attr:`Scene.emitters <harness.scenes.spec.Scene.emitters>` (the area
    lights, in shape order), then the point lights, then the environment: the value of
    :attr:`Scene.emitter_order <harness.scenes.spec.Scene.emitter_order>`.  Light samples
    pick an emitter by its place in that list.  The file is loaded (``scalar_rgb``)
    with ``optimize=False`` and its ``emitters()`` read: the file's order, the same in
    every load and variant, as the conversion check renders the file
    (:func:`harness.survey.checks.original_scene`).  Mitsuba's default load instead
    moves a file's meshes into its ``merge`` shape, which lists them and their area
    lights in the order of a hash table keyed by pointers: another order in each load,
    in one process as in another, so no other load's order can be read off it.  Area lights are matched
    to the converted shapes by bounding box (the nearest of the shapes not yet matched:
    an analytic shape's tessellation lies a little inside its box), delta lights by
    their order, the environment by being one.  None where the scene has fewer than two
    emitters, or where the lists do not match (the file's order is then kept).
    """
    area = scene.emitters
    points = list(scene.point_lights)
    if len(area) + len(points) + (scene.environment is not None) < 2:
        return None
    text = original_scene_text(path)
    key = hashlib.sha256(text.encode()).hexdigest()
    if key not in _EMITTERS_FOUND:
        _EMITTERS_FOUND[key] = _loaded_emitters(text)
    found = _EMITTERS_FOUND[key]
    boxes = [(np.asarray(s.vertices, np.float64).min(0), np.asarray(s.vertices, np.float64).max(0)) for s in area]
    used: set[int] = set()
    order, k_point = [], 0
    for kind, lo, hi in found:
        if kind == "point":
            if k_point >= len(points):
                return None
            order.append(len(area) + k_point)
            k_point += 1
        elif kind == "environment":
            if scene.environment is None:
                return None
            order.append(len(area) + len(points))
        else:
            scale = max(float((hi - lo).max()), 1e-12)
            dist = [
                max(float(np.abs(b[0] - lo).max()), float(np.abs(b[1] - hi).max())) / scale if j not in used else np.inf
                for j, b in enumerate(boxes)
            ]
            j = int(np.argmin(dist)) if dist else -1
            if j < 0 or not dist[j] < 0.05:
                return None
            used.add(j)
            order.append(j)
    if sorted(order) != list(range(len(area) + len(points) + (scene.environment is not None))):
        return None
    return tuple(order)


#: what :func:`_loaded_emitters` found, by the sha256 of the document (a run loads a scene often)
_EMITTERS_FOUND: dict[str, list] = {}


def _loaded_emitters(text: str) -> list:
    """(kind, bbox min, bbox max) of each emitter of the document loaded by Mitsuba, in its order."""
    with mp.variant() as mi:
        import drjit as dr

        # OpenEXR's threaded reader waits forever on a pool of one thread (an envmap)
        threads = dr.thread_count()
        if threads < 2:
            dr.set_thread_count(2)
        try:
            # unmerged: the file's order (see emitter_order)
            loaded = mi.load_string(text, optimize=False)
        finally:
            if threads < 2:
                dr.set_thread_count(threads)
        found = []
        for em in loaded.emitters():
            shape = em.get_shape()
            if shape is not None:
                bb = shape.bbox()
                found.append(("area", np.array(bb.min, np.float64), np.array(bb.max, np.float64)))
            else:
                found.append(("environment" if em.is_environment() else "point", None, None))
        del loaded
    return found


def _xml_property(name: str, value) -> str:
    from xml.sax.saxutils import quoteattr

    if isinstance(value, bool):
        tag, text = "boolean", "true" if value else "false"
    elif isinstance(value, (int, np.integer)):
        tag, text = "integer", str(int(value))
    elif isinstance(value, (float, np.floating)):
        tag, text = "float", repr(float(value))
    else:
        tag, text = "string", str(value)
    return f"<{tag} name={quoteattr(name)} value={quoteattr(text)}/>"


def original_sensor_text(path, width: int, height: int, sampler: dict) -> str:
    """A document holding the first ``<sensor>`` of ``path`` with the harness's film and sampler.

    Mitsuba parses the sensor itself (its type, ``fov``, ``to_world``, lens, every
    ``$default``, in whichever included file it is).  Three things are replaced, the same the converter replaces: the
    film's ``width``/``height`` (the run's resolution), its reconstruction filter (the
    box filter both renderers use; RGB float32 output) and the ``<sampler>`` (``sampler``:
    a Mitsuba plugin dict of scalars, e.g. the bridge's).
    """
    from xml.etree.ElementTree import Element, fromstring, tostring
    from xml.sax.saxutils import quoteattr

    root = fromstring(_document(path, keep_sensor_only=True))
    sensor = root.find("sensor")
    # the <default>s Mitsuba's writer puts back (sample count, film size) substituted:
    # the document is the sensor alone
    defaults = {d.get("name"): d.get("value", "") for d in root.findall("default")}
    for e in sensor.iter():
        for k, v in e.attrib.items():
            e.set(k, re.sub(r"\$(\w+)", lambda m: defaults.get(m.group(1), m.group(0)), v))
    for c in list(root):
        root.remove(c)
    root.append(sensor)
    for c in sensor.findall("sampler"):
        sensor.remove(c)
    film = sensor.find("film")
    if film is None:
        film = Element("film", {"type": "hdrfilm"})
        sensor.append(film)
    for c in list(film):
        if c.tag == "rfilter" or c.get("name") in ("width", "height", "pixel_format", "component_format"):
            film.remove(c)
    for text in (
        _xml_property("width", int(width)),
        _xml_property("height", int(height)),
        _xml_property("pixel_format", "rgb"),
        _xml_property("component_format", "float32"),
        '<rfilter type="box"/>',
    ):
        film.append(fromstring(text))
    props = "".join(_xml_property(k, v) for k, v in sampler.items() if k != "type")
    sensor.append(fromstring(f"<sampler type={quoteattr(str(sampler['type']))}>{props}</sampler>"))
    return tostring(root, encoding="unicode")
