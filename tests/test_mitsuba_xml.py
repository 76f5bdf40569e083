"""Mitsuba 3 XML import: conversion, agreement with Mitsuba rendering the XML itself, bad input.

The test scene ``tests/data/xml/textured-ggx-thinlens-envmap.xml`` was written for
this test: a bitmap-textured floor, a GGX roughconductor cube, a thin-lens camera
and an importance-sampled envmap.  Its two assets are generated per test (seeded).
"""
from __future__ import annotations

import shutil
import subprocess
import sys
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


@pytest.mark.slow
@pytest.mark.mitsuba
def test_agrees_with_mitsuba_rendering_the_xml_itself(xml_scene):
    # Mitsuba loads the original XML (its own analytic rectangle, PNG decoding, envmap
    # from the file, thin lens) and renders with its independent sampler; the embree
    # tracer renders the converted scene.  Same bar as the cross-renderer tests
    # (channel means within 1 %, >= 97 % of pixels |z| < 4, 8 batches of 128 spp;
    # measured here: means within 0.03 %, 99.1 % of pixels).
    from harness import RendererError
    from harness.renderers import get_renderer
    from harness.renderers.mitsuba import load_mitsuba
    from test_scene_features import agreement, batches

    try:
        mi = load_mitsuba("llvm_ad_rgb")
    except RendererError as e:
        pytest.skip(str(e))
    direct = mi.load_file(str(xml_scene))
    a = np.stack([np.array(mi.render(direct, spp=128, seed=i))[..., :3] for i in range(8)])
    b = batches(get_renderer("embree"), load_scene(xml_scene), 128, 8, 100)
    rel, ok = agreement(a, b)
    assert np.all(np.abs(rel) < 0.01), rel
    assert ok >= 0.97, ok


@pytest.mark.parametrize("body, where, text", [
    ('<scene><bsdf type="plastic" id="shiny"/></scene>', ":1", "unsupported Mitsuba plugin 'plastic'"),
    (f'<scene>{SENSOR}\n\n<shape type="torus" id="donut"/></scene>', ":5", "'torus'"),
    (f'<scene>{SENSOR}\n<emitter type="spot" id="s1"/></scene>', ":4", "id='s1'"),
    (f'<scene>{SENSOR}\n<integrator type="volpath"/></scene>', ":4", "'volpath'"),
    (f'<scene>{SENSOR}<shape type="rectangle"><bsdf type="roughconductor"><float name="alpha" value="0.1"/>'
     '</bsdf></shape></scene>', ":3", "beckmann"),
    (f'<scene>{SENSOR}<shape type="rectangle" id="r"><bsdf type="twosided"><bsdf type="roughconductor">'
     '<string name="distribution" value="ggx"/><float name="alpha" value="0"/></bsdf></bsdf></shape>'
     f'{LIGHT}</scene>', ":3", "alpha: must be positive"),
    (f'<scene>{SENSOR}<shape type="rectangle"><bsdf type="dielectric"><float name="int_ior" value="-1.5"/>'
     f'</bsdf></shape>{LIGHT}</scene>', ":3", "int_ior: must be positive"),
    (f'<scene>{SENSOR}<shape type="rectangle"><bsdf type="twosided"><bsdf type="diffuse"><texture type="bitmap" '
     f'name="reflectance"><string name="filename" value="missing.png"/></texture></bsdf></bsdf></shape>{LIGHT}</scene>',
     ":3", "file not found"),
    (f'<scene>{SENSOR}<shape type="rectangle"><bsdf type="conductor"><string name="material" value="Au"/>'
     '</bsdf></shape></scene>', ":3", "presets"),
    (f'<scene>{SENSOR}<shape type="rectangle"><float name="radius" value="2"/></shape></scene>', ":3",
     "not supported by the converter"),
    (f'<scene>{SENSOR}<emitter type="point"><rgb name="intensity" value="nan, 1, 1"/></emitter></scene>', ":3",
     "finite"),
    ('<?xml version="1.0"?>\n<!DOCTYPE scene [<!ENTITY a "aaaa"><!ENTITY b "&a;&a;&a;">]>\n<scene>&b;</scene>',
     "", "not allowed"),
    ('<scene><shape type="rectangle"', "", "invalid XML"),
])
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


def test_one_sided_bsdfs_and_vertex_normals_warn(tmp_path):
    p = _write(tmp_path, f'<scene>{SENSOR}<shape type="rectangle"><bsdf type="diffuse"/>'
                         '<emitter type="area"><float name="radiance" value="1"/></emitter></shape></scene>')
    with pytest.warns(UserWarning, match="two-sided"):
        sc = load_scene(p)
    assert sc.shapes[0].material.type == "diffuse"


def test_cli_render_xml_both_renderers_and_bad_xml_exits_2(xml_scene, tmp_path):
    from harness.images import read_exr

    for renderer in ("embree", "mitsuba"):
        out = tmp_path / f"{renderer}.exr"
        r = subprocess.run([sys.executable, "-m", "harness.cli", "render", "--scene", str(xml_scene),
                            "--renderer", renderer, "--spp", "2", "--resolution", "8x6", "--max-depth", "3",
                            "-o", str(out)], capture_output=True, text=True)
        if renderer == "mitsuba" and r.returncode == 2 and "LLVM" in r.stderr:
            pytest.skip(r.stderr)
        assert r.returncode == 0, r.stderr
        px, meta = read_exr(out)
        assert px.shape == (6, 8, 3) and np.isfinite(px).all() and px.mean() > 0
        assert meta["max_depth"] == 3
    bad = _write(tmp_path, '<scene><bsdf type="plastic" id="shiny"/></scene>', "bad.xml")
    r = subprocess.run([sys.executable, "-m", "harness.cli", "render", "--scene", str(bad),
                        "-o", str(tmp_path / "x.exr")], capture_output=True, text=True)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "bad.xml:1" in r.stderr
    assert not (tmp_path / "x.exr").exists()


@pytest.mark.slow
def test_run_with_an_xml_scene_in_both_renderers(xml_scene, tmp_path):
    from harness.cli import main

    cfg = tmp_path / "xml.yaml"
    cfg.write_text(f"""experiment: xml
resolution: 12
cache: {tmp_path / 'cache'}
scenes: [scene.xml]
renderers: [embree, mitsuba]
samplers: [random]
spp: [2, 4]
seeds: 1
reference: {{spp: 16, batches: 2}}
executor: {{kind: local, workers: 1}}
""")
    out = tmp_path / "run"
    assert main(["run", str(cfg), "--out", str(out), "--no-report", "--quiet"]) == 0
    renders = sorted(p.relative_to(out).as_posix() for p in out.glob("renders/**/*.exr"))
    assert any("/embree/" in r for r in renders) and any("/mitsuba/" in r for r in renders), renders
