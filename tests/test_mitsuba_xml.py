"""Mitsuba 3 XML import: conversion, agreement with Mitsuba rendering the XML itself, bad input.

The test scene ``tests/data/xml/textured-ggx-thinlens-envmap.xml`` was written for
this test: a bitmap-textured floor, a GGX roughconductor cube, a thin-lens camera
and an importance-sampled envmap.  Its two assets are generated per test (seeded).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from harness import SceneError
from harness.scenes import load_scene

XML = Path(__file__).parent / "data" / "xml" / "textured-ggx-thinlens-envmap.xml"


@pytest.fixture
def xml_scene(tmp_path):
    """The test XML next to its generated texture (8x8 PNG) and envmap (32x16 EXR with a sun)."""
    from PIL import Image as PILImage

    from harness.images import write_exr

    rng = np.random.default_rng(5)
    PILImage.fromarray((rng.random((8, 8, 3)) * 255).astype(np.uint8)).save(tmp_path / "tex.png")
    env = rng.random((16, 32, 3)).astype(np.float32)
    env[3, 7] = 60.0
    write_exr(tmp_path / "sky.exr", env)
    shutil.copy(XML, tmp_path / "scene.xml")
    return tmp_path / "scene.xml"


def _write(tmp_path, body, name="s.xml"):
    p = tmp_path / name
    p.write_text(body)
    return p


SENSOR = """<sensor type="perspective"><float name="fov" value="40"/>
<transform name="to_world"><lookat origin="0, 1, 4" target="0, 0, 0" up="0, 1, 0"/></transform>
<film type="hdrfilm"><integer name="width" value="8"/><integer name="height" value="6"/></film></sensor>"""
LIGHT = """<shape type="rectangle"><bsdf type="twosided"><bsdf type="diffuse"/></bsdf>
<emitter type="area"><rgb name="radiance" value="1, 2, 3"/></emitter></shape>"""


def test_conversion(xml_scene):
    sc = load_scene(xml_scene)
    cam = sc.camera
    assert (cam.kind, cam.aperture_radius, cam.focus_distance) == ("thinlens", 0.08, 3.2)
    assert (cam.width, cam.height) == (24, 24) and sc.integrator.max_depth == 5
    np.testing.assert_allclose(cam.origin, [0, 1.2, 3.5])
    fwd = np.subtract(cam.target, cam.origin)
    np.testing.assert_allclose(fwd / np.linalg.norm(fwd), np.array([0, -0.9, -3.5]) / np.linalg.norm([0, -0.9, -3.5]))
    floor, box = sc.shapes
    assert floor.material.type == "bitmap" and floor.material.uv_scale == (3.0, 3.0)
    assert box.material.type == "roughconductor" and box.material.alpha == 0.2
    assert box.material.eta == (0.2, 0.9, 1.1) and len(box.faces) == 12
    assert sc.environment.type == "envmap" and sc.environment.scale == 1.5
    # overrides win over the XML's film and integrator
    small = load_scene(xml_scene, resolution=(10, 6), max_depth=2)
    assert (small.camera.width, small.camera.height, small.integrator.max_depth) == (10, 6, 2)


def test_content_hash_follows_the_xml_file(xml_scene):
    # the same converted scene from an edited file hashes apart: the conversion drops
    # some of what Mitsuba rendering the file itself sees (one-sided BSDFs, vertex
    # normals), so any edit is a new scene (here only a BSDF id changes)
    import warnings

    text = xml_scene.read_text()
    edited = xml_scene.with_name("edited.xml")
    edited.write_text(
        text.replace('<bsdf type="twosided" id="tex">', '<bsdf type="twosided" id="tex2">').replace(
            '<ref id="tex"/>', '<ref id="tex2"/>'
        )
    )
    a, b = load_scene(xml_scene), load_scene(edited)
    assert a.to_dict(arrays=False)["shapes"] == b.to_dict(arrays=False)["shapes"]
    assert a.content_hash() != b.content_hash()
    assert load_scene(xml_scene).content_hash() == a.content_hash()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert load_scene("cornell-box").xml_sha256 is None


def test_xml_scene_source_refuses_other_scenes_and_values():
    from harness import RendererError
    from harness.renderers.mitsuba import MitsubaRenderer

    with pytest.raises(RendererError, match="scene_source"):
        MitsubaRenderer(scene_source="yaml")
    with pytest.raises(RendererError, match="not a Mitsuba XML file"):
        MitsubaRenderer(scene_source="xml")._xml_path(load_scene("cornell-box"))


def test_original_sensor_document_keeps_the_sensor_and_replaces_film_and_sampler(xml_scene):
    # what Mitsuba parses for the original-XML renders: the file's sensor and defaults,
    # the run's film size, the box filter and the harness's sampler; nothing else
    import xml.etree.ElementTree as ET

    from harness.scenes.mitsuba_xml import original_scene_text, original_sensor_text

    doc = ET.fromstring(original_sensor_text(xml_scene, 10, 6, {"type": "independent", "sample_count": 4}))
    assert [c.tag for c in doc] == ["sensor"] and "$" not in ET.tostring(doc, encoding="unicode")
    sensor = doc.find("sensor")
    assert (
        sensor.get("type") == "thinlens" and float(sensor.find("float[@name='aperture_radius']").get("value")) == 0.08
    )
    film = sensor.find("film")
    assert {c.get("name"): c.get("value") for c in film.findall("integer")} == {"width": "10", "height": "6"}
    assert [r.get("type") for r in film.findall("rfilter")] == ["box"]
    (smp,) = sensor.findall("sampler")
    assert smp.get("type") == "independent" and smp.find("integer").get("value") == "4"
    scene = ET.fromstring(original_scene_text(xml_scene))
    names = [e.get("value") for e in scene.iter("string") if e.get("name") == "filename"]
    assert names == [str(xml_scene.parent.resolve() / "tex.png"), str(xml_scene.parent.resolve() / "sky.exr")]
    # a $default in a file name is substituted before the path is made absolute
    xml_scene.write_text(
        xml_scene.read_text()
        .replace('value="sky.exr"', 'value="$sky"')
        .replace('<default name="spp"', '<default name="sky" value="sky.exr"/><default name="spp"')
    )
    scene = ET.fromstring(original_scene_text(xml_scene))
    assert str(xml_scene.parent.resolve() / "sky.exr") in [e.get("value") for e in scene.iter("string")]


@pytest.mark.parametrize(
    "body, where, text",
    [
        (
            '<scene version="3.0.0"><bsdf type="principled" id="shiny"/></scene>',
            ":1",
            "unsupported Mitsuba plugin 'principled'",
        ),
        (f'<scene version="3.0.0">{SENSOR}\n\n<shape type="torus" id="donut"/></scene>', ":5", "'torus'"),
        (f'<scene version="3.0.0">{SENSOR}\n<emitter type="projector" id="s1"/></scene>', ":4", "id='s1'"),
        (f'<scene version="3.0.0">{SENSOR}\n<integrator type="volpath"/></scene>', ":4", "'volpath'"),
        (
            f'<scene version="3.0.0">{SENSOR}<shape type="rectangle"><bsdf type="roughconductor"><float name="alpha" value="0.1"/>'
            '<string name="distribution" value="phong"/></bsdf></shape></scene>',
            ":3",
            'invalid distribution "phong"',
        ),
        (
            f'<scene version="3.0.0">{SENSOR}<shape type="rectangle" id="r"><bsdf type="twosided"><bsdf type="roughconductor">'
            '<string name="distribution" value="ggx"/><float name="alpha" value="0"/></bsdf></bsdf></shape>'
            f"{LIGHT}</scene>",
            ":3",
            "alpha: must be positive",
        ),
        (
            f'<scene version="3.0.0">{SENSOR}<shape type="rectangle"><bsdf type="dielectric"><float name="int_ior" value="-1.5"/>'
            f"</bsdf></shape>{LIGHT}</scene>",
            ":3",
            "indices of refraction must be positive",
        ),
        (
            f'<scene version="3.0.0">{SENSOR}<shape type="rectangle"><bsdf type="twosided"><bsdf type="diffuse"><texture type="bitmap" '
            f'name="reflectance"><string name="filename" value="missing.png"/></texture></bsdf></bsdf></shape>{LIGHT}</scene>',
            ":3",
            "file not found",
        ),
        (
            f'<scene version="3.0.0">{SENSOR}<shape type="rectangle"><bsdf type="conductor"><string name="material" value="Xx"/>'
            "</bsdf></shape></scene>",
            ":3",
            "Xx",
        ),
        (
            f'<scene version="3.0.0">{SENSOR}<shape type="rectangle"><float name="radius" value="2"/></shape></scene>',
            ":3",
            "not supported by the converter",
        ),
        (
            f'<scene version="3.0.0">{SENSOR}<emitter type="point"><rgb name="intensity" value="nan, 1, 1"/></emitter></scene>',
            ":3",
            "finite",
        ),
        (
            '<?xml version="1.0"?>\n<!DOCTYPE scene [<!ENTITY a "aaaa"><!ENTITY b "&a;&a;&a;">]>\n<scene>&b;</scene>',
            "",
            "not allowed",
        ),
        ('<scene version="3.0.0"><shape type="rectangle"', "", "invalid XML"),
        (
            '<scene version="3.0.0">\n<sensor type="perspective"><float name="far_clip" value="0.001"/></sensor></scene>',
            ":2",
            "must satisfy 0 < near_clip < far_clip",
        ),
    ],
)
def test_bad_xml_is_one_line_naming_file_and_line(tmp_path, body, where, text):
    import warnings

    p = _write(tmp_path, body)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(SceneError) as ei:
            load_scene(p)
    msg = str(ei.value)
    assert "\n" not in msg and msg.startswith(f"{p}{where}"), msg
    assert text in msg, msg


def test_one_sided_bsdfs_convert_as_one_sided_and_twosided_ones_as_two_sided(tmp_path):
    # Mitsuba's bare diffuse/conductor/plastic plugins are one-sided (black from the
    # back); inside twosided they are not; a shape without a BSDF gets Mitsuba's default
    # bare diffuse (shape.cpp); the dielectric has no sides
    p = _write(
        tmp_path,
        f'<scene version="3.0.0">{SENSOR}<shape type="rectangle"><bsdf type="diffuse"/>'
        '<emitter type="area"><float name="radiance" value="1"/></emitter></shape>'
        '<shape type="rectangle"><bsdf type="twosided"><bsdf type="roughplastic"/></bsdf></shape>'
        '<shape type="rectangle"><bsdf type="conductor"/></shape>'
        '<shape type="rectangle"/><shape type="rectangle"><bsdf type="dielectric"/></shape></scene>',
    )
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sc = load_scene(p)
    sides = [getattr(s.material, "one_sided", None) for s in sc.shapes]
    assert sides == [True, False, True, True, None]
    assert sc.shapes[0].material.to_dict()["one_sided"] is True
    assert "one_sided" not in sc.shapes[1].material.to_dict()  # two-sided: the YAML spec's default


def test_yaml_one_sided_key_and_two_sided_default(tmp_path):
    from harness.scenes.loader import parse_scene

    base = {
        "camera": {"origin": [0, 0, -3], "target": [0, 0, 0], "fov": 40},
        "shapes": [{"type": "rectangle", "material": {"type": "diffuse", "albedo": 0.5}}],
        "emitters": [{"type": "constant", "radiance": 1}],
    }
    two = parse_scene(base, "a.yaml", tmp_path)
    assert two.shapes[0].material.one_sided is False
    one = parse_scene(
        {**base, "shapes": [{"type": "rectangle", "material": {"type": "diffuse", "albedo": 0.5, "one_sided": True}}]},
        "b.yaml",
        tmp_path,
    )
    assert one.shapes[0].material.one_sided is True
    assert one.content_hash() != two.content_hash()
    with pytest.raises(SceneError, match="one_sided"):
        parse_scene(
            {**base, "shapes": [{"type": "rectangle", "material": {"type": "diffuse", "one_sided": "yes"}}]},
            "c.yaml",
            tmp_path,
        )


@pytest.mark.mitsuba
def test_cli_render_xml_both_renderers_and_bad_xml_exits_2(xml_scene, tmp_path):
    from harness.images import read_exr

    for renderer in ("embree", "mitsuba"):
        out = tmp_path / f"{renderer}.exr"
        r = subprocess.run(
            [
                sys.executable,
                "-m",
                "harness.cli",
                "render",
                "--scene",
                str(xml_scene),
                "--renderer",
                renderer,
                "--spp",
                "2",
                "--resolution",
                "8x6",
                "--max-depth",
                "3",
                "-o",
                str(out),
            ],
            capture_output=True,
            text=True,
        )
        if renderer == "mitsuba" and r.returncode == 2 and "LLVM" in r.stderr:
            pytest.skip(r.stderr)
        assert r.returncode == 0, r.stderr
        px, meta = read_exr(out)
        assert px.shape == (6, 8, 3) and np.isfinite(px).all() and px.mean() > 0
        assert meta["max_depth"] == 3
    bad = _write(tmp_path, '<scene version="3.0.0"><bsdf type="principled" id="shiny"/></scene>', "bad.xml")
    r = subprocess.run(
        [sys.executable, "-m", "harness.cli", "render", "--scene", str(bad), "-o", str(tmp_path / "x.exr")],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "bad.xml:1" in r.stderr
    assert not (tmp_path / "x.exr").exists()


@pytest.mark.slow
@pytest.mark.mitsuba
def test_run_with_an_xml_scene_agrees_with_mitsuba_rendering_the_xml_itself(xml_scene, tmp_path):
    # One run, three renderers: embree and Mitsuba on the converted scene, and Mitsuba
    # rendering the original XML (scene_source: xml -- its own parser, analytic
    # rectangle, PNG decoding, envmap, thin lens).  The run's references (1024 spp in 8
    # batches, each renderer's own independent sampler) must meet the bar of the scene
    # features for every pair (channel means within 1 %, >= 97 % of pixels |t| < 4;
    # measured: means within 0.4 %, 99.6 % of pixels), and the report's cross-renderer
    # section shows the original-XML rows.  The two Mitsuba references share their
    # sampler's seeds, so they trace the same paths: their difference is the
    # conversion's alone (measured: relative RMSE ~3e-7, float rounding of the analytic
    # rectangle/cube against their triangles; bound 1e-4).
    import pandas as pd

    from harness.cli import main
    from harness.report.builder import ReportBuilder
    from harness.report.data import load_run
    from harness.report.sections import agreement

    cfg = tmp_path / "xml.yaml"
    cfg.write_text(f"""experiment: xml
resolution: 16
cache: {tmp_path / "cache"}
scenes: [scene.xml]
renderers: [embree, mitsuba, {{name: mitsuba, label: mitsuba-xml, options: {{scene_source: xml}}}}]
samplers: [random]
spp: [2]
seeds: 1
reference: {{spp: 1024, batches: 8}}
executor: {{kind: local, workers: 1}}
""")
    out = tmp_path / "run"
    rc = main(["run", str(cfg), "--out", str(out), "--no-report", "--quiet"])
    if rc == 2 and not list(out.glob("renders/**/mitsuba/**/*.exr")):
        pytest.skip("Mitsuba is not usable here")
    assert rc == 0
    renders = sorted(p.relative_to(out).as_posix() for p in out.glob("renders/**/*.exr"))
    for r in ("embree", "mitsuba", "mitsuba-xml"):
        assert any(f"/{r}/" in p for p in renders), renders
    df = pd.read_csv(out / "reference_agreement.csv")
    assert len(df) == 3
    for _, row in df.iterrows():
        for c in "rgb":
            assert abs(row[f"mean_ratio_{c}"] - 1) < 0.01, row.to_dict()
        assert row["z4_share"] >= 0.97, row.to_dict()
        if {row["renderer_a"], row["renderer_b"]} == {"mitsuba", "mitsuba-xml"}:
            assert row["rel_rmse"] < 1e-4, row.to_dict()
    b = ReportBuilder.__new__(ReportBuilder)
    b.run = load_run(out)
    html = agreement.build(b)
    assert html.count("mitsuba-xml (original XML)") == 2 and "Mitsuba's own parser" in html


@pytest.mark.mitsuba
def test_original_xml_with_an_envmap_renders_with_one_thread(xml_scene):
    # Mitsuba's EXR reader deadlocked inside mitsuba.load_string when Dr.Jit had no
    # worker thread (threads: 1): the renderer loads the file with two.  A subprocess,
    # since the thread count is the process's; a hang fails at the timeout
    code = (
        "import warnings; warnings.simplefilter('ignore')\n"
        "from harness.scenes import load_scene\n"
        "from harness.renderers.mitsuba import MitsubaRenderer\n"
        f"sc = load_scene({str(xml_scene)!r}, resolution=8)\n"
        "img = MitsubaRenderer(scene_source='xml', threads=1).render(sc, 'random', None, 2, 0)\n"
        "import drjit as dr\n"
        "print(float(img.pixels.mean()) > 0, dr.thread_count())\n"
    )
    r = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        timeout=120,
        env=dict(os.environ, PYTHONPATH=str(Path(__file__).parent.parent)),
    )
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.split() == ["True", "1"]  # the render itself ran on one thread
