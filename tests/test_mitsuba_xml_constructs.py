"""Mitsuba XML constructs one small file each (``tests/data/xml/constructs``), read as Mitsuba reads them.

Where a value or default is Mitsuba's, the test loads the same plugin in Mitsuba's
``scalar_rgb`` variant (the oracle) and compares.
"""

from __future__ import annotations

import contextlib
import warnings
from pathlib import Path

import numpy as np
import pytest

from harness.scenes import load_scene

DATA = Path(__file__).parent / "data" / "xml" / "constructs"


@contextlib.contextmanager
def scalar_rgb():
    """Mitsuba in its scalar_rgb variant (the previous variant restored after)."""
    import mitsuba as mi

    prev = mi.variant()
    mi.set_variant("scalar_rgb")
    try:
        yield mi
    finally:
        if prev is not None:
            mi.set_variant(prev)


def _load(path, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load_scene(path, **kw)


def test_obj_shape_loads_with_its_triangles():
    sc = _load(DATA / "obj-default-fov.xml")
    (tetra,) = sc.shapes
    assert len(tetra.faces) == 4 and len(tetra.vertices) >= 4  # tests/data/tetra.obj: 4 faces


@pytest.mark.parametrize("size", [(16, 12), (12, 16), (10, 10)])
def test_sensor_without_fov_takes_mitsubas_50mm_focal_length(size):
    # Mitsuba measures the default 50 mm focal length along the 36 x 24 mm film's
    # diagonal: 34.02 degrees across a square film.  The loaded Mitsuba sensor's x_fov
    # is the oracle; float32 inside Mitsuba -> 1e-4 degrees
    sc = _load(DATA / "obj-default-fov.xml", resolution=size)
    with scalar_rgb() as mi:
        sensor = mi.load_dict({"type": "perspective", "film": {"type": "hdrfilm", "width": size[0], "height": size[1]}})
        x_fov = mi.traverse(sensor)["x_fov"]
    assert sc.camera.x_fov() == pytest.approx(float(x_fov), abs=1e-4)
    if size[0] == size[1]:
        assert sc.camera.x_fov() == pytest.approx(34.02, abs=5e-3)  # the figure Mitsuba documents


def _mitsuba_scene(mi, path, **kw):
    """The file loaded by Mitsuba itself (no merging, so parameters keep their ids)."""
    return mi.load_file(str(path), optimize=False, **kw)


def _sensor_params(params):
    (prefix,) = {k.rsplit(".", 1)[0] for k in params.keys() if k.endswith(".x_fov")}
    return {k[len(prefix) + 1 :]: params[k] for k in params.keys() if k.startswith(prefix + ".")}


def test_cbox_like_file_with_includes_paths_obj_spectra_and_far_clip():
    # includes (one of them after an emitter it references by id), a <path> folder for
    # the OBJ walls, $defaults in the included sensor, wavelength spectra: every value
    # compared with Mitsuba loading the same file (float32 values of the same
    # conversion: rtol 1e-6)
    path = Path(__file__).parent / "data" / "xml" / "cbox-like" / "scene.xml"
    sc = _load(path)
    assert [s.name for s in sc.shapes] == ["light", "floor", "ceiling", "back", "left", "right"]
    assert all(len(s.faces) == 2 for s in sc.shapes)
    cam = sc.camera
    assert (cam.width, cam.height, cam.near_clip, cam.far_clip) == (16, 16, 0.1, 280.0)
    assert (sc.integrator.max_depth, sc.integrator.rr_depth) == (4, 5)
    with scalar_rgb() as mi:
        params = mi.traverse(_mitsuba_scene(mi, path))
        sensor = _sensor_params(params)
        assert cam.x_fov() == pytest.approx(float(sensor["x_fov"]), rel=1e-6)
        assert cam.far_clip == pytest.approx(float(sensor["far_clip"]))
        for shape, bsdf in (("floor", "white"), ("left", "red"), ("right", "green")):
            mat = next(s.material for s in sc.shapes if s.name == shape)
            np.testing.assert_allclose(mat.albedo, list(params[f"{bsdf}.reflectance.value"]), rtol=1e-6)
        np.testing.assert_allclose(sc.shapes[0].emitter, list(params["light-emitter.radiance.value"]), rtol=1e-6)


def test_values_as_mitsubas_rgb_variant_converts_them():
    # conductor presets (Au, Cu, Al), named IORs (water/air; the bk7/air default),
    # reflectance, emission and intensity spectra by wavelength: the loaded Mitsuba
    # scene's parameters are the oracle (the same float32 conversion: rtol 1e-6);
    # $metal in a type= attribute, named refs, a sampler and an emitter by id, and
    # moment around path all load
    path = DATA / "values.xml"
    sc = _load(path)
    by = {s.name: s for s in sc.shapes}
    assert (sc.integrator.max_depth, by["s-gold"].material.type) == (3, "conductor")
    with scalar_rgb() as mi:
        scene = _mitsuba_scene(mi, path)
        params = mi.traverse(scene)
        for shape, bsdf in (("s-gold", "gold"), ("s-copper", "copper"), ("s-aluminium", "aluminium")):
            m = by[shape].material
            np.testing.assert_allclose(m.eta, list(params[f"{bsdf}.eta.value"]), rtol=1e-6)
            np.testing.assert_allclose(m.k, list(params[f"{bsdf}.k.value"]), rtol=1e-6)
        assert by["s-copper"].material.alpha == pytest.approx(float(params["copper.alpha.value"]))
        for shape, bsdf in (("s-water", "water"), ("s-glass", "glass")):
            m = by[shape].material
            assert m.int_ior / m.ext_ior == pytest.approx(float(params[f"{bsdf}.eta"]), rel=1e-6)
        assert by["s-water"].material.int_ior == pytest.approx(1.333, rel=1e-6)  # Mitsuba's table
        np.testing.assert_allclose(
            by["s-lamp"].material.albedo, list(params["white.brdf_0.reflectance.value"]), rtol=1e-6
        )
        np.testing.assert_allclose(by["s-lamp"].emitter, list(params["lamp.radiance.value"]), rtol=1e-6)
        (bulb,) = sc.point_lights
        np.testing.assert_allclose(bulb.intensity, list(params["bulb.intensity.value"]), rtol=1e-6)
        np.testing.assert_allclose(bulb.position, list(params["bulb.position"]), rtol=1e-6)
        assert "max_depth = 3" in str(scene.integrator())


def test_legacy_0_6_scene_loads_through_mitsubas_upgrade():
    # camelCase names of Mitsuba 0.6 (fovAxis, nearClip, farClip, toWorld, maxDepth,
    # rrDepth, flipNormals) upgraded by Mitsuba's parser; the loaded sensor is the oracle
    path = DATA / "legacy-0.6.xml"
    sc = _load(path)
    cam = sc.camera
    assert (cam.fov_axis, cam.near_clip, cam.far_clip) == ("y", 0.5, 50.0)
    assert (sc.integrator.max_depth, sc.integrator.rr_depth) == (3, 2)
    with scalar_rgb() as mi:
        scene = _mitsuba_scene(mi, path)
        sensor = _sensor_params(mi.traverse(scene))
        assert cam.x_fov() == pytest.approx(float(sensor["x_fov"]), rel=1e-6)
        m = np.array(sensor["to_world"].matrix)
        np.testing.assert_allclose(cam.origin, m[:3, 3], atol=1e-6)
        fwd = np.subtract(cam.target, cam.origin)
        np.testing.assert_allclose(fwd / np.linalg.norm(fwd), m[:3, 2], atol=1e-6)
    # flipNormals: the rectangle (normal +z rotated to -y) faces +y
    n = sc.shapes[0].face_normals
    np.testing.assert_allclose(n, [[0, 1, 0]] * len(n), atol=1e-6)


def test_defaults_are_the_loaded_mitsuba_objects(tmp_path):
    # every default the converter takes from its table, against the loaded plugin
    from harness.scenes.mitsuba_xml import DEFAULTS

    with scalar_rgb() as mi:
        path = str(mi.load_dict({"type": "path"}))
        assert f"max_depth = {DEFAULTS['path.max_depth'] % 2**32}" in path  # -1 as uint32
        assert f"rr_depth = {DEFAULTS['path.rr_depth']}" in path
        sensor = mi.traverse(mi.load_dict({"type": "perspective"}))
        assert float(sensor["near_clip"]) == pytest.approx(DEFAULTS["sensor.near_clip"])
        assert float(sensor["far_clip"]) == pytest.approx(DEFAULTS["sensor.far_clip"])
        assert list(sensor["film.size"]) == [DEFAULTS["hdrfilm.width"], DEFAULTS["hdrfilm.height"]]
        rc = str(mi.load_dict({"type": "roughconductor"}))
        assert f"distribution = {DEFAULTS['roughconductor.distribution']}" in rc
        assert f"sample_visible = {int(DEFAULTS['roughconductor.sample_visible'])}" in rc
        sphere = str(mi.load_dict({"type": "sphere"}))
        assert f"radius = {DEFAULTS['sphere.radius']:g}" in sphere and "center = [0, 0, 0]" in sphere
        assert "reflectance = UniformSpectrum[value=0.500000]" in sphere  # a shape's default BSDF
        bsdf = mi.traverse(mi.load_dict({"type": "diffuse"}))
        assert float(bsdf["reflectance.value"]) == 0.5
        mesh = str(mi.load_dict({"type": "obj", "filename": str(Path(__file__).parent / "data" / "tetra.obj")}))
        assert f"face_normals = {int(DEFAULTS['mesh.face_normals'])}" in mesh
        from harness.images import write_exr

        img = tmp_path / "probe.exr"  # a bitmap and an envmap need an image
        write_exr(img, np.ones((2, 4, 3), np.float32))
        bitmap = str(mi.load_dict({"type": "bitmap", "filename": str(img)}))
        assert f"raw = {int(DEFAULTS['bitmap.raw'])}" in bitmap
        env = mi.traverse(mi.load_dict({"type": "envmap", "filename": str(img)}))
        assert float(env["scale"]) == DEFAULTS["envmap.scale"]
    sc = _load(DATA / "values.xml")
    # the default dielectric (bk7 inside, air outside) as Mitsuba's table has it
    glass = next(s.material for s in sc.shapes if s.name == "s-glass")
    assert (glass.int_ior, glass.ext_ior) == pytest.approx((1.5046, 1.000277), rel=1e-6)


def _texture_scene(tmp_path):
    from PIL import Image as PILImage

    rng = np.random.default_rng(7)
    PILImage.fromarray((rng.random((8, 12, 3)) * 255).astype(np.uint8)).save(tmp_path / "tex.jpg", quality=90)
    PILImage.fromarray((rng.random((6, 4, 3)) * 255).astype(np.uint8)).save(tmp_path / "tex.bmp")
    p = tmp_path / "textures.xml"
    p.write_text((DATA / "textures.xml").read_text())
    return p


def test_jpeg_and_bmp_textures_decode_as_mitsuba_and_to_uv_matrix(tmp_path):
    # the decoded texels equal Mitsuba's own bitmap of the same file (JPEG: the same
    # libjpeg decode; sRGB -> linear for JPEG, raw BMP left as stored): 8-bit values
    # agree exactly, float32 linearization within 1e-6
    path = _texture_scene(tmp_path)
    sc = _load(path)
    jpeg, bmp = sc.shapes
    assert jpeg.material.uv_scale == (8.0, 8.0) and bmp.material.raw
    with scalar_rgb() as mi:
        for shape, name, srgb in ((jpeg, "tex.jpg", True), (bmp, "tex.bmp", False)):
            b = (
                mi.Bitmap(str(tmp_path / name)).convert(
                    mi.Bitmap.PixelFormat.RGB, mi.Struct.Type.Float32, srgb_gamma=False
                )
                if srgb
                else mi.Bitmap(str(tmp_path / name)).convert(mi.Bitmap.PixelFormat.RGB, mi.Struct.Type.Float32)
            )
            np.testing.assert_allclose(shape.material.data, np.array(b), atol=1e-6)
        tex = mi.traverse(_mitsuba_scene(mi, path))
        uv = [k for k in tex.keys() if k.endswith("to_uv")]
        assert uv and all(
            np.allclose(np.array(tex[k].matrix)[:2, :2], np.diag([8.0, 8.0]))
            or np.allclose(np.array(tex[k].matrix)[:2, :2], np.eye(2))
            for k in uv
        )


def test_far_clip_hides_what_lies_beyond_on_both_renderers(tmp_path):
    # a wall 5 units away: behind far_clip 3 the camera sees the constant sky (radiance
    # exactly 1 in every sample, on the tracer, on Mitsuba rendering the converted scene
    # and on Mitsuba rendering the file);
    # with far_clip 10 it sees the wall (albedo 0.5 under a unit sky: 0.5 in the mean)
    from harness.renderers.embree import EmbreeRenderer

    r = EmbreeRenderer()
    clipped = _load(DATA / "far-clip.xml")
    assert clipped.camera.far_clip == 3.0
    img = r.render(clipped, "random", None, 4, 0).pixels
    np.testing.assert_array_equal(img, np.ones_like(img))
    seen = tmp_path / "far-clip.xml"
    seen.write_text((DATA / "far-clip.xml").read_text().replace('value="3"', 'value="10"'))
    wall = r.render(_load(seen), "random", None, 16, 0).pixels
    assert abs(float(wall.mean()) - 0.5) < 0.05  # 1024 paths; MIS noise of a few %
    from harness.renderers.mitsuba import MitsubaRenderer

    conv = MitsubaRenderer().render(clipped, "random", None, 4, 0).pixels  # the converted scene
    np.testing.assert_allclose(conv, 1.0, rtol=1e-6)
    with scalar_rgb() as mi:
        img = np.array(mi.render(_mitsuba_scene(mi, DATA / "far-clip.xml"), spp=4))
        np.testing.assert_allclose(img[..., :3], 1.0, rtol=1e-6)
        wall_m = np.array(mi.render(_mitsuba_scene(mi, seen), spp=16))
        assert abs(float(wall_m[..., :3].mean()) - 0.5) < 0.05


def test_to_uv_scale_and_translation_evaluate_as_mitsubas_textures(tmp_path):
    # the converted textures, evaluated at 200 random (u, v), against the diffuse
    # reflectance Mitsuba's loaded BSDFs give there (scalar_rgb): checkerboard colors
    # exactly (the same float32 arithmetic; a boundary hit would show as a color
    # swap), bitmap texels within 1e-5 (bilinear weights in float32 vs float64 here)
    from PIL import Image as PILImage

    rng = np.random.default_rng(11)
    PILImage.fromarray((rng.random((5, 7, 3)) * 255).astype(np.uint8)).save(tmp_path / "tex.png")
    path = tmp_path / "uv-transform.xml"
    path.write_text((DATA / "uv-transform.xml").read_text())
    sc = _load(path)
    checker, bitmap = (s.material for s in sc.shapes)
    assert checker.uv_scale == (2.0, 3.0) and checker.uv_offset == (-0.5, -0.25)
    assert bitmap.uv_scale == (1.5, 1.5) and bitmap.uv_offset == pytest.approx((0.45, 1.05))
    uv = rng.random((200, 2)).astype(np.float32)
    with scalar_rgb() as mi:
        shapes = {s.id(): s for s in _mitsuba_scene(mi, path).shapes()}
        for name, mat, tol in (("checker", checker, 0.0), ("bitmap", bitmap, 1e-5)):
            bsdf = shapes[name].bsdf()
            ref = []
            for u, v in uv:
                si = mi.SurfaceInteraction3f()
                si.uv = mi.Point2f(float(u), float(v))
                ref.append(list(bsdf.eval_diffuse_reflectance(si)))
            np.testing.assert_allclose(mat.eval(uv), np.array(ref), atol=tol, rtol=0)


@pytest.mark.mitsuba
def test_to_uv_translation_reaches_mitsuba_through_the_conversion(tmp_path):
    # Mitsuba rendering the converted scene and the file itself, same sampler and seed
    # (the same paths): relative RMSE at float rounding (measured 1.4e-7; bound 1e-4)
    from PIL import Image as PILImage

    from harness.renderers.mitsuba import MitsubaRenderer

    rng = np.random.default_rng(11)
    PILImage.fromarray((rng.random((5, 7, 3)) * 255).astype(np.uint8)).save(tmp_path / "tex.png")
    path = tmp_path / "uv-transform.xml"
    path.write_text((DATA / "uv-transform.xml").read_text())
    sc = _load(path, resolution=12)
    a = MitsubaRenderer(scene_source="xml").render(sc, "random", None, 4, 0).pixels
    b = MitsubaRenderer().render(sc, "random", None, 4, 0).pixels
    assert float(np.sqrt(((a - b) ** 2).mean()) / b.mean()) < 1e-4


@pytest.mark.parametrize("flip", [None, "false"])
def test_obj_texture_coordinates_as_mitsubas_obj_reads_them(tmp_path, flip):
    # Mitsuba's obj flips v (flip_tex_coords, default true): each vertex's (u, v)
    # against the loaded Mitsuba mesh's, matched by position (it reorders vertices)
    text = (DATA / "obj-default-fov.xml").read_text().replace("../../tetra.obj", str(DATA.parent.parent / "tetra.obj"))
    if flip is not None:
        text = text.replace(
            '<string name="filename"', f'<boolean name="flip_tex_coords" value="{flip}"/><string name="filename"'
        )
    path = tmp_path / "obj.xml"
    path.write_text(text)
    (tetra,) = _load(path).shapes
    ours = {tuple(np.round(p, 6)): tuple(t) for p, t in zip(tetra.vertices.tolist(), tetra.uv.tolist())}
    with scalar_rgb() as mi:
        params = mi.traverse(_mitsuba_scene(mi, path))
        pos = np.array(params["tetra.vertex_positions"]).reshape(-1, 3)
        uv = np.array(params["tetra.vertex_texcoords"]).reshape(-1, 2)
    assert len(pos) == len(ours)
    for p, t in zip(pos.tolist(), uv.tolist()):
        assert ours[tuple(np.round(p, 6))] == pytest.approx(tuple(t), abs=1e-7)


def test_obj_polygons_are_triangulated_as_mitsubas_obj(tmp_path):
    # a quad and a pentagon: every triangle's corners, in order, equal the loaded
    # Mitsuba mesh's (area-light samples land on the same points)
    (tmp_path / "poly.obj").write_text(
        "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 2 0 0\nv 3 0 0\nv 3 1 0\nv 2.5 2 0\nv 2 1 0\nf 1 2 3 4\nf 5 6 7 8 9\n"
    )
    path = tmp_path / "poly.xml"
    path.write_text((DATA / "obj-default-fov.xml").read_text().replace("../../tetra.obj", "poly.obj"))
    (poly,) = _load(path).shapes
    with scalar_rgb() as mi:
        params = mi.traverse(_mitsuba_scene(mi, path))
        v = np.array(params["tetra.vertex_positions"]).reshape(-1, 3)
        f = np.array(params["tetra.faces"]).reshape(-1, 3)
    assert len(f) == 5
    np.testing.assert_allclose(poly.vertices[poly.faces], v[f], atol=1e-6)


@pytest.mark.mitsuba
def test_cbox_like_conversion_traces_the_same_paths_as_mitsuba_on_the_file():
    # Mitsuba on the converted scene and on the file itself, same sampler and seed:
    # includes, <path>, OBJ quads (Mitsuba's own triangulation), spectra and far_clip
    # all converted, so the paths are the same up to float rounding (bound 1e-4)
    from harness.renderers.mitsuba import MitsubaRenderer

    sc = _load(Path(__file__).parent / "data" / "xml" / "cbox-like" / "scene.xml", resolution=8)
    a = MitsubaRenderer(scene_source="xml").render(sc, "random", None, 4, 0).pixels
    b = MitsubaRenderer().render(sc, "random", None, 4, 0).pixels
    assert b.mean() > 0
    assert float(np.sqrt(((a - b) ** 2).mean()) / b.mean()) < 1e-4


@pytest.mark.mitsuba
def test_emitters_keep_the_files_order_for_mitsuba():
    # an environment between two point lights and an area light: the converted scene
    # lists Mitsuba's emitters as the file does, so light samples pick the same emitters
    # and Mitsuba on the converted scene traces the file's paths as the conversion check
    # renders the file (unmerged; float rounding: bound 1e-4)
    from harness.renderers.mitsuba import MitsubaRenderer
    from harness.survey.checks import original_renderer

    sc = _load(DATA / "emitter-order.xml", resolution=8)
    assert sc.environment_index == 1 and len(sc.point_lights) == 2
    with scalar_rgb() as mi:
        # as the check loads it (unmerged: the file's order; Mitsuba's default merge
        # would put the area light last); kept alive while its emitters print
        scene = mi.load_file(str(DATA / "emitter-order.xml"), optimize=False)
        kinds = [str(e).split("[")[0] for e in scene.emitters()]
        del scene
    assert kinds == ["PointLight", "AreaLight", "ConstantBackgroundEmitter", "PointLight"]
    xml = MitsubaRenderer(scene_source="xml")
    a = original_renderer(xml, sc).render(sc, "random", None, 4, 0).pixels
    b = MitsubaRenderer().render(sc, "random", None, 4, 0).pixels
    assert float(np.sqrt(((a - b) ** 2).mean()) / b.mean()) < 1e-4


def _radiances(mscene) -> list:
    """The RGB radiance of each emitter of a loaded Mitsuba scene, in its emitter list's order."""
    import mitsuba as mi

    out = []
    for em in mscene.emitters():
        params = mi.traverse(em)
        out.append(tuple(round(float(x), 5) for x in np.ravel(np.array(params["radiance.value"]))))
    return out


@pytest.mark.mitsuba
def test_two_area_lights_keep_mitsubas_emitter_order():
    # Mitsuba's default load merges a file's meshes and lists their area lights in a
    # pointer-keyed hash table's order (another in each load); the conversion check
    # renders the file unmerged (the file's order) and the converted scene takes the
    # order from an unmerged load, so the light samples pick the same emitters and
    # Mitsuba on the converted scene traces the file's paths (float rounding: bound 1e-4)
    from harness.renderers.mitsuba import MitsubaRenderer
    from harness.survey.checks import original_renderer, original_scene

    path = DATA / "two-area-emitters.xml"
    sc = _load(path, resolution=12)
    assert tuple(sc.emitter_order) == (0, 1)
    xml, conv = MitsubaRenderer(scene_source="xml"), MitsubaRenderer()
    assert _radiances(conv.mitsuba_scene(sc)) == _radiances(original_scene(xml, sc))
    a = original_renderer(xml, sc).render(sc, "random", None, 4, 0).pixels
    b = conv.render(sc, "random", None, 4, 0).pixels
    assert b.mean() > 0
    assert float(np.sqrt(((a - b) ** 2).mean()) / a.mean()) < 1e-4
    # the other order: other emitters picked, other paths (power of the check)
    sc.emitter_order = (1, 0)
    c = MitsubaRenderer().render(sc, "random", None, 4, 0).pixels
    assert float(np.sqrt(((a - c) ** 2).mean()) / a.mean()) > 1e-2


@pytest.mark.mitsuba
@pytest.mark.parametrize("face_normals", [False, True])
def test_one_sided_wall_seen_from_behind_is_black_in_both_renderers(tmp_path, face_normals):
    # a bare diffuse BSDF is one-sided in Mitsuba: hit from the back it reflects
    # nothing.  The wall's pixels (lit when it is wrapped in twosided) are exactly 0 in
    # Mitsuba on the file, on the converted scene and in the embree tracer, and the
    # conversion traces the file's paths (float rounding: bound 1e-4).  Both sides of
    # the tracer's test: the vertex normals Mitsuba gives the OBJ, and face normals
    from harness.renderers import get_renderer
    from harness.renderers.mitsuba import MitsubaRenderer

    path = DATA / "one-sided-wall.xml"
    text = path.read_text()
    if face_normals:
        text = text.replace(
            '<bsdf type="diffuse"/>', '<boolean name="face_normals" value="true"/><bsdf type="diffuse"/>', 1
        )
        path = tmp_path / "one-sided-wall-facets.xml"
        path.write_text(text.replace("../common", str(DATA.parent / "common")))
    assert text.count('<bsdf type="diffuse"/>') == 2
    two = tmp_path / "two-sided-wall.xml"
    two.write_text(
        text.replace('<bsdf type="diffuse"/>', '<bsdf type="twosided"><bsdf type="diffuse"/></bsdf>', 1).replace(
            "../common", str(DATA.parent / "common")
        )
    )
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no warning: the one-sided BSDF converts as it is
        sc = load_scene(path, resolution=16)
    wall, floor = sc.shapes
    assert wall.material.one_sided and not floor.material.one_sided
    assert (wall.normals is None) == face_normals
    sc2 = _load(two, resolution=16)
    assert not sc2.shapes[0].material.one_sided
    xml, conv, embree = MitsubaRenderer(scene_source="xml"), MitsubaRenderer(), get_renderer("embree")
    a = xml.render(sc, "random", None, 4, 0).pixels
    b = conv.render(sc, "random", None, 4, 0).pixels
    e = embree.render(sc, "random", {}, 4, 0).pixels
    lit = xml.render(sc2, "random", None, 4, 0).pixels
    wall_px = (a.max(axis=2) == 0) & (lit.min(axis=2) > 0)
    assert wall_px.sum() >= 40  # the wall covers about a quarter of the 16 x 16 image
    assert (b[wall_px] == 0).all() and (e[wall_px] == 0).all()
    assert float(np.sqrt(((a - b) ** 2).mean()) / a.mean()) < 1e-4
    # where the wall is lit two-sided, embree renders it too (the flag, not a lost wall)
    assert (embree.render(sc2, "random", {}, 4, 0).pixels[wall_px].min(axis=1) > 0).all()


@pytest.mark.mitsuba
def test_the_document_mitsuba_renders_keeps_the_files_exact_transforms():
    # Mitsuba's scene writer turns a transform into scale/rotate/translate (a sensor's
    # into a lookat) where that matches within 1e-6, which re-parses to another matrix;
    # the document the harness hands Mitsuba keeps each matrix exactly (the oracle:
    # Mitsuba loading the file itself), and the converted scene's sensor is the file's
    from harness.renderers.mitsuba import MitsubaRenderer
    from harness.scenes.mitsuba_xml import original_scene_text

    path = DATA / "exact-transforms.xml"
    with scalar_rgb() as mi:
        direct = mi.load_file(str(path))
        via = mi.load_string(original_scene_text(path))
        for key in ("vertex_positions", "vertex_normals"):
            a = np.array(mi.traverse(direct.shapes()[0])[key])
            b = np.array(mi.traverse(via.shapes()[0])[key])
            assert np.array_equal(a, b), key
        m_file = np.array(mi.traverse(direct.sensors()[0])["to_world"].matrix)
        assert np.array_equal(m_file, np.array(mi.traverse(via.sensors()[0])["to_world"].matrix))
        del direct, via
    sc = _load(path, resolution=8)
    conv = MitsubaRenderer().mitsuba_scene(sc)
    import mitsuba as mi

    # the converted mesh: Mitsuba's own vertices and normals of the file (float32, exact)
    with scalar_rgb() as mis:
        ref = mis.load_file(str(path))
        v_ref = np.array(mis.traverse(ref.shapes()[0])["vertex_positions"])
        del ref
    assert np.array_equal(np.array(mi.traverse(conv.shapes()[0])["vertex_positions"]), v_ref)
    assert sc.camera.to_world is not None
    assert np.array_equal(np.array(sc.camera.to_world, np.float32).reshape(4, 4), m_file.astype(np.float32))
