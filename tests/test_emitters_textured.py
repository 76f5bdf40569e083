"""Mitsuba 3's ``projector`` emitter and the ``texture`` of its ``spot``: the tracer's
light samples value for value against Mitsuba's own plugins (``sample_direction``
through its Python API, ``scalar_rgb``), the XML import against Mitsuba loading the
file, and converged images of both renderers.

Tolerances: the kernels evaluate the plugins' formulas in float32 in another operation
order (dot products with the frame's axes where Mitsuba multiplies by its inverse
matrix, Dr.Jit's fused multiply-adds), so the uv of a direction or a point differs by a
few float32 ulp (~1e-7); through the bilinear texture (texels up to 1 apart, 4-6 texels
across, the uv scaled by cot(fov / 2) / z) that is up to ~1e-5 of the value, and the
1/(z^2 cos) of the projector another few ulp.  The values are compared with rtol 1e-4
(measured worst case in the test).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from test_scene_features import BOX, CAM, _plane, agreement, batches, mitsuba_llvm  # noqa: F401

from harness import SceneError
from harness.renderers import get_renderer
from harness.renderers.embree import kernels as K
from harness.scenes import load_scene, parse_scene

f32 = np.float32


@pytest.fixture
def mi():
    mi = pytest.importorskip("mitsuba")
    from harness.renderers.mitsuba import load_mitsuba

    load_mitsuba("scalar_rgb")
    return mi


def _png(path, h, w, seed):
    from PIL import Image as PILImage

    rng = np.random.default_rng(seed)
    PILImage.fromarray((rng.random((h, w, 3)) * 255).astype(np.uint8)).save(path)
    return path.name


def _lookat(origin, target, up):
    """The to_world rotation of Mitsuba's look_at (columns: left, up, forward) as a matrix entry."""
    o, t, u = (np.asarray(v, np.float64) for v in (origin, target, up))
    z = (t - o) / np.linalg.norm(t - o)
    x = np.cross(u, z)
    x /= np.linalg.norm(x)
    m = np.eye(4)
    m[:3, :3] = np.stack([x, np.cross(z, x), z], axis=1)
    m[:3, 3] = o
    return [{"matrix": m.tolist()}]


def projector(tmp_path, textured=True, **kw):
    d = {
        "type": "projector",
        "to_world": _lookat([0.6, 2.0, 1.2], [0, 0, 0], [0, 1, 0]),
        "fov": 40,
        "scale": 2.5,
    }
    d["irradiance"] = {"file": _png(tmp_path / "proj.png", 4, 6, 1)} if textured else [1.5, 1.0, 0.5]
    return {**d, **kw}


def spot(tmp_path, **kw):
    return {
        "type": "spot",
        "position": [-0.4, 1.6, 0.5],
        "target": [0, 0, 0],
        "up": [0, 1, 0],
        "intensity": [6, 5, 4],
        "cutoff_angle": 30,
        "beam_width": 20,
        "texture": {"file": _png(tmp_path / "spot.png", 5, 5, 2)},
        **kw,
    }


def _scene(tmp_path, emitters, depth=3):
    d = {
        "camera": CAM,
        "emitters": emitters,
        "integrator": {"max_depth": depth},
        "shapes": [_plane({"type": "diffuse", "albedo": 0.6}, scale=2), BOX],
    }
    return parse_scene(d, "lights.yaml", tmp_path)


@pytest.mark.mitsuba
def test_projector_and_textured_spot_equal_mitsuba(mi, rng, tmp_path):
    # sample_emitter's value and direction at points on and above the floor = Mitsuba's
    # sample_direction of the converted emitters (times 3: our value includes the 1/3
    # choice probability); inside and outside the projector's frustum and the spot's
    # cone.  Measured worst relative difference 1.9e-5.
    from harness.renderers.embree.tracer import SceneData
    from harness.renderers.mitsuba.conversion import emitter_dicts

    sc = _scene(tmp_path, [projector(tmp_path), spot(tmp_path), projector(tmp_path, textured=False)])
    st = SceneData(sc).tables
    assert st.light_textures
    ems = emitter_dicts(mi, sc)
    lights = [mi.load_dict(ems[f"point_{i:03d}"]) for i in range(3)]
    lit = [0, 0, 0]
    for x, y, z in np.c_[
        rng.uniform(-2, 2, (400, 1)), rng.uniform(0, 0.6, (400, 1)), rng.uniform(-2, 2, (400, 1))
    ].astype(f32):
        it = mi.Interaction3f()
        it.p = mi.Point3f(float(x), float(y), float(z))
        for j, (uc, em) in enumerate(zip((0.1, 0.5, 0.9), lights)):
            ok, wx, wy, wz, tfar, e0, e1, e2, pdf, delta = K.sample_emitter(
                f32(uc), f32(0.5), f32(0.5), x, y, z, K.light_tables(st), K.env_tables(st), True, True, False, x, y, z
            )
            ds, val = em.sample_direction(it, mi.Point2f(0.5, 0.5))
            want = np.array(val) * 3
            assert delta
            got = np.array([e0, e1, e2]) if ok else np.zeros(3)
            np.testing.assert_allclose(got, want, rtol=1e-4, atol=1e-6 * max(1.0, want.max()))
            if want.max() > 0:
                lit[j] += 1
                np.testing.assert_allclose([wx, wy, wz], np.array(ds.d), atol=1e-6)
    assert min(lit) > 40 and max(lit) < 1200, lit  # lit and unlit points of each light


LIGHT_SCENES = {
    "projector-textured": lambda t: [projector(t)],
    "projector-constant": lambda t: [projector(t, textured=False)],
    "spot-textured": lambda t: [spot(t)],
}


@pytest.mark.slow
@pytest.mark.mitsuba
@pytest.mark.parametrize("name", list(LIGHT_SCENES))
def test_textured_light_images_agree_with_mitsuba(mitsuba_llvm, tmp_path, name):
    # 512 spp x 8 batches; delta lights give low-variance direct light (the means' s.e.
    # < 0.2 % on these scenes), indirect light through max_depth 3
    sc = _scene(tmp_path, LIGHT_SCENES[name](tmp_path))
    a = batches(mitsuba_llvm, sc, 512, 8, 0)
    b = batches(get_renderer("embree"), sc, 512, 8, 100)
    rel, ok = agreement(a, b)
    assert np.all(np.abs(rel) < 0.01), f"{name}: channel means differ by {rel}"
    assert ok >= 0.97, f"{name}: only {ok:.3f} of pixels with |z| < 4"


@pytest.mark.parametrize(
    "which, em, key, words",
    [
        ("spot", {"up": None}, "up", "needs up"),
        ("spot", {"up": [0.4, -1.6, -0.5]}, "up", "parallel"),
        ("projector", {"fov": 180}, "fov", "(0, 180)"),
        ("projector", {"to_world": [{"scale": 2}]}, "to_world", "rotation and a translation"),
    ],
)
def test_bad_textured_light_is_one_line_naming_the_key(tmp_path, which, em, key, words):
    d = spot(tmp_path, **em) if which == "spot" else projector(tmp_path, **em)
    d = {k: v for k, v in d.items() if v is not None}
    with pytest.raises(SceneError) as e:
        _scene(tmp_path, [d])
    msg = str(e.value)
    assert "\n" not in msg and f"emitters[0].{key}" in msg and words in msg, msg


XML = """<scene version="3.0.0">
    <integrator type="path"><integer name="max_depth" value="3"/></integrator>
    <sensor type="perspective">
        <float name="fov" value="45"/>
        <transform name="to_world"><lookat origin="0, 1.5, 3" target="0, 0, 0" up="0, 1, 0"/></transform>
        <film type="hdrfilm"><integer name="width" value="16"/><integer name="height" value="16"/></film>
    </sensor>
    <emitter type="spot">
        <transform name="to_world"><lookat origin="-0.4, 1.6, 0.5" target="0, 0, 0" up="0, 0, 1"/></transform>
        <rgb name="intensity" value="6, 5, 4"/>
        <float name="cutoff_angle" value="30"/>
        <texture type="bitmap" name="texture"><string name="filename" value="spot.png"/></texture>
    </emitter>
    <emitter type="projector">
        <transform name="to_world"><lookat origin="0.6, 2.0, 1.2" target="0, 0, 0" up="1, 0, 0"/></transform>
        <float name="fov" value="40"/>
        <float name="scale" value="2.5"/>
        <texture type="bitmap" name="irradiance"><string name="filename" value="proj.png"/></texture>
    </emitter>
    <emitter type="projector">
        <transform name="to_world"><lookat origin="0, 2.5, 0" target="0, 0, 0.1" up="0, 0, 1"/></transform>
        <float name="fov" value="25"/>
        <rgb name="irradiance" value="1, 2, 3"/>
    </emitter>
    <shape type="rectangle">
        <transform name="to_world"><scale value="2"/><rotate x="1" angle="-90"/></transform>
        <bsdf type="diffuse"/>
    </shape>
    <shape type="cube">
        <transform name="to_world"><scale value="0.3"/><translate y="0.3"/></transform>
    </shape>
</scene>
"""


@pytest.mark.mitsuba
def test_xml_textured_lights_convert(tmp_path):
    # the converted scene traces the file's paths (Mitsuba renders both; the check of
    # `samplerbench scenes`, relative RMSE <= 1e-4: float rounding when exact)
    from harness.survey.conversion import measure

    _png(tmp_path / "spot.png", 5, 5, 2)
    _png(tmp_path / "proj.png", 4, 6, 1)
    (tmp_path / "t.xml").write_text(XML)
    sc = load_scene(tmp_path / "t.xml")
    sp, pr, pc = sc.point_lights
    assert (sp.type, pr.type, pc.type) == ("spot", "projector", "projector")
    assert sp.texture.data.shape == (5, 5, 3) and pr.texture.data.shape == (4, 6, 3) and pc.texture is None
    assert (pr.fov, pr.scale, pc.irradiance) == (40.0, 2.5, (1.0, 2.0, 3.0))
    assert sp.frame()[2, 1] > 0  # the frame's y axis leans toward the look_at up (+z)
    got = measure(Path(tmp_path / "t.xml"))
    assert got["conversion_ok"], got
