"""A bitmap's ``wrap_mode`` (repeat, mirror, clamp) and ``filter_type`` (bilinear, nearest).

* the texel-index mapping against a closed form written independently of Dr.Jit's
  (the mirror as a fold of period 2n), numpy and the compiled one;
* the tracer's compiled lookup (``kernels.bitmap_texel``, read by material textures and
  light textures alike) against ``Bitmap.eval`` bit for bit, on texel centres and
  borders, outside [0, 1] and negative;
* ``Bitmap.eval`` against Mitsuba 3's own ``bitmap`` plugin (``scalar_rgb`` and
  ``llvm_ad_rgb``, ``eval`` at the same uv) for every mode, from in-memory texels and
  from an 8-bit PNG Mitsuba reads itself;
* the YAML keys and the XML import, bad values refused in one line, the XML
  conversion check, and a converged image of both renderers (channel means within
  1 %, >= 97 % of pixels with |z| < 4, as tests/test_scene_features.py).

Tolerances.  ``nearest`` picks a texel: its value is that float32 texel exactly, and
the texel is chosen from float32 coordinates computed as Mitsuba computes them
(``s = u * scale + offset``, then ``s * W``), so values are compared exactly: with
power-of-two scales every border lookup rounds alike on both sides, and with other
scales (where Mitsuba's ``u * scale + offset`` is one fused operation) the float64
product rounded once to float32 gives the same coordinate; measured equal on random
and border lookups in both variants.  ``bilinear`` weights are float64 here and
float32 in Mitsuba: its float32 ``s`` (|s| <= 6.3, half an ulp 2.4e-7, times 7 texels)
and ``s W - 1/2`` (|x| <= 44, half an ulp 1.9e-6) move a weight by <= 3.6e-6, texels
are in [0, 1]: atol 5e-6 (tests/test_textured.py's bound).  An 8-bit PNG is decoded
by Mitsuba in float32 and by the loader in float64: rtol 2e-5, atol 2e-6, as
tests/test_scene_features.py's PNG lookup.
"""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from test_scene_features import CAM, LIGHT, agreement, batches, mitsuba_llvm  # noqa: F401
from test_textures_kernel import _edge_uv

from harness import SceneError
from harness.renderers import get_renderer
from harness.renderers.embree import kernels as K
from harness.renderers.embree.textures import TextureTables, texture_albedo, texture_albedo_numpy
from harness.renderers.mitsuba.conversion import texture_dict
from harness.scenes import load_scene, parse_scene
from harness.scenes.spec import FILTER_TYPES, WRAP_MODES, Bitmap, wrap_texel

f32 = np.float32
MODES = [(w, f) for w in WRAP_MODES for f in FILTER_TYPES]
MODE_IDS = [f"{w}-{f}" for w, f in MODES]


def _fold(i: int, n: int, mode: str) -> int:
    """The index of texel ``i`` of an ``n``-texel row, written out: repeat tiles, clamp
    holds the edge, mirror folds the line at every border (period 2n)."""
    if mode == "repeat":
        return i % n
    if mode == "clamp":
        return min(max(i, 0), n - 1)
    p = i % (2 * n)
    return p if p < n else 2 * n - 1 - p


@pytest.mark.parametrize("mode", WRAP_MODES)
def test_wrap_index_equals_its_closed_form(mode):
    i = np.arange(-40, 41, dtype=np.int64)
    code = {"repeat": K.WRAP_REPEAT, "mirror": K.WRAP_MIRROR, "clamp": K.WRAP_CLAMP}[mode]
    for n in range(1, 8):
        want = [_fold(int(x), n, mode) for x in i]
        assert wrap_texel(i, n, mode).tolist() == want
        assert [K.wrap_texel(np.int64(x), np.int64(n), code) for x in i] == want
    # Mitsuba's mirror repeats the border texel once: ... 1 0 | 0 1 2 3 | 3 2 ...
    assert wrap_texel(np.arange(-2, 6), 4, "mirror").tolist() == [1, 0, 0, 1, 2, 3, 3, 2]


def _textures(rng, wrap, filt):
    kw = {"wrap_mode": wrap, "filter_type": filt}
    return [
        Bitmap("a.exr", rng.random((5, 7, 3), dtype=f32), (1.0, 1.0), True, **kw),  # odd, non-square
        Bitmap("b.exr", rng.random((1, 4, 3), dtype=f32), (2.5, -0.75), True, (0.125, 0.6), **kw),  # one row
        Bitmap("c.exr", rng.random((16, 16, 3), dtype=f32), (3.0, 1.5), True, (0.1, 0.3), **kw),
    ]


def _lookup(textures, uv):
    """(len(textures), N, 3): the compiled lookup and Bitmap.eval of every texture at
    ``uv`` (N, 2); each lookup a triangle whose corners all carry the uv, hit at
    barycentrics (0, 0)."""
    k, n = len(textures), len(uv)
    sd = SimpleNamespace(
        albedo=np.zeros((k * n, 3), f32),
        checker_id=np.repeat(np.arange(k, dtype=np.int32), n),
        uv=np.repeat(np.tile(np.asarray(uv, f32), (k, 1))[:, None, :], 3, axis=1),
        checkers=list(textures),
    )
    tri = np.arange(k * n, dtype=np.int32)
    z = np.zeros(k * n, f32)
    return texture_albedo(sd, tri, z, z).reshape(k, n, 3), texture_albedo_numpy(sd, tri, z, z).reshape(k, n, 3)


@pytest.mark.parametrize("wrap, filt", MODES, ids=MODE_IDS)
def test_kernel_equals_numpy_on_edges(wrap, filt):
    rng = np.random.default_rng(5)
    textures = _textures(rng, wrap, filt)
    e = _edge_uv()
    u, v = np.meshgrid(e, e[::7])
    uv = np.stack([u.ravel(), v.ravel()], axis=1).astype(f32)
    uv = np.concatenate([uv, rng.uniform(-3, 3, (2000, 2)).astype(f32)])
    got, want = _lookup(textures, uv)
    np.testing.assert_array_equal(got.view(np.uint32), want.view(np.uint32))
    # the light textures' tables (the same packing) through the same function
    t = TextureTables.pack(textures)
    for k in range(len(textures)):
        light = np.array([K.bitmap_texel(k, a, b, t.p64, t.shape, t.texels) for a, b in uv[::13]], f32)
        np.testing.assert_array_equal(light.view(np.uint32), want[k, ::13].view(np.uint32))


def test_modes_differ_only_outside_the_unit_square(rng):
    # inside [0, 1]^2 away from the border half-texels the wrap modes agree; outside
    # they differ (each mode is really applied), nearest differs from bilinear
    data = rng.random((5, 7, 3), dtype=f32)
    inside = rng.uniform(0.15, 0.85, (500, 2)).astype(f32)
    outside = rng.uniform(1.2, 1.8, (500, 2)).astype(f32)
    vals = {m: Bitmap("t.exr", data, wrap_mode=m[0], filter_type=m[1]) for m in MODES}
    for f in FILTER_TYPES:
        ref = vals["repeat", f].eval(inside)
        for w in WRAP_MODES:
            np.testing.assert_array_equal(vals[w, f].eval(inside), ref)
        outs = [vals[w, f].eval(outside) for w in WRAP_MODES]
        assert all(np.abs(a - b).max() > 0.1 for i, a in enumerate(outs) for b in outs[i + 1 :])
    assert np.abs(vals["mirror", "nearest"].eval(inside) - vals["mirror", "bilinear"].eval(inside)).max() > 0.05


# -- Mitsuba as peer -------------------------------------------------------------------------
def _border_uv(bmp) -> np.ndarray:
    """uv whose lookups fall on texel borders (s W integral) and centres (s W + 1/2
    integral) over three periods each side of [0, 1], their float32 neighbours, and
    0, 1, -1, 2: u paired with a cycling v and v with a cycling u."""
    h, w = bmp.data.shape[:2]

    def axis(n, sc, of):
        s = np.concatenate([np.arange(-3 * n, 4 * n + 1) / n, (np.arange(-3 * n, 4 * n) + 0.5) / n])
        x = ((s - of) / sc).astype(f32)
        x = np.concatenate([x, np.nextafter(x, f32(np.inf)), np.nextafter(x, f32(-np.inf))])
        return np.concatenate([x, np.asarray([0, 1, -1, 2, -0.0], f32)])

    u = axis(w, bmp.uv_scale[0], bmp.uv_offset[0])
    v = axis(h, bmp.uv_scale[1], bmp.uv_offset[1])
    a = np.stack([u, np.resize(v[::-1], len(u))], axis=1)
    b = np.stack([np.resize(u[::3], len(v)), v], axis=1)
    return np.concatenate([a, b]).astype(f32)


def _mitsuba_eval(mi, tex, uv) -> np.ndarray:
    """Mitsuba's ``eval`` of a loaded texture at ``uv`` (N, 2): (N, 3)."""
    if mi.variant().startswith("scalar"):
        si = mi.SurfaceInteraction3f()
        out = []
        for u, v in uv:
            si.uv = mi.Point2f(float(u), float(v))
            out.append(np.array(tex.eval(si)))
        return np.array(out, f32)
    import drjit as dr

    si = dr.zeros(mi.SurfaceInteraction3f, len(uv))
    si.uv = mi.Point2f(mi.Float(uv[:, 0]), mi.Float(uv[:, 1]))
    return np.array(tex.eval(si), f32).reshape(3, -1).T


@pytest.fixture(params=["scalar_rgb", "llvm_ad_rgb"])
def mi_variant(request):
    mi = pytest.importorskip("mitsuba")
    from harness import RendererError
    from harness.renderers.mitsuba import load_mitsuba

    try:
        load_mitsuba(request.param)
    except RendererError as e:
        pytest.skip(str(e))
    return mi


@pytest.mark.mitsuba
@pytest.mark.parametrize("wrap, filt", MODES, ids=MODE_IDS)
def test_lookup_equals_mitsuba(mi_variant, rng, wrap, filt):
    mi = mi_variant
    kw = {"wrap_mode": wrap, "filter_type": filt}
    # power-of-two scales: s = u * scale + offset and s W are exact or rounded alike
    # on both sides at every border; the second texture's scales are not
    exact = Bitmap("a.exr", rng.random((5, 7, 3), dtype=f32), (2.0, 4.0), True, (0.25, -0.5), **kw)
    other = Bitmap("b.exr", rng.random((5, 7, 3), dtype=f32), (3.0, -1.5), True, (0.1, 0.3), **kw)
    for bmp, uv in [
        (exact, _border_uv(exact)),
        (other, rng.uniform(-2, 2, (600, 2)).astype(f32)),
        (other, _border_uv(other)),
    ]:
        got, oracle = _lookup([bmp], uv)
        np.testing.assert_array_equal(got, oracle)
        want = _mitsuba_eval(mi, mi.load_dict(texture_dict(mi, bmp)), uv)
        if filt == "nearest":  # the same texel: the same float32 value
            np.testing.assert_array_equal(got[0], want)
        else:  # measured worst 2.3e-6 (either variant)
            np.testing.assert_allclose(got[0], want, rtol=1e-5, atol=5e-6)


@pytest.mark.mitsuba
@pytest.mark.parametrize("wrap, filt", MODES, ids=MODE_IDS)
def test_png_lookup_equals_mitsuba_reading_the_file(mi_variant, rng, tmp_path, wrap, filt):
    # Mitsuba reads the 8-bit sRGB PNG itself (the XML path), the loader decodes it
    from PIL import Image as PILImage

    from harness.scenes.loader import _Ctx, load_texture

    mi = mi_variant
    PILImage.fromarray((rng.random((6, 10, 3)) * 255).astype(np.uint8)).save(tmp_path / "tex.png")
    data = load_texture(_Ctx("t"), tmp_path / "tex.png", "file")
    ours = Bitmap("tex.png", data, (2.0, 2.0), False, (-0.5, -0.5), wrap_mode=wrap, filter_type=filt)
    tex = mi.load_dict(
        {
            "type": "bitmap",
            "filename": str(tmp_path / "tex.png"),
            "wrap_mode": wrap,
            "filter_type": filt,
            "to_uv": mi.ScalarTransform4f().translate([-0.5, -0.5, 0]) @ mi.ScalarTransform4f().scale([2, 2, 1]),
        }
    )
    uv = np.concatenate([_border_uv(ours), rng.uniform(-1.5, 2.5, (300, 2)).astype(f32)])
    np.testing.assert_allclose(ours.eval(uv), _mitsuba_eval(mi, tex, uv), rtol=2e-5, atol=2e-6)


# -- scene files ------------------------------------------------------------------------------
def _png(path: Path, h: int = 4, w: int = 6, seed: int = 4) -> Path:
    from PIL import Image as PILImage

    rng = np.random.default_rng(seed)
    PILImage.fromarray((rng.uniform(0.05, 0.95, (h, w, 3)) * 255).astype(np.uint8)).save(path)
    return path


#: four tiles, each a texture with s = 2 u - 1/2 (the corpus scene's to_uv): a quarter
#: period outside [0, 1] on each side, where the modes differ
TILES = [("mirror", "bilinear"), ("mirror", "nearest"), ("clamp", "bilinear"), ("repeat", "nearest")]


def wrap_scene(tmp_path: Path):
    _png(tmp_path / "tex.png")
    shapes = [
        {
            "type": "rectangle",
            "to_world": [
                {"scale": 0.45},
                {"rotate": {"axis": [1, 0, 0], "angle": -90}},
                {"translate": [-0.5 + (k % 2), 0, -0.5 + (k // 2)]},
            ],
            "material": {
                "type": "bitmap",
                "file": "tex.png",
                "uv_scale": 2,
                "uv_offset": -0.5,
                "wrap_mode": w,
                "filter_type": f,
            },
        }
        for k, (w, f) in enumerate(TILES)
    ]
    return parse_scene({"camera": {**CAM, "resolution": 24}, "shapes": [*shapes, LIGHT]}, "wrap.yaml", tmp_path)


def test_yaml_keys_reach_the_spec_and_defaults_keep_the_dict(tmp_path):
    sc = wrap_scene(tmp_path)
    got = [(s.material.wrap_mode, s.material.filter_type) for s in sc.shapes[:4]]
    assert got == TILES
    d = sc.shapes[0].material.to_dict()
    assert (d["wrap_mode"], "filter_type" in d) == ("mirror", False)
    # a default bitmap's dict (and so a scene's content hash) is as before the keys
    plain = Bitmap("t.png", np.zeros((2, 2, 3), f32)).to_dict()
    assert "wrap_mode" not in plain and "filter_type" not in plain


@pytest.mark.parametrize(
    "where",
    ["material", "opacity", "normalmap", "light"],
)
@pytest.mark.parametrize("key, value", [("wrap_mode", "border"), ("filter_type", "bicubic")])
def test_bad_mode_is_one_line_naming_the_key(tmp_path, where, key, value):
    _png(tmp_path / "tex.png")
    tex = {"file": "tex.png", key: value}
    emitters = []
    mat = {"type": "bitmap", **tex}
    if where == "opacity":
        mat = {"type": "mask", "opacity": tex, "bsdf": {"type": "diffuse"}}
    elif where == "normalmap":
        mat = {"type": "normalmap", "normalmap": tex, "bsdf": {"type": "diffuse"}}
    elif where == "light":
        mat = {"type": "diffuse"}
        emitters = [
            {
                "type": "spot",
                "position": [0, 2, 0],
                "target": [0, 0, 0],
                "up": [0, 0, 1],
                "intensity": 1,
                "texture": tex,
            }
        ]
    d = {"camera": CAM, "shapes": [{"type": "rectangle", "material": mat}, LIGHT], "emitters": emitters}
    with pytest.raises(SceneError) as e:
        parse_scene(d, "bad.yaml", tmp_path)
    msg = str(e.value)
    allowed = WRAP_MODES if key == "wrap_mode" else FILTER_TYPES
    assert "\n" not in msg and "bad.yaml" in msg and f".{key}" in msg and value in msg, msg
    assert all(a in msg for a in allowed), msg


XML = """<scene version="3.0.0">
    <sensor type="perspective">
        <float name="fov" value="45"/>
        <transform name="to_world"><lookat origin="0, 0, 8" target="0, 0, 0" up="0, 1, 0"/></transform>
        <film type="hdrfilm"><integer name="width" value="16"/><integer name="height" value="16"/></film>
    </sensor>
    <integrator type="path"><integer name="max_depth" value="2"/></integrator>
    <emitter type="point"><transform name="to_world"><translate z="10"/></transform>
        <rgb name="intensity" value="100"/></emitter>
    {shapes}
</scene>
"""
SHAPE = """<shape type="rectangle">
        <transform name="to_world"><translate x="{x}" y="{y}"/></transform>
        <bsdf type="diffuse"><texture type="bitmap" name="reflectance">
            <transform name="to_uv"><scale value="2"/><translate value="-.5,-.5, 0"/></transform>
            <string name="filename" value="tex.png"/>{extra}
        </texture></bsdf>
    </shape>"""


def _xml(tmp_path: Path, modes) -> Path:
    _png(tmp_path / "tex.png")
    shapes = []
    for k, (w, f) in enumerate(modes):
        extra = "".join(
            f'\n            <string name="{n}" value="{v}"/>' for n, v in (("wrap_mode", w), ("filter_type", f)) if v
        )
        shapes.append(SHAPE.format(x=-2.2 + 2.2 * (k % 3), y=-1.1 + 2.2 * (k // 3), extra=extra))
    (tmp_path / "t.xml").write_text(XML.replace("{shapes}", "\n    ".join(shapes)))
    return tmp_path / "t.xml"


#: the corpus scene's six textures (tests/scenes/texture_interp), the default spelled out
XML_MODES = [(w, f) for f in ("bilinear", "nearest") for w in ("repeat", "mirror", "clamp")]


def test_xml_modes_convert(tmp_path):
    sc = load_scene(_xml(tmp_path, [*XML_MODES[1:], (None, None)]))
    got = [(s.material.wrap_mode, s.material.filter_type) for s in sc.shapes]
    assert got == [*XML_MODES[1:], ("repeat", "bilinear")]
    assert all(s.material.uv_scale == (2.0, 2.0) and s.material.uv_offset == (-0.5, -0.5) for s in sc.shapes)


@pytest.mark.parametrize("key, value", [("wrap_mode", "border"), ("filter_type", "bicubic")])
def test_xml_bad_mode_is_one_line(tmp_path, key, value):
    modes = [("border", None)] if key == "wrap_mode" else [(None, "bicubic")]
    with pytest.raises(SceneError) as e:
        load_scene(_xml(tmp_path, modes))
    msg = str(e.value)
    assert "\n" not in msg and "t.xml" in msg and key in msg and value in msg, msg


@pytest.mark.mitsuba
def test_xml_conversion_traces_the_files_paths(tmp_path):
    # the survey's conversion check (harness.survey.conversion.measure): Mitsuba on the
    # converted scene and on the file itself trace the same paths (bound 1e-4)
    from harness.survey.conversion import measure

    got = measure(_xml(tmp_path, XML_MODES))
    assert got["conversion_ok"] and got["conversion_rel_rmse"] < 1e-4, got


@pytest.mark.slow
@pytest.mark.mitsuba
def test_wrap_modes_image_agrees_with_mitsuba(mitsuba_llvm, tmp_path):
    # 8 independent batches of 128 spp per renderer, as tests/test_scene_features.py's
    # feature scenes (the difference of the image means has s.e. <= 0.26 % there)
    sc = wrap_scene(tmp_path)
    a = batches(mitsuba_llvm, sc, 128, 8, 0)
    b = batches(get_renderer("embree"), sc, 128, 8, 100)
    rel, ok = agreement(a, b)
    assert np.all(np.abs(rel) < 0.01), f"channel means differ by {rel}"
    assert ok >= 0.97, f"only {ok:.3f} of pixels with |z| < 4"
