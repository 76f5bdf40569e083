"""Smooth shading with vertex normals: import, Mitsuba conversion, the spec's arrays.

The test scene is written per test: a low-poly icosphere (42 vertices, 80 faces, from
trimesh) as a PLY with its own vertex normals (the sphere's radial ones) and as an OBJ
without normals (Mitsuba computes them), diffuse and rough-conductor, on a floor, under a
quad area light (an OBJ: Mitsuba's analytic rectangle would sample other points
than its two triangles do, so the paths would differ).
"""

from __future__ import annotations

import numpy as np
import pytest

from harness.scenes import load_scene

SCENE = """<scene version="3.0.0">
<sensor type="perspective"><float name="fov" value="35"/>
<transform name="to_world"><lookat origin="0, 1.5, 6" target="0, 0, 0" up="0, 1, 0"/></transform>
<film type="hdrfilm"><integer name="width" value="{w}"/><integer name="height" value="{h}"/></film></sensor>
<integrator type="path"><integer name="max_depth" value="4"/></integrator>
<shape type="ply"><string name="filename" value="ball.ply"/>
<transform name="to_world"><scale value="1, 0.8, 1"/><translate value="-1.1, 0, 0"/></transform>
<bsdf type="twosided"><bsdf type="diffuse"><rgb name="reflectance" value="0.7, 0.5, 0.3"/></bsdf></bsdf></shape>
<shape type="obj"><string name="filename" value="ball.obj"/>
<transform name="to_world"><translate value="1.1, 0, 0"/></transform>
<bsdf type="twosided"><bsdf type="roughconductor"><float name="alpha" value="0.3"/>
<string name="material" value="Au"/></bsdf></bsdf></shape>
<shape type="obj"><string name="filename" value="quad.obj"/><boolean name="face_normals" value="true"/>
<transform name="to_world"><scale value="4"/><translate value="0, -1, 0"/></transform>
<bsdf type="twosided"><bsdf type="diffuse"/></bsdf></shape>
<shape type="obj"><string name="filename" value="quad.obj"/>
<transform name="to_world"><rotate x="1" angle="-150"/><translate value="0, 3, 2"/></transform>
<emitter type="area"><rgb name="radiance" value="3, 3, 3"/></emitter></shape>
</scene>"""


def write_scene(tmp_path, w=16, h=12):
    import trimesh

    m = trimesh.creation.icosphere(subdivisions=1)
    (tmp_path / "ball.ply").write_bytes(trimesh.exchange.ply.export_ply(m, encoding="ascii", vertex_normal=True))
    (tmp_path / "ball.obj").write_text(trimesh.exchange.obj.export_obj(m, include_normals=False))
    # a unit quad in the xz plane facing +y (its normal is the face's: smooth = flat)
    (tmp_path / "quad.obj").write_text("v -1 0 -1\nv -1 0 1\nv 1 0 1\nv 1 0 -1\nf 1 2 3 4\n")
    p = tmp_path / "balls.xml"
    p.write_text(SCENE.format(w=w, h=h))
    return p


def test_xml_meshes_keep_mitsubas_vertex_normals(tmp_path):
    import trimesh

    sc = load_scene(write_scene(tmp_path))
    ply, obj = sc.shapes[0], sc.shapes[1]
    assert ply.normals is not None and obj.normals is not None
    assert sc.shapes[2].normals is None  # face_normals=true
    for s in (ply, obj):
        assert s.normals.shape == s.vertices.shape and s.normals.dtype == np.float32
        np.testing.assert_allclose(np.linalg.norm(s.normals, axis=1), 1.0, atol=1e-6)
    # the PLY's own (radial) normals under scale(1, 0.8, 1): transformed as normals,
    # n' ~ M^-T n = (x, y / 0.8, z)
    src = np.asarray(trimesh.creation.icosphere(subdivisions=1).vertex_normals, np.float64)
    want = src / np.array([1.0, 0.8, 1.0])
    want /= np.linalg.norm(want, axis=1, keepdims=True)
    np.testing.assert_allclose(ply.normals, want, atol=1e-6)
    # face_normals=true drops them; the hash changes with them, and stays without them
    text = (tmp_path / "balls.xml").read_text()
    (tmp_path / "flat.xml").write_text(
        text.replace('value="ball.ply"/>', 'value="ball.ply"/><boolean name="face_normals" value="true"/>')
    )
    flat = load_scene(tmp_path / "flat.xml")
    assert flat.shapes[0].normals is None and flat.shapes[1].normals is not None
    assert "normals" not in flat.shapes[0].to_dict() and "normals" in sc.shapes[0].to_dict()


def test_yaml_vertex_normals_key_is_checked(tmp_path):
    from harness import SceneError

    write_scene(tmp_path)
    base = (
        "camera: {origin: [0, 0, 5], target: [0, 0, 0], fov: 40}\n"
        "emitters: [{type: point, position: [0, 0, 5], intensity: 1}]\n"
        "shapes:\n  - {type: %s, material: {type: diffuse}, vertex_normals: %s}\n"
    )
    (tmp_path / "a.yaml").write_text(base % ("mesh, file: ball.ply", "true"))
    assert load_scene(tmp_path / "a.yaml").shapes[0].normals is not None
    (tmp_path / "b.yaml").write_text(base % ("mesh, file: ball.ply", "1"))
    with pytest.raises(SceneError, match="vertex_normals"):
        load_scene(tmp_path / "b.yaml")
    (tmp_path / "c.yaml").write_text(base % ("cube", "true"))
    with pytest.raises(SceneError, match="only shapes of type mesh"):
        load_scene(tmp_path / "c.yaml")


@pytest.mark.mitsuba
def test_converted_scene_renders_as_mitsuba_renders_the_file(tmp_path):
    # Mitsuba on the converted scene against Mitsuba on the original file, same
    # sampler and seed: the same paths (every shape a mesh file), so only the conversion
    # differs.  Bound 1e-4, the conversion check's (float rounding of the transformed
    # arrays is orders below it).
    from harness.renderers.mitsuba import MitsubaRenderer
    from harness.survey.checks import rel_rmse

    sc = load_scene(write_scene(tmp_path))
    conv = MitsubaRenderer().render(sc, "random", {}, 16, 3)
    orig = MitsubaRenderer(scene_source="xml").render(sc, "random", {}, 16, 3)
    assert rel_rmse(conv.pixels, orig.pixels) <= 1e-4
    # and the normals matter: the face-normal scene is measurably different
    flat = load_scene(write_scene(tmp_path))
    for s in flat.shapes:
        s.normals = None
    faceted = MitsubaRenderer().render(flat, "random", {}, 16, 3)
    assert rel_rmse(faceted.pixels, orig.pixels) > 1e-2


@pytest.mark.mitsuba
def test_embree_smooth_shading_agrees_with_mitsuba(tmp_path):
    # converged agreement of the two renderers on the smooth-shaded scene (diffuse and
    # GGX rough conductor on interpolated normals), the feature tests' criterion and
    # helpers: 8 independent batches each, channel means within 1 %, >= 97 % of the
    # pixels with |z| < 4.  At 128 spp per batch on 16 x 12 pixels the image mean's
    # relative standard error, measured over the 8 batches, is 0.18 % (Mitsuba) and
    # 0.26 % (embree), so 1 % is 3.2 s.e. of the difference away (measured: means
    # within 0.47 %, 99.5 % of pixels).  The face-normal embree render misses the
    # criterion (81 % of pixels; asserted below), so the test sees the shading normals.
    from test_scene_features import agreement, batches

    from harness.renderers import get_renderer

    sc = load_scene(write_scene(tmp_path))
    a = batches(get_renderer("mitsuba"), sc, 128, 8, 0)
    b = batches(get_renderer("embree"), sc, 128, 8, 100)
    rel, ok = agreement(a, b)
    assert np.all(np.abs(rel) < 0.01), f"channel means differ by {rel}"
    assert ok >= 0.97, f"only {ok:.3f} of pixels with |z| < 4"
    for s in sc.shapes:
        s.normals = None
    flat = batches(get_renderer("embree"), sc, 128, 8, 100)
    rel_f, ok_f = agreement(a, flat)
    assert ok_f < 0.97 or np.any(np.abs(rel_f) >= 0.01), (rel_f, ok_f)


def write_glass_scene(tmp_path, w=16, h=12):
    """The test scene with the two balls smooth glass (dielectric) and rough glass
    (roughdielectric, Beckmann 0.2) and a third, small smooth ball an area light."""
    p = write_scene(tmp_path, w, h)
    text = p.read_text()
    text = text.replace(
        '<bsdf type="twosided"><bsdf type="diffuse"><rgb name="reflectance" value="0.7, 0.5, 0.3"/></bsdf></bsdf>',
        '<bsdf type="dielectric"/>',
    )
    text = text.replace(
        '<bsdf type="twosided"><bsdf type="roughconductor"><float name="alpha" value="0.3"/>\n'
        '<string name="material" value="Au"/></bsdf></bsdf>',
        '<bsdf type="roughdielectric"><float name="alpha" value="0.2"/></bsdf>',
    )
    text = text.replace(
        "</scene>",
        '<shape type="ply"><string name="filename" value="ball.ply"/><transform name="to_world">'
        '<scale value="0.6"/><translate value="0, 2.2, -1"/></transform>'
        '<emitter type="area"><rgb name="radiance" value="2, 2, 2"/></emitter></shape>\n</scene>',
    )
    q = tmp_path / "glass.xml"
    q.write_text(text)
    return q


@pytest.mark.mitsuba
def test_embree_smooth_glass_and_emitters_agree_with_mitsuba(tmp_path):
    # smooth (vertex-normal) glass, rough glass and an area light on a smooth mesh: the
    # dielectrics refract and reflect about the interpolated normal (its unturned sign
    # picking inside and outside) and the light emits on its side, with its cosine in
    # the light-sample density (Mitsuba's mesh sample_position and area emitter).
    # Criterion and helpers as above, 8 batches of 1024 spp per renderer: paths through
    # glass make the image mean's standard error over the batches 0.36 % (Mitsuba) and
    # 0.38 % (embree), so 1 % is 1.9 s.e. of the difference away (measured: means within
    # 0.12 %, 100 % of pixels; at 256 spp the means missed 1 % by noise alone).  The
    # face-normal embree render misses it (measured -3.5 %, 74 % of pixels; asserted at
    # 256 spp), so the test sees the shading normals there.
    from test_scene_features import agreement, batches

    from harness.renderers import get_renderer

    sc = load_scene(write_glass_scene(tmp_path))
    assert [s.material.type for s in sc.shapes[:2]] == ["dielectric", "roughdielectric"]
    assert sc.shapes[4].emitter is not None and sc.shapes[4].normals is not None
    a = batches(get_renderer("mitsuba"), sc, 1024, 8, 0)
    b = batches(get_renderer("embree"), sc, 1024, 8, 100)
    rel, ok = agreement(a, b)
    assert np.all(np.abs(rel) < 0.01), f"channel means differ by {rel}"
    assert ok >= 0.97, f"only {ok:.3f} of pixels with |z| < 4"
    for s in sc.shapes:
        if s.material.type != "diffuse" or s.emitter is not None:
            s.normals = None
    flat = batches(get_renderer("embree"), sc, 256, 8, 100)
    rel_f, ok_f = agreement(a, flat)
    assert ok_f < 0.97 or np.any(np.abs(rel_f) >= 0.01), (rel_f, ok_f)
