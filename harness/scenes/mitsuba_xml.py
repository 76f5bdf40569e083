"""Mitsuba 3 XML scenes -> the common scene spec (:class:`harness.scenes.spec.Scene`).

The file is parsed by :func:`harness.scenes.limits.parse_xml` first (defusedxml: DTDs,
entity declarations and external references are refused, nothing is ever resolved),
then read again with expat for line numbers, so that every error names
``file:line`` and the plugin's ``id``.  The supported subset is converted into the
same dictionary a YAML scene file gives and built by
:func:`harness.scenes.loader.parse_scene`, so both kinds of scene files obey one set
of checks (alpha > 0, IOR > 0, finite values, existing files, ...).

Supported (README "Mitsuba XML scenes" has the table):

=====================  ==========================================================
element                plugins and parameters
=====================  ==========================================================
``integrator``         ``path`` (``max_depth``, ``rr_depth``; ``hide_emitters`` false)
``sensor``             ``perspective``, ``thinlens`` (``fov``, ``fov_axis``,
                       ``aperture_radius``, ``focus_distance``, ``near_clip``,
                       ``to_world``; ``far_clip`` only at its default);
                       ``film`` ``hdrfilm`` (``width``, ``height``; any ``rfilter``
                       becomes the box filter both renderers use); ``sampler``
                       ignored (the harness supplies the samplers)
``bsdf``               ``diffuse`` (``reflectance``: rgb/float/``checkerboard``/
                       ``bitmap``), ``conductor``, ``roughconductor`` (``ggx``),
                       ``dielectric``, ``twosided`` around one of them
``shape``              ``obj``, ``ply``, ``serialized`` (``shape_index``),
                       ``rectangle``, ``cube``, ``disk``,
                       ``sphere`` (``center``, ``radius``), ``to_world``,
                       ``flip_normals``, nested ``area`` emitter
``emitter``            ``point``, ``constant``, ``envmap`` (``filename``, ``scale``,
                       ``to_world``), ``area`` inside a shape
``default``            ``$name`` substitution in attribute values
=====================  ==========================================================

Everything else (another plugin, a parameter the converter does not know, a
spectrum given by wavelengths, a named IOR or conductor preset) is refused with one
line naming the plugin, its ``id`` and the line.  Two conventions of the common
spec are applied with a warning, not silently: one-sided ``diffuse``/``conductor``
BSDFs become two-sided, and mesh vertex normals are ignored (face normals).
"""
from __future__ import annotations

import math
import re
import warnings
import xml.parsers.expat
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from harness import SceneError

from . import limits
from .transforms import rotation


@dataclass
class Node:
    """One XML element with the line it starts on."""

    tag: str
    attrib: dict
    line: int
    children: list = field(default_factory=list)

    def get(self, key, default=None):
        return self.attrib.get(key, default)


def _read_tree(path: Path) -> Node:
    """The element tree of ``path`` with line numbers (called after parse_xml vetted the file)."""
    root = Node("#document", {}, 0)
    stack = [root]
    p = xml.parsers.expat.ParserCreate()

    def start(tag, attrib):
        n = Node(tag, dict(attrib), p.CurrentLineNumber)
        stack[-1].children.append(n)
        stack.append(n)

    def end(tag):
        stack.pop()

    def refuse(*args):  # parse_xml refused these already; never expand anything here
        raise SceneError("XML entity declarations are not allowed in scene files", file=str(path))

    p.StartElementHandler = start
    p.EndElementHandler = end
    p.EntityDeclHandler = refuse
    p.StartDoctypeDeclHandler = refuse
    p.Parse(path.read_bytes(), True)
    if len(root.children) != 1:
        raise SceneError("expected one <scene> root element", file=str(path))
    return root.children[0]


_NUM = re.compile(r"[,\s]+")
_VALUE_TAGS = ("float", "integer", "boolean", "string", "rgb", "spectrum", "point", "vector",
               "transform", "ref", "bsdf", "texture", "emitter", "film", "sampler", "rfilter",
               "shape", "sensor", "integrator", "default")


class _Reader:
    def __init__(self, path: Path, source: str):
        self.path = path
        self.source = source
        self.defaults: dict[str, str] = {}
        self.bsdfs: dict[str, dict] = {}
        self.textures: dict[str, dict] = {}

    # -- errors -------------------------------------------------------------------------
    def error(self, node: Node, message: str, allowed: str | None = None) -> SceneError:
        what = f"<{node.tag}"
        if node.get("type"):
            what += f" type={node.get('type')!r}"
        if node.get("id"):
            what += f" id={node.get('id')!r}"
        if node.get("name"):
            what += f" name={node.get('name')!r}"
        return SceneError(f"{what}>: {message}", file=f"{self.source}:{node.line}", allowed=allowed)

    def unsupported(self, node: Node, allowed: str) -> SceneError:
        return self.error(node, f"unsupported Mitsuba plugin {node.get('type')!r} "
                                "(the converter never substitutes another)", allowed=allowed)

    # -- values -------------------------------------------------------------------------
    def attr(self, node: Node, key: str, required: bool = True):
        v = node.get(key)
        if v is None:
            if required:
                raise self.error(node, f"missing attribute {key!r}")
            return None
        def sub(m):
            name = m.group(1)
            if name not in self.defaults:
                raise self.error(node, f"undefined parameter ${name} (no <default name={name!r}>)")
            return self.defaults[name]
        return re.sub(r"\$([A-Za-z_][A-Za-z0-9_]*)", sub, v)

    def numbers(self, node: Node, key: str = "value") -> list[float]:
        text = self.attr(node, key).strip()
        try:
            return [float(x) for x in _NUM.split(text) if x]
        except ValueError:
            raise self.error(node, f"expected numbers in {key}={text!r}") from None

    def number_attr(self, node: Node, key: str, default: float) -> float:
        """One number from attribute ``key`` (``default`` where it is absent)."""
        v = self.attr(node, key, required=False)
        if v is None or v.strip() == "":
            return default
        try:
            return float(v)
        except ValueError:
            raise self.error(node, f"expected a number in {key}={v!r}") from None

    def params(self, node: Node, plugin_keys: dict) -> dict:
        """{name: child node} of a plugin's parameters; unknown names and tags refused.

        ``plugin_keys`` maps each accepted parameter name to the tags it may use.
        """
        out = {}
        for c in node.children:
            if c.tag == "ref" and "ref" in plugin_keys.get(c.get("name", "#ref"), ()):
                out[c.get("name", "#ref")] = c
                continue
            name = c.get("name")
            if c.tag in ("bsdf", "emitter", "film", "sampler", "rfilter", "texture", "transform") and name is None:
                name = "#" + c.tag
            if name not in plugin_keys:
                raise self.error(c, f"parameter {name or c.tag!r} of <{node.tag} type={node.get('type')!r}> "
                                    "is not supported by the converter",
                                 allowed=", ".join(k.lstrip("#") for k in plugin_keys) or "none")
            if c.tag not in plugin_keys[name]:
                raise self.error(c, f"parameter {name!r} given as <{c.tag}>",
                                 allowed=", ".join(f"<{t}>" for t in plugin_keys[name]))
            out[name] = c
        return out

    def scalar(self, node: Node) -> float:
        v = self.numbers(node)
        if len(v) != 1:
            raise self.error(node, "expected one number")
        return v[0]

    def integer(self, node: Node) -> int:
        x = self.scalar(node)
        if not math.isfinite(x) or x != int(x):
            raise self.error(node, "expected an integer")
        return int(x)

    def boolean(self, node: Node) -> bool:
        v = self.attr(node, "value").strip().lower()
        if v not in ("true", "false"):
            raise self.error(node, f"expected true or false, got {v!r}")
        return v == "true"

    def color(self, node: Node) -> list[float]:
        """An RGB triple from <rgb>, <float> or a uniform <spectrum value="x">."""
        if node.tag == "spectrum" and node.get("filename") is not None:
            raise self.error(node, "spectra from files are not supported (RGB scenes)")
        v = self.numbers(node)
        if node.tag == "spectrum" and ":" in (node.get("value") or ""):
            raise self.error(node, "spectra given by wavelengths are not supported (RGB scenes)")
        if len(v) == 1:
            return v * 3
        if len(v) == 3 and node.tag == "rgb":
            return v
        raise self.error(node, f"expected one or three numbers, got {len(v)}")

    def point(self, node: Node) -> list[float]:
        if node.get("value") is not None:
            v = self.numbers(node)
            if len(v) == 1:
                v = v * 3
        else:
            v = [self.number_attr(node, k, 0.0) for k in "xyz"]
        if len(v) != 3:
            raise self.error(node, "expected three coordinates")
        return v

    def transform(self, node: Node) -> np.ndarray:
        """4x4 matrix of a <transform>: each step left-multiplies (Mitsuba's order)."""
        m = np.eye(4)
        for c in node.children:
            if c.tag == "translate":
                t = np.eye(4)
                t[:3, 3] = self.point(c)
            elif c.tag == "scale":
                if c.get("value") is not None:
                    s = self.numbers(c)
                    s = s * 3 if len(s) == 1 else s
                else:
                    s = [self.number_attr(c, k, 1.0) for k in "xyz"]
                if len(s) != 3 or any(x == 0 for x in s):
                    raise self.error(c, "scale needs three non-zero factors")
                t = np.diag([*s, 1.0])
            elif c.tag == "rotate":
                axis = self.point(c)
                if np.linalg.norm(axis) == 0:
                    raise self.error(c, "rotation axis must be non-zero")
                if c.get("angle") is None:
                    raise self.error(c, "missing attribute 'angle'")
                t = rotation(axis, self.number_attr(c, "angle", 0.0))
            elif c.tag == "matrix":
                v = self.numbers(c)
                if len(v) not in (9, 16):
                    raise self.error(c, "matrix needs 9 or 16 numbers")
                t = np.eye(4)
                if len(v) == 9:
                    t[:3, :3] = np.reshape(v, (3, 3))
                else:
                    t = np.reshape(v, (4, 4))
            elif c.tag == "lookat":
                o, tg, up = (np.array(self.numbers(c, k)) if k != "up" or c.get("up") else np.array([0.0, 1.0, 0.0])
                             for k in ("origin", "target", "up"))
                if not len(o) == len(tg) == len(up) == 3:
                    raise self.error(c, "lookat needs three coordinates in origin, target and up")
                fwd = tg - o
                if not np.linalg.norm(fwd) > 0:
                    raise self.error(c, "lookat target equals origin")
                fwd /= np.linalg.norm(fwd)
                left = np.cross(up, fwd)
                if np.linalg.norm(left) == 0:
                    raise self.error(c, "up is parallel to target - origin")
                left /= np.linalg.norm(left)
                t = np.eye(4)
                t[:3, 0], t[:3, 1], t[:3, 2], t[:3, 3] = left, np.cross(fwd, left), fwd, o
            else:
                raise self.error(c, f"unsupported transform step <{c.tag}>",
                                 allowed="translate, scale, rotate, matrix, lookat")
            if not np.isfinite(t).all():
                raise self.error(c, "transform has NaN or infinite values")
            m = t @ m
        return m

    # -- plugins ------------------------------------------------------------------------
    def texture(self, node: Node) -> dict:
        typ = node.get("type")
        if typ == "checkerboard":
            p = self.params(node, {"color0": ("rgb", "float", "spectrum"), "color1": ("rgb", "float", "spectrum"),
                                   "to_uv": ("transform",)})
            d = {"type": "checkerboard"}
            for k in ("color0", "color1"):
                if k in p:
                    d[k] = self.color(p[k])
        elif typ == "bitmap":
            p = self.params(node, {"filename": ("string",), "raw": ("boolean",), "to_uv": ("transform",),
                                   "filter_type": ("string",), "wrap_mode": ("string",)})
            if "filename" not in p:
                raise self.error(node, "missing parameter 'filename'")
            for k, ok in (("filter_type", "bilinear"), ("wrap_mode", "repeat")):
                if k in p and self.attr(p[k], "value") != ok:
                    raise self.error(p[k], f"{k} {self.attr(p[k], 'value')!r} is not supported", allowed=ok)
            d = {"type": "bitmap", "file": self.attr(p["filename"], "value")}
            if "raw" in p:
                d["raw"] = self.boolean(p["raw"])
        else:
            raise self.unsupported(node, "checkerboard, bitmap")
        if "to_uv" in p:
            m = self.transform(p["to_uv"])
            if not np.allclose(m - np.diag(np.diag(m)), 0) or m[2, 2] != 1:
                raise self.error(p["to_uv"], "only a <scale> of u and v is supported in to_uv")
            d["uv_scale"] = [float(m[0, 0]), float(m[1, 1])]
        return d

    def bsdf(self, node: Node, wrapped: bool = False) -> dict:
        typ = node.get("type")
        if node.tag == "ref":
            rid = self.attr(node, "id")
            if rid not in self.bsdfs:
                raise self.error(node, f"reference to unknown BSDF id {rid!r}",
                                 allowed=", ".join(self.bsdfs) or "no BSDF defined before this line")
            return self.bsdfs[rid]
        if typ == "twosided":
            inner = [c for c in node.children if c.tag in ("bsdf", "ref")]
            if len(inner) != 1 or len(node.children) != 1:
                raise self.error(node, "twosided takes exactly one nested <bsdf> (one for both sides)")
            d = self.bsdf(inner[0], wrapped=True)
            if d["type"] == "dielectric":
                raise self.error(node, "a twosided dielectric is not supported")
            return d
        if typ == "diffuse":
            p = self.params(node, {"reflectance": ("rgb", "float", "spectrum", "texture", "ref")})
            d = {"type": "diffuse", "albedo": 0.5}
            r = p.get("reflectance")
            if r is not None and r.tag == "texture":
                d = self.texture(r)
            elif r is not None and r.tag == "ref":
                rid = self.attr(r, "id")
                if rid not in self.textures:
                    raise self.error(r, f"reference to unknown texture id {rid!r}")
                d = dict(self.textures[rid])
            elif r is not None:
                d["albedo"] = self.color(r)
        elif typ in ("conductor", "roughconductor"):
            keys = {"eta": ("rgb", "float", "spectrum"), "k": ("rgb", "float", "spectrum"),
                    "material": ("string",)}
            if typ == "roughconductor":
                keys.update(alpha=("float",), distribution=("string",), sample_visible=("boolean",))
            p = self.params(node, keys)
            if "material" in p and self.attr(p["material"], "value") != "none":
                raise self.error(p["material"], f"named conductor presets ({self.attr(p['material'], 'value')!r}) "
                                                "are not converted", allowed="'none', or eta and k as RGB")
            d = {"type": typ}
            for k in ("eta", "k"):
                if k in p:
                    d[k] = self.color(p[k])
            if typ == "roughconductor":
                dist = self.attr(p["distribution"], "value") if "distribution" in p else "beckmann"
                if dist != "ggx":
                    raise self.error(p.get("distribution", node), f"microfacet distribution {dist!r} "
                                     "is not supported (Mitsuba's default is beckmann)", allowed="ggx")
                if "sample_visible" in p and not self.boolean(p["sample_visible"]):
                    raise self.error(p["sample_visible"], "only visible-normal sampling is supported",
                                     allowed="true")
                if "alpha" in p:
                    d["alpha"] = self.scalar(p["alpha"])
        elif typ == "dielectric":
            p = self.params(node, {"int_ior": ("float",), "ext_ior": ("float",)})
            d = {"type": "dielectric"}
            for k in ("int_ior", "ext_ior"):
                if k in p:
                    d[k] = self.scalar(p[k])
        else:
            raise self.unsupported(node, "diffuse, conductor, roughconductor (ggx), dielectric, twosided")
        if not wrapped and typ in ("diffuse", "conductor", "roughconductor"):
            warnings.warn(f"{self.source}:{node.line}: one-sided <bsdf type={typ!r}> converted to two-sided "
                          "(the common scene spec's convention; back faces differ from Mitsuba's)",
                          stacklevel=2)
        return d

    def emitter(self, node: Node) -> dict:
        typ = node.get("type")
        if typ == "point":
            p = self.params(node, {"position": ("point", "vector"), "intensity": ("rgb", "float", "spectrum"),
                                   "to_world": ("transform",)})
            pos = np.zeros(3)
            if "position" in p:
                pos = np.array(self.point(p["position"]))
            if "to_world" in p:
                m = self.transform(p["to_world"])
                pos = m[:3, :3] @ pos + m[:3, 3]
            return {"type": "point", "position": pos.tolist(),
                    "intensity": self.color(p["intensity"]) if "intensity" in p else 1.0}
        if typ == "constant":
            p = self.params(node, {"radiance": ("rgb", "float", "spectrum")})
            return {"type": "constant", "radiance": self.color(p["radiance"]) if "radiance" in p else 1.0}
        if typ == "envmap":
            p = self.params(node, {"filename": ("string",), "scale": ("float",), "to_world": ("transform",)})
            if "filename" not in p:
                raise self.error(node, "missing parameter 'filename'")
            d = {"type": "envmap", "file": self.attr(p["filename"], "value")}
            if "scale" in p:
                d["scale"] = self.scalar(p["scale"])
            if "to_world" in p:
                d["to_world"] = [{"matrix": self.transform(p["to_world"]).tolist()}]
            return d
        raise self.unsupported(node, "point, constant, envmap (area inside a <shape>)")

    def shape(self, node: Node) -> dict:
        typ = node.get("type")
        keys = {"to_world": ("transform",), "flip_normals": ("boolean",), "#bsdf": ("bsdf",),
                "#ref": ("ref",), "#emitter": ("emitter",)}
        if typ in ("obj", "ply", "serialized"):
            keys.update(filename=("string",), face_normals=("boolean",))
        if typ == "serialized":
            keys.update(shape_index=("integer",))
        elif typ == "sphere":
            keys.update(center=("point",), radius=("float",))
        elif typ not in ("obj", "ply", "rectangle", "cube", "disk"):
            raise self.unsupported(node, "obj, ply, serialized, rectangle, cube, disk, sphere")
        p = self.params(node, keys)
        d = {"type": typ, "name": node.get("id") or f"{typ}@{node.line}"}
        if typ in ("obj", "ply", "serialized"):
            if "filename" not in p:
                raise self.error(node, "missing parameter 'filename'")
            d = {"type": "mesh", "name": d["name"], "file": self.attr(p["filename"], "value")}
            if typ == "serialized":
                if not d["file"].lower().endswith(".serialized"):
                    raise self.error(p["filename"], "a serialized mesh file must be named *.serialized")
                d["shape_index"] = self.integer(p["shape_index"]) if "shape_index" in p else 0
            if not ("face_normals" in p and self.boolean(p["face_normals"])):
                warnings.warn(f"{self.source}:{node.line}: <shape type={typ!r}>: vertex normals are not used "
                              "(the common scene spec shades with face normals)", stacklevel=2)
        m = self.transform(p["to_world"]) if "to_world" in p else np.eye(4)
        if typ == "sphere":
            r = self.scalar(p["radius"]) if "radius" in p else 1.0
            c = self.point(p["center"]) if "center" in p else [0.0, 0.0, 0.0]
            if not r > 0:
                raise self.error(p["radius"], f"radius must be positive, got {r}")
            pre = np.diag([r, r, r, 1.0])
            pre[:3, 3] = c
            m = m @ pre
        d["to_world"] = [{"matrix": m.tolist()}]
        if "flip_normals" in p:
            d["flip_normals"] = self.boolean(p["flip_normals"])
        b = p.get("#bsdf", p.get("#ref"))
        d["material"] = self.bsdf(b) if b is not None else {"type": "diffuse", "albedo": 0.5}
        if "#emitter" in p:
            e = p["#emitter"]
            if e.get("type") != "area":
                raise self.unsupported(e, "area (inside a shape)")
            ep = self.params(e, {"radiance": ("rgb", "float", "spectrum")})
            d["emitter"] = {"radiance": self.color(ep["radiance"]) if "radiance" in ep else 1.0}
        d["_line"] = node.line
        return d

    def sensor(self, node: Node, out: dict) -> None:
        typ = node.get("type")
        if typ not in ("perspective", "thinlens"):
            raise self.unsupported(node, "perspective, thinlens")
        p = self.params(node, {"fov": ("float",), "fov_axis": ("string",), "focal_length": ("string", "float"),
                               "to_world": ("transform",),
                               "aperture_radius": ("float",), "focus_distance": ("float",),
                               "near_clip": ("float",), "far_clip": ("float",),
                               "#film": ("film",), "#sampler": ("sampler",)})
        m = self.transform(p["to_world"]) if "to_world" in p else np.eye(4)
        r = m[:3, :3]
        if not np.allclose(r.T @ r, np.eye(3), atol=1e-5) or np.linalg.det(r) < 0:
            raise self.error(p.get("to_world", node), "the sensor's to_world must be a rotation and translation "
                             "(Mitsuba refuses scale factors too)")
        o = m[:3, 3]
        cam = {"origin": o.tolist(), "target": (o + r[:, 2]).tolist(), "up": r[:, 1].tolist()}
        if "fov" in p:
            if "focal_length" in p:
                raise self.error(p["focal_length"], "give either fov or focal_length, not both")
            cam["fov"] = self.scalar(p["fov"])
            cam["fov_axis"] = self.attr(p["fov_axis"], "value").lower() if "fov_axis" in p else "x"
        else:
            cam["fov"], cam["fov_axis"] = self.focal_length_fov(p.get("focal_length"))
        if "near_clip" in p:
            cam["near_clip"] = self.scalar(p["near_clip"])
        if "far_clip" in p and self.scalar(p["far_clip"]) != 1e4:
            raise self.error(p["far_clip"], "far_clip is not supported", allowed="10000 (Mitsuba's default)")
        if typ == "thinlens":
            cam["type"] = "thinlens"
            for k in ("aperture_radius", "focus_distance"):
                if k not in p:
                    raise self.error(node, f"missing parameter {k!r}")
                cam[k] = self.scalar(p[k])
        w, h = 768, 576                                    # Mitsuba's hdrfilm defaults
        if "#film" in p:
            f = p["#film"]
            if f.get("type") != "hdrfilm":
                raise self.unsupported(f, "hdrfilm")
            fp = self.params(f, {"width": ("integer",), "height": ("integer",), "#rfilter": ("rfilter",),
                                 "pixel_format": ("string",), "component_format": ("string",)})
            w = self.integer(fp["width"]) if "width" in fp else w
            h = self.integer(fp["height"]) if "height" in fp else h
        cam["resolution"] = [w, h]
        out["camera"] = cam
        out["_camera_line"] = node.line

    def focal_length_fov(self, node: Node | None) -> tuple[float, str]:
        """(fov, 'diagonal') of a ``focal_length`` (Mitsuba's default "50mm") on a 36 x 24 mm film.

        Mitsuba's sensors measure the field of view of a focal length along the film's
        diagonal (``parse_fov`` in its ``sensor.h``; a test compares with the loaded sensor).
        """
        text = "50mm" if node is None else self.attr(node, "value").strip()
        try:
            f = float(text[:-2] if text.lower().endswith("mm") else text)
        except ValueError:
            raise self.error(node, f"expected a focal length such as '50mm', got {text!r}") from None
        if not (math.isfinite(f) and f > 0):
            raise self.error(node, f"focal length must be positive, got {text!r}")
        return math.degrees(2 * math.atan(math.hypot(36.0, 24.0) / (2 * f))), "diagonal"

    def integrator(self, node: Node, out: dict) -> None:
        if node.get("type") != "path":
            raise self.unsupported(node, "path")
        p = self.params(node, {"max_depth": ("integer",), "rr_depth": ("integer",), "hide_emitters": ("boolean",)})
        if "hide_emitters" in p and self.boolean(p["hide_emitters"]):
            raise self.error(p["hide_emitters"], "hide_emitters is not supported", allowed="false")
        integ = {}
        for k in ("max_depth", "rr_depth"):
            if k in p:
                integ[k] = self.integer(p[k])
        out["integrator"] = integ

    def scene(self, root: Node) -> dict:
        if root.tag != "scene":
            raise self.error(root, "the root element must be <scene>")
        out: dict = {"name": self.path.stem, "shapes": [], "emitters": [], "_emitter_lines": []}
        for c in root.children:
            if c.tag == "default":
                self.defaults[self.attr(c, "name")] = self.attr(c, "value")
            elif c.tag == "integrator":
                self.integrator(c, out)
            elif c.tag == "sensor":
                self.sensor(c, out)
            elif c.tag == "bsdf":
                bid = c.get("id")
                if bid is None:
                    raise self.error(c, "a top-level <bsdf> needs an id")
                self.bsdfs[bid] = self.bsdf(c)
            elif c.tag == "texture":
                tid = c.get("id")
                if tid is None:
                    raise self.error(c, "a top-level <texture> needs an id")
                self.textures[tid] = self.texture(c)
            elif c.tag == "shape":
                out["shapes"].append(self.shape(c))
            elif c.tag == "emitter":
                out["emitters"].append(self.emitter(c))
                out["_emitter_lines"].append(c.line)
            else:
                raise self.error(c, f"unsupported element <{c.tag}>",
                                 allowed="default, integrator, sensor, bsdf, texture, shape, emitter")
        if "camera" not in out:
            raise self.error(root, "the scene has no <sensor>")
        return out


def read_xml(path, source: str | None = None):
    """The YAML-spec dict of a Mitsuba 3 XML scene file, and a function that relocates errors.

    :func:`harness.scenes.loader.load_scene` builds the scene from the dict with
    ``parse_scene`` (the same checks as YAML scenes) and passes a SceneError it raises
    through the returned function, which names the XML line of the element the spec
    key came from.

    Raises
    ------
    harness.SceneError
        One line: ``file:line``, the plugin and its id, what is wrong or unsupported.
    """
    path = Path(path)
    source = source or str(path)
    limits.parse_xml(path, file=source)         # refuses DTDs / entities / external references
    reader = _Reader(path, source)
    data = reader.scene(_read_tree(path))
    shape_lines = [s.pop("_line") for s in data["shapes"]]
    emitter_lines = data.pop("_emitter_lines")
    camera_line = data.pop("_camera_line")
    if not data["emitters"]:
        data.pop("emitters")

    def relocate(exc: SceneError) -> SceneError:
        key = exc.key or ""
        m = re.match(r"(shapes|emitters)\[(\d+)\]", key)
        line = None
        if m:
            lines = shape_lines if m.group(1) == "shapes" else emitter_lines
            line = lines[int(m.group(2))]
        elif key.startswith("camera"):
            line = camera_line
        if line is None or (exc.file and exc.file != source):
            return exc
        return SceneError(exc.message, file=f"{source}:{line}", key=key, allowed=exc.allowed)

    return data, relocate


# -- the original XML for Mitsuba itself ------------------------------------------------
def _absolute_filenames(root, base: Path) -> None:
    # Mitsuba resolves relative names against its file resolver, not the XML's folder,
    # when a document is loaded from a string: make them absolute (a $name in one is
    # the file's <default> value, as Mitsuba substitutes it), and touch nothing else
    defaults = {d.get("name"): d.get("value", "") for d in root.findall("default")}
    for e in root.iter("string"):
        if e.get("name") == "filename" and e.get("value"):
            value = re.sub(r"\$(\w+)", lambda m: defaults.get(m.group(1), m.group(0)), e.get("value"))
            p = Path(value)
            e.set("value", value if p.is_absolute() or "$" in value else str(base / p))


def original_scene_text(path) -> str:
    """The XML scene document of ``path`` for ``mitsuba.load_string``, as the file says it.

    The file is vetted by :func:`harness.scenes.limits.parse_xml` (no DTD, entity or
    external reference); the only change is that relative ``filename`` values are made
    absolute (relative to the file's folder), which is where ``mitsuba.load_file`` would
    look for them.
    """
    from xml.etree.ElementTree import tostring

    path = Path(path)
    root = limits.parse_xml(path)
    _absolute_filenames(root, path.resolve().parent)
    return tostring(root, encoding="unicode")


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
    ``$default``).  Three things are replaced, the same the converter replaces: the
    film's ``width``/``height`` (the run's resolution), its reconstruction filter (the
    box filter both renderers use; RGB float32 output) and the ``<sampler>`` (``sampler``:
    a Mitsuba plugin dict of scalars, e.g. the bridge's).
    """
    from xml.etree.ElementTree import Element, fromstring, tostring
    from xml.sax.saxutils import quoteattr

    path = Path(path)
    root = limits.parse_xml(path)
    sensor = root.find("sensor")
    if sensor is None:
        raise SceneError("the scene has no <sensor>", file=str(path))
    keep = [c for c in root if c.tag == "default"]
    for c in list(root):
        root.remove(c)
    for c in keep:
        root.append(c)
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
    for text in (_xml_property("width", int(width)), _xml_property("height", int(height)),
                 _xml_property("pixel_format", "rgb"), _xml_property("component_format", "float32"),
                 '<rfilter type="box"/>'):
        film.append(fromstring(text))
    props = "".join(_xml_property(k, v) for k, v in sampler.items() if k != "type")
    sensor.append(fromstring(f"<sampler type={quoteattr(str(sampler['type']))}>{props}</sampler>"))
    _absolute_filenames(root, path.resolve().parent)
    return tostring(root, encoding="unicode")
