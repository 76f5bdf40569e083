"""One scene's row of ``samplerbench scenes``: load, render, check (runs in a worker).

:func:`survey_scene` never raises for a scene's own problems: a refusal (the loader's
or a renderer's one line) becomes the row's ``reason`` and ``plugin``; only a bug
would escape (the runner turns that into an ``error`` row with its last line).
"""

from __future__ import annotations

import re
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

#: conversion-check bound: Mitsuba tracing the same paths through the converted and
#: the original scene differs by float rounding only (relative RMSE)
CONVERSION_RTOL = 1e-4
#: agreement bars for two converged references (channel means, share of |z| < 4)
MEAN_RTOL = 0.01
Z4_SHARE = 0.97
#: the shared sampler the conversion check traces with on both sides
CHECK_SAMPLER = "random"


@dataclass(frozen=True)
class Settings:
    """What every row is measured with (part of the cache key)."""

    size: int = 16
    #: samples per pixel of the conversion check's renders
    check_spp: int = 4
    #: total samples per pixel of each agreement reference, in ``batches`` batches
    spp: int = 4
    batches: int = 4
    #: apply Mitsuba's render test where the folder has references
    refs: bool = True
    #: write thumbnails (PNG) under the images folder
    images: bool = True

    def to_dict(self) -> dict:
        return asdict(self)


def rel_rmse(a, b) -> float:
    """RMSE of ``a - b`` over the mean magnitude of ``b`` (inf where ``b`` is black and ``a`` not)."""
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    rmse = float(np.sqrt(np.mean((a - b) ** 2)))
    scale = float(np.abs(b).mean())
    if scale == 0.0:
        return 0.0 if rmse == 0.0 else float("inf")
    return rmse / scale


_PLUGIN = re.compile(r"<(\w+)(?: type='([^']*)')?(?: id='[^']*')?(?: name='([^']*)')?")
_QUOTED = re.compile(r"(?:plugin|material|shape|emitter|element) '?<?([\w.-]+)")


def plugin_of(message: str) -> str:
    """The plugin a refusal line names (``shape obj``, ``bsdf plastic``, ``include``, a
    parameter as ``float far_clip``), or ''."""
    m = _PLUGIN.search(message)
    if m:
        if m.group(2):
            return f"{m.group(1)} {m.group(2)}"
        return f"{m.group(1)} {m.group(3)}" if m.group(3) else m.group(1)
    m = _QUOTED.search(message)
    return m.group(1) if m else ""


def one_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return (text[0] if text else type(exc).__name__)[:400]


#: Mitsuba shape classes whose triangles the converted scene has as they are (mesh files,
#: in their own vertex and face order)
EXACT_SHAPES = ("Mesh", "OBJMesh", "PLYMesh", "SerializedMesh")


def approximated_shapes(mscene) -> list:
    """Mitsuba's shapes of the original file that the converted scene does not have as they are.

    Analytic shapes (``sphere``, ``disk``, ``cylinder``) become triangle meshes,
    Mitsuba's built-in meshes (``rectangle``, ``cube``) become the converter's own
    triangles (the same surface, but an emitter sample lands elsewhere on it, so Mitsuba
    does not trace the same paths through both scenes).  Mesh files keep their vertex
    normals in the conversion.
    """
    return [sh for sh in mscene.shapes() if sh.class_name() not in EXACT_SHAPES]


def _approximations(mscene) -> list[str]:
    counts: dict[str, int] = {}
    for sh in approximated_shapes(mscene):
        kind = sh.class_name().lower() + (" (triangle mesh)" if not sh.is_mesh() else " (own triangles)")
        counts[kind] = counts.get(kind, 0) + 1
    return [f"{k.split(' ')[0]} x{n} {k.split(' ', 1)[1]}" for k, n in sorted(counts.items())]


def swapped_scene(mi, original, converted) -> tuple[object, int]:
    """Mitsuba's objects of the original file, with each approximated shape swapped for
    the converted scene's triangle mesh of it (matched by bounding box).

    Each swapped mesh keeps the original shape's BSDF object and its area emitter's
    radiance.  Everything else (mesh files, environment and point emitters) is the
    original's own object.  Mitsuba rendering this scene and our
    converted scene traces the same paths when the conversion is exact; against the
    original file it measures the approximation alone.  Returns ``(scene, swapped)``;
    raises LookupError when an approximated shape has no converted mesh of its size.
    """
    from harness.renderers.mitsuba.conversion import mesh_from_shape

    shapes = list(converted.shapes)
    boxes = [(np.asarray(s.vertices, np.float64).min(0), np.asarray(s.vertices, np.float64).max(0)) for s in shapes]
    used: set[int] = set()
    # an instance's flattened copies are named "<instance>/<shape>" by the XML import: an
    # Instance of the original is swapped for all the copies of one instance, matched in
    # file order (the converter's meshes and BSDFs: the group's own BSDF objects are not
    # reachable through Mitsuba's Instance)
    groups: dict[str, list[int]] = {}
    for j, sh in enumerate(shapes):
        if "/" in sh.name:
            groups.setdefault(sh.name.rsplit("/", 1)[0], []).append(j)
    grouped = {j for js in groups.values() for j in js}
    used_groups: set[str] = set()
    group_boxes = {
        g: (np.min([boxes[j][0] for j in js], 0), np.max([boxes[j][1] for j in js], 0)) for g, js in groups.items()
    }
    d: dict = {"type": "scene"}
    swapped = 0
    # the original's emitter list kept (light samples pick by it; load_dict with
    # optimize=False keeps the dict's order): each emitter, or the shape carrying it,
    # in the original's order, then the other shapes
    all_shapes = list(original.shapes())
    index = {id(sh): i for i, sh in enumerate(all_shapes)}
    ordered = []
    for em in original.emitters():
        sh = em.get_shape()
        ordered.append(("shape", index[id(sh)], sh) if sh is not None and id(sh) in index else ("emitter", 0, em))
    placed = {i for kind, i, _ in ordered if kind == "shape"}
    ordered += [("shape", i, sh) for i, sh in enumerate(all_shapes) if i not in placed]
    for k, (kind, i, sh) in enumerate(ordered):
        if kind == "emitter":
            d[f"emitter_{k:04d}"] = sh  # environment, point, directional...: the original's own
            continue
        if sh.class_name() in EXACT_SHAPES:
            d[f"shape_{i:04d}"] = sh  # a mesh file, vertex normals included, as converted
            continue
        bb = sh.bbox()
        lo, hi = np.array(bb.min, np.float64), np.array(bb.max, np.float64)
        scale = max(float((hi - lo).max()), 1e-12)
        if sh.class_name() == "Instance":
            # the k-th instance of the file is the k-th group of copies (both in file
            # order); Mitsuba's box of an instance (its group's box, transformed, boxed
            # again) holds the copies' box
            g = next((g for g in groups if g not in used_groups), None)
            if g is not None:
                blo, bhi = group_boxes[g]
                tol = 1e-4 * scale
                if np.any(blo < lo - tol) or np.any(bhi > hi + tol):
                    g = None
            if g is None:
                raise LookupError(f"no flattened copies match the instance {sh.id()!r}")
            used_groups.add(g)
            for n, j in enumerate(groups[g]):
                d[f"shape_{i:04d}_{n:04d}"] = mesh_from_shape(mi, shapes[j])
            swapped += 1
            continue
        best, dist = None, 0.05  # a tessellated sphere's box is at most a few % inside
        for j, (blo, bhi) in enumerate(boxes):
            e = max(float(np.abs(blo - lo).max()), float(np.abs(bhi - hi).max())) / scale
            if j not in used and j not in grouped and e < dist:
                best, dist = j, e
        if best is None:
            raise LookupError(f"no converted mesh matches the {sh.class_name().lower()} {sh.id()!r}")
        used.add(best)
        spec = shapes[best]
        d[f"shape_{i:04d}"] = _mesh_copy(mi, sh, (spec.vertices, spec.faces, spec.uv, spec.normals), spec.emitter)
        swapped += 1
    return mi.load_dict(d, optimize=False), swapped


def _radiance(mi, emitter, fallback):
    """The uniform RGB radiance of an area emitter (Mitsuba's own value), else ``fallback``."""
    params = mi.traverse(emitter)
    if "radiance.value" in params.keys():
        return [float(x) for x in np.ravel(np.array(params["radiance.value"]))][:3] * (
            3 if np.size(params["radiance.value"]) == 1 else 1
        )
    if fallback is None:
        raise LookupError(f"the area emitter {emitter.id()!r} has no uniform radiance")
    return [float(x) for x in fallback]


def _mesh_copy(mi, sh, arrays, spec_emitter=None):
    """A ``mi.Mesh`` of ``arrays`` (vertices, faces, uvs, vertex normals or None) with ``sh``'s
    BSDF and (uniform) area emission."""
    import drjit as dr

    v, f, uv, normals = arrays
    props = mi.Properties()
    props["bsdf"] = sh.bsdf()
    if sh.emitter() is not None:
        props["emitter"] = mi.load_dict(
            {"type": "area", "radiance": {"type": "rgb", "value": _radiance(mi, sh.emitter(), spec_emitter)}}
        )
    mesh = mi.Mesh(
        f"swapped_{sh.id()}",
        len(v),
        len(f),
        props=props,
        has_vertex_normals=normals is not None,
        has_vertex_texcoords=uv is not None,
    )
    params = mi.traverse(mesh)
    params["vertex_positions"] = dr.ravel(mi.TensorXf(np.ascontiguousarray(v, np.float32)))
    params["faces"] = dr.ravel(mi.TensorXu(np.ascontiguousarray(f, np.uint32)))
    if uv is not None:
        params["vertex_texcoords"] = dr.ravel(mi.TensorXf(np.ascontiguousarray(uv, np.float32)))
    if normals is not None:
        params["vertex_normals"] = dr.ravel(mi.TensorXf(np.ascontiguousarray(normals, np.float32)))
    params.update()
    return mesh


def original_scene(mxml, scene):
    """Mitsuba's objects of the XML file of ``scene``, loaded by ``mxml``'s variant with
    ``optimize=False``: the file's shapes and emitters in the file's order.

    Mitsuba's default load merges the file's meshes (its ``merge`` shape), which lists
    them, and their area lights, in the order of a hash table keyed by pointers: another
    order in each load, so another emitter picked by the same light sample.  Without the
    merge the order is the file's in every load and variant, the order the conversion
    takes (:func:`harness.scenes.mitsuba_xml.emitter_order`), and the check compares the
    same paths in every process.  Cached on ``mxml`` by the document's sha256.
    """
    import hashlib

    from harness.scenes.mitsuba_xml import original_scene_text

    text = original_scene_text(mxml._xml_path(scene))
    cache = mxml.__dict__.setdefault("_unmerged_scenes", {})
    mi = mxml._mitsuba()
    key = f"{mxml.variant}:{hashlib.sha256(text.encode()).hexdigest()}"
    if key not in cache:
        import drjit as dr

        # OpenEXR's threaded reader waits forever on a pool of one thread (an envmap)
        threads = dr.thread_count()
        if threads < 2:
            dr.set_thread_count(2)
        try:
            cache[key] = mi.load_string(text, optimize=False)
        finally:
            if threads < 2:
                dr.set_thread_count(threads)
    return cache[key]


def original_renderer(mxml, scene):
    """A renderer like ``mxml`` (``scene_source='xml'``) that renders :func:`original_scene`."""
    return _fixed_scene_renderer(mxml, original_scene(mxml, scene))


def _fixed_scene_renderer(renderer, mscene):
    """A Mitsuba renderer like ``renderer`` (same class and options) that renders ``mscene``."""

    class Fixed(type(renderer)):
        def mitsuba_scene(self, scene, scene_hash=None):
            return mscene

    return Fixed(scene_source=renderer.scene_source)


def compare_conversion(scene, mxml, conv, orig, spp: int, seed: int = 0) -> dict:
    """The conversion check's figures from Mitsuba's renders of the converted scene
    (``conv``) and of the original file (``orig``: :func:`original_renderer` of
    ``mxml``, the file's objects in the file's order), same sampler and seed.

    Where the original has approximated shapes (:func:`approximated_shapes`) the
    conversion is measured against Mitsuba's own objects with those shapes swapped for
    the converted meshes (:func:`swapped_scene`), and the approximation alone as that
    render against ``orig``.  Keys: ``conversion_rel_rmse``, ``conversion_ok``,
    ``conversion_spp``, ``approximated``, ``approximation_rel_rmse``, ``note``.
    """
    original = original_scene(mxml, scene)
    out = {"approximated": "; ".join(_approximations(original))}
    exact = orig
    if out["approximated"]:
        try:
            import mitsuba as mi  # the variant the renderer set

            fixed, _ = swapped_scene(mi, original, scene)
            exact = _fixed_scene_renderer(mxml, fixed).render(scene, CHECK_SAMPLER, {}, spp, seed)
            out["approximation_rel_rmse"] = rel_rmse(exact.pixels, orig.pixels)
        except LookupError as exc:
            out["note"] = f"conversion measured with the approximated shapes: {one_line(exc)}"
    out["conversion_rel_rmse"] = rel_rmse(conv.pixels, exact.pixels)
    out["conversion_spp"] = int(spp)
    out["conversion_ok"] = bool(out["conversion_rel_rmse"] <= CONVERSION_RTOL)
    return out


def means_agree(ratios, mean_a, mean_b) -> bool:
    """Every channel's mean ratio within :data:`MEAN_RTOL` of 1, or the channel 0 in both
    images (a scene with no blue light: both renderers give exactly 0 there, whose
    ratio is undefined)."""
    ma, mb = np.asarray(mean_a, np.float64), np.asarray(mean_b, np.float64)
    return bool(
        all(
            (np.isfinite(r) and abs(r - 1) <= MEAN_RTOL) or (not ma[..., c].any() and not mb[..., c].any())
            for c, r in enumerate(ratios)
        )
    )


def _reference(renderer, scene, sampler: str, spp: int, batches: int):
    from harness.metrics.reference import Reference

    per = max(1, spp // batches)
    images = [renderer.render(scene, sampler, {}, per, seed) for seed in range(batches)]
    return Reference.from_batches(images, spp=per, metadata={"renderer": renderer.name})


def _png(path: Path, pixels, exposure: float) -> str:
    from harness.images import write_png

    path.parent.mkdir(parents=True, exist_ok=True)
    write_png(path, np.nan_to_num(np.asarray(pixels, np.float32)), exposure=exposure)
    return path.name


def _exposure(pixels) -> float:
    """Stops that put the image's 99th-percentile luminance near 1 (shared by a row's thumbnails)."""
    from harness.images import luminance

    lum = luminance(np.asarray(pixels, np.float64))
    hi = float(np.percentile(lum, 99)) if lum.size else 0.0
    return float(np.clip(-np.log2(hi), -20, 20)) if hi > 0 else 0.0


def survey_scene(path, settings: Settings, image_dir: Path | None = None) -> dict:
    """The row of one XML scene (see :mod:`harness.survey`)."""
    from harness import UserError
    from harness.renderers import get_renderer
    from harness.scenes import load_scene

    path = Path(path)
    t0 = time.perf_counter()
    row: dict = {
        "status": "refused",
        "reason": "",
        "plugin": "",
        "embree": "",
        "mitsuba": "",
        "mitsuba_xml": "",
        "approximated": "",
    }
    images: dict[str, np.ndarray] = {}
    s = settings

    def refuse(where: str, exc: BaseException) -> None:
        line = one_line(exc)
        row[where] = f"refused: {line}"
        if not row["reason"]:
            row["reason"], row["plugin"] = line, plugin_of(line)

    import warnings

    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            scene = load_scene(path, resolution=s.size)
        # what the conversion changes, in the loader's own words (one-sided BSDFs, normals)
        row["notes"] = "; ".join(dict.fromkeys(one_line(w.message) for w in caught))
    except UserError as exc:
        refuse("embree", exc)
        row["mitsuba"] = row["mitsuba_xml"] = row["embree"]
        row["seconds"] = time.perf_counter() - t0
        return row

    embree = get_renderer("embree")
    mconv = get_renderer("mitsuba", scene_source="converted")
    mxml = get_renderer("mitsuba", scene_source="xml")

    # the conversion check: the same paths through both scenes
    conv = orig = None
    try:
        # the file's objects in the file's order (Mitsuba's merged load orders them anew
        # in each load): the same paths in every process
        orig = original_renderer(mxml, scene).render(scene, CHECK_SAMPLER, {}, s.check_spp, 0)
        row["mitsuba_xml"] = "ok"
    except UserError as exc:
        refuse("mitsuba_xml", exc)
    try:
        conv = mconv.render(scene, CHECK_SAMPLER, {}, s.check_spp, 0)
        row["mitsuba"] = "ok"
    except UserError as exc:
        refuse("mitsuba", exc)
    if conv is not None and orig is not None:
        found = compare_conversion(scene, mxml, conv, orig, s.check_spp)
        note = found.pop("note", "")
        row["notes"] = "; ".join(x for x in (row.get("notes"), note) if x)
        row.update(found)

    # embree against Mitsuba on the original file: two independent references
    ra = rb = None
    try:
        ra = _reference(embree, scene, embree.reference_sampler, s.spp, s.batches)
        row["embree"] = "ok"
        images["embree"] = ra.mean
    except UserError as exc:
        refuse("embree", exc)
    if orig is not None:
        try:
            rb = _reference(mxml, scene, mxml.reference_sampler, s.spp, s.batches)
            images["xml"] = rb.mean
        except UserError as exc:
            refuse("mitsuba_xml", exc)
    if conv is not None:
        images["mitsuba"] = conv.pixels
    if ra is not None and rb is not None:
        from harness.metrics.agreement import reference_agreement

        ag = reference_agreement(ra, rb, scene.name, "embree", "mitsuba-xml")
        ratios = [ag[f"mean_ratio_{c}"] for c in "rgb"]
        row.update({f"mean_ratio_{c}": r for c, r in zip("rgb", ratios)})
        row["z4_share"] = ag["z4_share"]
        row["agreement_spp"] = ra.spp * ra.batches
        row["means_ok"] = means_agree(ratios, ra.mean, rb.mean)
        row["agreement_ok"] = bool(row["means_ok"] and ag["z4_share"] >= Z4_SHARE)

    # Mitsuba's render test against the folder's committed references
    if s.refs and row["embree"] == "ok":
        from .rendertest import reference_files

        refs = reference_files(path)
        if refs is not None:
            _render_tests(
                row, images, path, refs, embree, mconv, mxml, row["mitsuba"] == "ok", row["mitsuba_xml"] == "ok"
            )

    row["status"] = (
        "rendered"
        if row["embree"] == "ok" and row["mitsuba"] == "ok"
        else "partial"
        if "ok" in (row["embree"], row["mitsuba"])
        else "refused"
    )
    if image_dir is not None and s.images and images:
        exp = _exposure(images.get("xml", next(iter(images.values()))))
        for name, px in images.items():
            row[f"img_{name}"] = _png(Path(image_dir) / f"{name}.png", px, exp)
    row["seconds"] = time.perf_counter() - t0
    return row


def _render_tests(row, images, path, refs, embree, mconv, mxml, mitsuba_ok, xml_ok) -> None:
    """Mitsuba's render test on embree and Mitsuba (converted), and on Mitsuba rendering
    the file itself: the control that the reference and the statistic hold."""
    from harness import UserError
    from harness.images import read_exr
    from harness.scenes import load_scene

    from .rendertest import render_test, spp_for

    ref, var = (read_exr(f)[0] for f in refs)
    h, w = ref.shape[:2]
    row["refs"] = refs[0].name
    images["ref"] = ref
    scene = load_scene(path, resolution=(w, h))
    spp = spp_for(w, h)
    for name, r, ok in (("embree", embree, True), ("mitsuba", mconv, mitsuba_ok), ("xml", mxml, xml_ok)):
        if not ok:
            continue
        try:
            img = r.render(scene, r.reference_sampler, {}, spp, 0)
        except UserError as exc:
            row[f"rendertest_{name}"] = f"refused: {one_line(exc)}"
            continue
        t = render_test(img.pixels, spp, ref, var)
        row[f"rendertest_{name}"] = "pass" if t["passed"] else "fail"
        row[f"rendertest_{name}_share"] = t["share"]
