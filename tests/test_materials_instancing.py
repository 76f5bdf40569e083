"""Mitsuba XML ``shapegroup`` / ``instance``: flattened at load (each instance gets the
group's shapes moved by its ``to_world``), checked against Mitsuba rendering the file
with its own instancing, and the flattening's memory limit."""

from __future__ import annotations

import numpy as np
import pytest
from test_scene_features import agreement, batches, mitsuba_llvm  # noqa: F401

from harness import SceneError
from harness.renderers import get_renderer
from harness.scenes import limits, load_scene

# a group of a cube and a tilted conductor rectangle, instanced three times (identity,
# rotated + translated, rotated + unevenly scaled + translated) over a floor, lit by an
# area light and a point light
XML = """<scene version="3.0.0">
    <integrator type="path"><integer name="max_depth" value="3"/></integrator>
    <sensor type="perspective">
        <float name="fov" value="45"/>
        <transform name="to_world"><lookat origin="0, 2.5, 4" target="0, 0.2, 0" up="0, 1, 0"/></transform>
        <film type="hdrfilm"><integer name="width" value="20"/><integer name="height" value="16"/>
            <rfilter type="box"/></film>
    </sensor>
    <emitter type="point"><point name="position" x="1" y="2" z="1.5"/><rgb name="intensity" value="3, 3, 2.5"/></emitter>
    <shape type="rectangle">
        <transform name="to_world"><scale value="3"/><rotate x="1" angle="-90"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.5, 0.5, 0.5"/></bsdf>
    </shape>
    <shape type="rectangle">
        <transform name="to_world"><scale value="0.5"/><rotate x="1" angle="90"/><translate y="2.2"/></transform>
        <emitter type="area"><rgb name="radiance" value="4, 4, 4"/></emitter>
    </shape>
    <shape type="shapegroup" id="group">
        <shape type="cube">
            <transform name="to_world"><scale value="0.2"/><translate y="0.2"/></transform>
            <bsdf type="diffuse"><rgb name="reflectance" value="0.8, 0.3, 0.2"/></bsdf>
        </shape>
        <shape type="rectangle">
            <transform name="to_world"><scale value="0.3"/><rotate y="1" angle="30"/><translate x="0.4" y="0.35"/></transform>
            <bsdf type="twosided"><bsdf type="roughconductor"><float name="alpha" value="0.2"/></bsdf></bsdf>
        </shape>
    </shape>
    <shape type="instance" id="a"><ref id="group"/></shape>
    <shape type="instance" id="b"><ref id="group"/>
        <transform name="to_world"><rotate y="1" angle="60"/><translate x="-1.1" z="-0.4"/></transform>
    </shape>
    <shape type="instance" id="c"><ref id="group"/>
        <transform name="to_world"><rotate y="1" angle="-40"/><scale x="1.3" y="0.8" z="1"/><translate x="1" z="0.6"/></transform>
    </shape>
</scene>
"""


@pytest.fixture
def xml_file(tmp_path):
    p = tmp_path / "inst.xml"
    p.write_text(XML)
    return p


def test_instances_are_flattened_as_mitsuba_places_them(xml_file):
    # every flattened triangle lies on Mitsuba's own instanced surface: a ray from 1e-3
    # above each triangle's centroid back along its normal meets Mitsuba's loaded scene
    # (its instances, rays moved into their frames) at distance 1e-3 (float32 positions
    # of magnitude ~1: atol 1e-5)
    import mitsuba as mi

    from harness.renderers.mitsuba import load_mitsuba

    sc = load_scene(xml_file)
    names = [s.name for s in sc.shapes]
    assert names[2:] == [f"{i}/{s}" for i in "abc" for s in ("cube@19", "rectangle@23")], names
    load_mitsuba("scalar_rgb")
    ms = mi.load_file(str(xml_file))
    hits = []
    for s in sc.shapes[2:]:
        tri = s.vertices[s.faces].astype(np.float64)
        n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        for c, d in zip(tri.mean(1) + 1e-3 * n, -n):
            si = ms.ray_intersect(mi.Ray3f(mi.Point3f(*c), mi.Vector3f(*d)))
            hits.append(float(si.t) if si.is_valid() else np.inf)
    assert len(hits) == 3 * 14
    np.testing.assert_allclose(hits, 1e-3, atol=1e-5)


def _written_out(xml):
    """The file with each instance replaced by the group's shapes, the instance's
    transform appended to each shape's own (flattening written by hand in XML)."""
    head = xml[: xml.index('<shape type="shapegroup"')]
    start = xml.index('<shape type="shapegroup" id="group">') + len('<shape type="shapegroup" id="group">')
    group = xml[start : xml.index('<shape type="instance"')]
    group = group[: group.rindex("</shape>")]
    moves = [
        "",
        '<rotate y="1" angle="60"/><translate x="-1.1" z="-0.4"/>',
        '<rotate y="1" angle="-40"/><scale x="1.3" y="0.8" z="1"/><translate x="1" z="0.6"/>',
    ]
    for m in moves[1:]:
        assert m in xml
    return head + "".join(group.replace("</transform>", m + "</transform>") for m in moves) + "</scene>\n"


@pytest.mark.mitsuba
def test_flattening_is_mitsubas_instancing(mitsuba_llvm, tmp_path, xml_file):
    # Mitsuba rendering the file (its own instances: rays moved into each instance's
    # frame) vs Mitsuba rendering the same shapes written out without instances, same
    # sampler and seeds: the same paths (measured relative RMSE 4e-8, float rounding of
    # the moved rays; bound 1e-5, while one misplaced instance gives > 1e-2); and the
    # flattened scene the converter builds from the file is the written-out file's
    flat = tmp_path / "flat.xml"
    flat.write_text(_written_out(XML))
    sc, sc_flat = load_scene(xml_file), load_scene(flat)
    for s, t in zip(sc.shapes, sc_flat.shapes, strict=True):
        np.testing.assert_allclose(s.vertices, t.vertices, atol=1e-6)
        assert s.material == t.material
    xml = get_renderer("mitsuba", scene_source="xml")
    a = batches(xml, sc, 64, 1, 0)[0]
    b = batches(xml, sc_flat, 64, 1, 0)[0]
    rel = np.sqrt(np.mean((a - b) ** 2)) / np.sqrt(np.mean(a**2))
    assert rel < 1e-5, rel


@pytest.mark.slow
@pytest.mark.mitsuba
def test_flattened_scene_agrees_with_mitsuba_rendering_the_file(mitsuba_llvm, xml_file):
    # embree on the flattened scene vs Mitsuba on the file: 512 spp x 8 batches, the
    # mean difference's relative s.e. well under the 1 % bound (as the other XML tests)
    sc = load_scene(xml_file)
    a = batches(get_renderer("mitsuba", scene_source="xml"), sc, 512, 8, 0)
    b = batches(get_renderer("embree"), sc, 512, 8, 100)
    rel, ok = agreement(a, b)
    assert np.all(np.abs(rel) < 0.01), f"channel means differ by {rel}"
    assert ok >= 0.97, f"only {ok:.3f} of pixels with |z| < 4"


def test_flattening_over_the_limit_is_refused_before_building(xml_file, monkeypatch):
    # the three copies hold 3 x (12 + 2) triangles; a limit below that refuses the
    # scene in one line naming the file, before any mesh is built
    import harness.scenes.loader as loader

    monkeypatch.setattr(limits, "MAX_FLATTENED_TRIANGLES", 41)
    built = []
    monkeypatch.setattr(loader, "cube_mesh", lambda *a, f=loader.cube_mesh: built.append(1) or f(*a))
    with pytest.raises(SceneError) as e:
        load_scene(xml_file)
    msg = str(e.value)
    assert "\n" not in msg and str(xml_file) in msg and "42 triangles" in msg and "41" in msg, msg
    monkeypatch.setattr(limits, "MAX_FLATTENED_TRIANGLES", 42)
    assert len(load_scene(xml_file).shapes) == 8


@pytest.mark.parametrize(
    "edit, words",
    [
        (
            '<shape type="instance" id="a"><ref id="group"/></shape>',
            '<shape type="instance" id="a"><ref id="floor"/></shape>',
        ),
        (
            '<bsdf type="diffuse"><rgb name="reflectance" value="0.8, 0.3, 0.2"/></bsdf>',
            '<emitter type="area"><rgb name="radiance" value="1, 1, 1"/></emitter>',
        ),
    ],
)
def test_bad_instancing_is_one_line(tmp_path, edit, words):
    xml = XML.replace(
        '<shape type="rectangle">\n        <transform name="to_world"><scale value="3"/>',
        '<shape type="rectangle" id="floor">\n        <transform name="to_world"><scale value="3"/>',
    )
    assert edit in xml
    (tmp_path / "b.xml").write_text(xml.replace(edit, words))
    with pytest.raises(SceneError) as e:
        load_scene(tmp_path / "b.xml")
    msg = str(e.value)
    assert "\n" not in msg and "b.xml:" in msg and ("shapegroup" in msg or "emitters" in msg), msg
