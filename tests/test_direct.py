"""Mitsuba 3's ``direct`` integrator: the XML import, its dimension layout, and Mitsuba
itself as the oracle of both.

With one emitter and one BSDF sample ``direct`` is ``path`` with ``max_depth`` 2
(spec.Integrator): the same MIS weights (the sample fractions 1/2 cancel in the power
heuristic, scaling by 1/2 is exact in float), emitted radiance at the camera hit, no
Russian roulette; only the order of the BSDF sample's dimensions differs (direction
before lobe choice), which the tests below read off Mitsuba's own calls.  Other counts
(``emitter_samples`` light and ``bsdf_samples`` BSDF samples, MIS weights with the
sample fractions) are checked against Mitsuba's converged image of the same file.
"""

from __future__ import annotations

import numpy as np
import pytest
from test_scene_features import BOX, CAM, LIGHT, _plane, agreement, batches, mitsuba_llvm  # noqa: F401

from harness import SceneError
from harness.renderers import get_renderer
from harness.renderers.embree import layout as L
from harness.scenes import load_scene, parse_scene

XML = """<scene version="3.0.0">
    <integrator type="moment"><integrator type="direct">{params}</integrator></integrator>
    <sensor type="perspective">
        <float name="fov" value="45"/>
        <transform name="to_world"><lookat origin="0, 1.5, 3" target="0, 0, 0" up="0, 1, 0"/></transform>
        <film type="hdrfilm"><integer name="width" value="16"/><integer name="height" value="16"/></film>
    </sensor>
    <emitter type="point"><point name="position" x="-0.5" y="1.2" z="0.6"/><rgb name="intensity" value="2"/></emitter>
    <shape type="rectangle">
        <transform name="to_world"><scale value="0.5"/><rotate x="1" angle="90"/><translate x="0.3" y="1.5" z="0.2"/></transform>
        <emitter type="area"><rgb name="radiance" value="8"/></emitter>
    </shape>
    <shape type="rectangle">
        <transform name="to_world"><scale value="2"/><rotate x="1" angle="-90"/></transform>
        <bsdf type="roughconductor"><float name="alpha" value="0.15"/></bsdf>
    </shape>
    <shape type="cube">
        <transform name="to_world"><scale value="0.3"/><translate y="0.3"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.8, 0.3, 0.2"/></bsdf>
    </shape>
</scene>
"""


BSDF_ONLY = '<integer name="emitter_samples" value="0"/><integer name="bsdf_samples" value="1"/>'
LIGHT_ONLY = '<integer name="emitter_samples" value="1"/><integer name="bsdf_samples" value="0"/>'
#: the integrator block of the corpus's scenes/hello.xml: four light samples, no BSDF sample
FOUR_LIGHT = '<integer name="emitter_samples" value="4"/><integer name="bsdf_samples" value="0"/>'
TWO_THREE = '<integer name="emitter_samples" value="2"/><integer name="bsdf_samples" value="3"/>'


def _xml(tmp_path, params="", extra=""):
    p = tmp_path / "direct.xml"
    p.write_text(XML.format(params=params).replace("</scene>", extra + "</scene>"))
    return p


def test_xml_direct_converts(tmp_path):
    sc = load_scene(_xml(tmp_path))
    assert (sc.integrator.type, sc.integrator.max_depth) == ("direct", 2)
    assert sc.integrator.to_dict()["type"] == "direct"
    # an explicit depth asks for Mitsuba's path integrator
    over = load_scene(_xml(tmp_path), max_depth=3).integrator
    assert (over.type, over.max_depth) == ("path", 3)
    same = load_scene(_xml(tmp_path, '<integer name="shading_samples" value="1"/>')).integrator
    assert same.type == "direct"
    bsdf = load_scene(_xml(tmp_path, BSDF_ONLY)).integrator
    assert (bsdf.type, bsdf.emitter_samples, bsdf.to_dict()["emitter_samples"]) == ("direct", 0, 0)
    light = load_scene(_xml(tmp_path, LIGHT_ONLY)).integrator
    assert (light.type, light.emitter_samples, light.bsdf_samples, light.to_dict()["bsdf_samples"]) == (
        "direct",
        1,
        0,
        0,
    )


@pytest.mark.parametrize(
    "params, counts",
    [
        (FOUR_LIGHT, (4, 0)),
        (TWO_THREE, (2, 3)),
        ('<integer name="shading_samples" value="3"/>', (3, 3)),  # the default of both
        ('<integer name="bsdf_samples" value="2"/>', (1, 2)),  # emitter_samples: shading_samples' 1
    ],
)
def test_xml_direct_sample_counts(tmp_path, params, counts):
    # Mitsuba's own defaults: shading_samples (default 1) for the count not given
    sc = load_scene(_xml(tmp_path, params))
    i = sc.integrator
    assert (i.type, i.max_depth, i.emitter_samples, i.bsdf_samples) == ("direct", 2, *counts)
    d = i.to_dict()
    assert (d.get("emitter_samples", 1), d.get("bsdf_samples", 1)) == counts
    # the Mitsuba conversion passes the counts on to Mitsuba's direct
    from harness.renderers.mitsuba.conversion import integrator_dict

    m = integrator_dict(i)
    assert (m["type"], m["emitter_samples"], m["bsdf_samples"], m["hide_emitters"]) == ("direct", *counts, False)


@pytest.mark.parametrize(
    "params, key",
    [
        ('<integer name="emitter_samples" value="0"/><integer name="bsdf_samples" value="0"/>', "emitter_samples"),
        ('<integer name="shading_samples" value="0"/>', "shading_samples"),
        ('<integer name="emitter_samples" value="65"/>', "emitter_samples"),
        ('<integer name="bsdf_samples" value="-1"/>', "bsdf_samples"),
        ('<integer name="shading_samples" value="2"/><integer name="bsdf_samples" value="1"/>', "shading_samples"),
        ('<boolean name="hide_emitters" value="true"/>', "hide_emitters"),
    ],
)
def test_xml_direct_refusals_are_one_line(tmp_path, params, key):
    p = _xml(tmp_path, params)
    with pytest.raises(SceneError) as e:
        load_scene(p)
    msg = str(e.value)
    assert "\n" not in msg and f"{p}:2" in msg and key in msg and "allowed" in msg, msg


def test_yaml_direct_needs_depth_2():
    d = {
        "camera": CAM,
        "integrator": {"type": "direct", "max_depth": 3},
        "shapes": [_plane({"type": "diffuse"}), LIGHT],
    }
    with pytest.raises(SceneError) as e:
        parse_scene(d, "d.yaml", ".")
    assert "integrator.max_depth" in str(e.value)
    d["integrator"] = {"type": "direct"}
    assert parse_scene(d, "d.yaml", ".").integrator.max_depth == 2


@pytest.mark.parametrize(
    "integ, key",
    [
        ({"type": "direct", "emitter_samples": 4, "bsdf_samples": 0}, None),
        ({"type": "direct", "emitter_samples": 2, "bsdf_samples": 3}, None),
        ({"type": "direct", "emitter_samples": 0, "bsdf_samples": 0}, "integrator.emitter_samples"),
        ({"type": "direct", "bsdf_samples": 65}, "integrator.bsdf_samples"),
        ({"type": "path", "emitter_samples": 2}, "integrator.emitter_samples"),
    ],
)
def test_yaml_direct_sample_counts(integ, key):
    d = {"camera": CAM, "integrator": integ, "shapes": [_plane({"type": "diffuse"}), LIGHT]}
    if key is None:
        i = parse_scene(d, "d.yaml", ".").integrator
        assert (i.emitter_samples, i.bsdf_samples) == (integ["emitter_samples"], integ["bsdf_samples"])
        return
    with pytest.raises(SceneError) as e:
        parse_scene(d, "d.yaml", ".")
    msg = str(e.value)
    assert "\n" not in msg and key in msg and "allowed" in msg, msg


def test_layout_direct_columns():
    # the light sample in offsets 0-1 (and 4), the BSDF direction in 2-3, the lobe in 4;
    # BSDF sampling only: the direction in 0-1, the lobe in 2
    dims = L.vertex_dims(0, False, direct=True)
    base = L.bounce_base()
    assert dims[L.LIGHT_CHOICE] == base and dims[L.BSDF_DIR : L.BSDF_DIR + 2] == [base + 2, base + 3]
    assert dims[L.BSDF_LOBE] == base + 4
    dims = L.vertex_dims(0, False, direct=True, emitter_samples=0)
    assert dims[L.BSDF_DIR : L.BSDF_DIR + 2] == [base, base + 1] and dims[L.BSDF_LOBE] == base + 2
    with pytest.raises(ValueError):
        L.vertex_dims(1, False, direct=True)


@pytest.mark.parametrize("n_e, n_b", [(1, 1), (0, 1), (1, 0), (4, 0), (2, 3), (3, 1), (0, 3)])
def test_layout_direct_rounds_read_mitsuba_s_dimensions(n_e, n_b):
    # Mitsuba draws the n_e light samples (2D each), then per BSDF sample its direction
    # (2D) and lobe (1D): 2 n_e + 3 n_b dimensions, each in exactly one role here
    rounds = [L.direct_offsets(r, n_e, n_b) for r in range(max(n_e, n_b))]
    light = [o for r, c in enumerate(rounds) if r < n_e for o in c[: L.LIGHT_POINT + 1]]
    bsdf = [o for r, c in enumerate(rounds) if r < n_b for o in (*c[L.BSDF_DIR : L.BSDF_DIR + 2], c[L.BSDF_LOBE])]
    assert light == list(range(2 * n_e)) and bsdf == list(range(2 * n_e, 2 * n_e + 3 * n_b))
    # the light point's second coordinate: BSDF sample r's lobe offset where there is
    # one, past Mitsuba's dimensions where not; a different one in every round
    third = [c[L.LIGHT_POINT + 1] for r, c in enumerate(rounds) if r < n_e]
    assert third == [2 * n_e + 3 * r + 2 for r in range(n_e)]
    assert all(t >= 2 * n_e + 3 * n_b for r, t in enumerate(third) if r >= n_b)
    with pytest.raises(ValueError):
        L.direct_offsets(max(n_e, n_b), n_e, n_b)


# -- Mitsuba as the oracle ------------------------------------------------------------------
def _calls_and_permuted(mi, perm):
    """A Python sampler logging its calls and drawing dimension ``perm.get(d, d)`` at ``d``."""
    import drjit as dr

    import samplers

    UInt32, Float, Point2f = mi.UInt32, mi.Float, mi.Point2f
    log = []
    shared = samplers.create("random", seed=5, spp=4)

    class Sampler(mi.Sampler):
        def __init__(self, props):
            mi.Sampler.__init__(self, props)
            self.dim = UInt32(0)
            self.lane = UInt32(0)

        def seed(self, seed, wavefront_size=0xFFFFFFFF):
            self.lane = dr.arange(UInt32, wavefront_size)
            self.dim = dr.zeros(UInt32, wavefront_size)

        def next_1d(self, active=True):
            log.append(1)
            d = self.dim
            self.dim = d + 1
            drawn = d
            for a, b in perm.items():
                drawn = dr.select(d == a, UInt32(b), drawn)
            return Float(shared.sample(self.lane // 4, self.lane % 4, drawn))

        def next_2d(self, active=True):
            a = self.next_1d(active)
            b = self.next_1d(active)
            log[-2:] = [2]
            return Point2f(a, b)

        def clone(self):
            other = Sampler(mi.Properties())
            other.dim, other.lane = UInt32(self.dim), UInt32(self.lane)
            return other

        def schedule_state(self):
            dr.schedule(self.dim, self.lane)

        def advance(self):
            pass

        def set_sample_count(self, spp):
            pass

        def sample_count(self):
            return 4

    return log, Sampler


@pytest.mark.mitsuba
def test_mitsuba_direct_is_path_depth_2_with_the_layout_s_dimensions(mitsuba_llvm, tmp_path):
    # Mitsuba's direct draws (after the film position) 2D emitter, 2D BSDF direction,
    # 1D lobe: DIRECT_OFFSETS; its path 2D, 1D, 2D, 1D (RR).  With path's dimensions
    # permuted to direct's order both give the same image: equal up to the float32
    # rounding of the products' order (direct: mis * f * L, path: throughput * (f * L * mis);
    # measured 2.4e-8 relative RMSE)
    mi = mitsuba_llvm._mitsuba()
    from harness.scenes.mitsuba_xml import original_scene_text

    scene = mi.load_string(original_scene_text(_xml(tmp_path)), optimize=False)
    base = L.bounce_base()
    to_direct = {base + o: base + L.DIRECT_OFFSETS[c] for c, o in enumerate(L.bounce_offsets(False))}
    imgs, orders = {}, {}
    for name, integ, perm in [
        ("direct", {"type": "direct"}, {}),
        ("path", {"type": "path", "max_depth": 2}, to_direct),
    ]:
        log, cls = _calls_and_permuted(mi, perm)
        mi.register_sampler(f"sb_test_{name}", lambda p, cls=cls: cls(p))
        sensor = mi.load_dict(
            {
                "type": "perspective",
                "fov": 45,
                "to_world": mi.ScalarTransform4f().look_at(origin=[0, 1.5, 3], target=[0, 0, 0], up=[0, 1, 0]),
                "film": {"type": "hdrfilm", "width": 16, "height": 16, "rfilter": {"type": "box"}},
                "sampler": {"type": f"sb_test_{name}"},
            }
        )
        imgs[name] = np.array(mi.render(scene, sensor=sensor, integrator=mi.load_dict(integ), spp=4), np.float64)
        orders[name] = list(log)
    assert orders["direct"] == [2, 2, 2, 1]  # film, emitter, BSDF direction, lobe
    log, cls = _calls_and_permuted(mi, {})
    mi.register_sampler("sb_test_bsdf", lambda p: cls(p))
    sensor = mi.load_dict({"type": "perspective", "sampler": {"type": "sb_test_bsdf"}})
    mi.render(scene, sensor=sensor, integrator=mi.load_dict({"type": "direct", "emitter_samples": 0}), spp=4)
    assert log == [2, 2, 1]  # film, BSDF direction, lobe: DIRECT_BSDF_OFFSETS
    log.clear()
    mi.render(scene, sensor=sensor, integrator=mi.load_dict({"type": "direct", "bsdf_samples": 0}), spp=4)
    assert log == [2, 2]  # film, light sample: DIRECT_OFFSETS' light columns
    assert orders["path"][:4] == [2, 2, 1, 2]  # film, emitter, lobe, BSDF direction (then RR)
    a, b = imgs["direct"], imgs["path"]
    assert a.mean() > 0.01
    rel = np.sqrt(np.mean((a - b) ** 2)) / np.sqrt(np.mean(b**2))
    assert rel < 1e-5, rel


@pytest.mark.mitsuba
@pytest.mark.parametrize("n_e, n_b", [(4, 0), (2, 3), (0, 2)])
def test_mitsuba_direct_draws_the_layout_s_dimensions(mitsuba_llvm, tmp_path, n_e, n_b):
    # Mitsuba's calls after the film position: its n_e light samples (2D each), then
    # each BSDF sample's direction (2D) before its lobe (1D): layout.direct_offsets
    mi = mitsuba_llvm._mitsuba()
    from harness.scenes.mitsuba_xml import original_scene_text

    scene = mi.load_string(original_scene_text(_xml(tmp_path)), optimize=False)
    log, cls = _calls_and_permuted(mi, {})
    mi.register_sampler("sb_test_counts", lambda p: cls(p))
    sensor = mi.load_dict({"type": "perspective", "sampler": {"type": "sb_test_counts"}})
    integ = mi.load_dict({"type": "direct", "emitter_samples": n_e, "bsdf_samples": n_b})
    mi.render(scene, sensor=sensor, integrator=integ, spp=4)
    assert log == [2] + [2] * n_e + [2, 1] * n_b


#: a constant environment (light samples and BSDF samples that escape), a glass sphere (a
#: delta BSDF: no light sample, its BSDF samples weighted 1 / bsdf_samples) and a rough
#: plastic (a lobe choice), added to XML for one of the counts below
GLASS_ENV = """    <emitter type="constant"><rgb name="radiance" value="0.3"/></emitter>
    <shape type="sphere"><point name="center" x="-0.5" y="0.3" z="0.4"/><float name="radius" value="0.25"/>
        <bsdf type="dielectric"/></shape>
    <shape type="rectangle">
        <transform name="to_world"><scale value="0.3"/><rotate x="1" angle="-90"/><translate x="0.6" y="0.02" z="0.5"/>
        </transform>
        <bsdf type="roughplastic"><float name="alpha" value="0.2"/><rgb name="diffuse_reflectance" value="0.2, 0.5, 0.3"/>
        </bsdf>
    </shape>
"""
THREE_ONE = '<integer name="emitter_samples" value="3"/><integer name="bsdf_samples" value="1"/>'


@pytest.mark.slow
@pytest.mark.mitsuba
@pytest.mark.parametrize(
    "params, extra",
    [("", ""), (BSDF_ONLY, ""), (LIGHT_ONLY, ""), (FOUR_LIGHT, ""), (TWO_THREE, ""), (THREE_ONE, GLASS_ENV)],
    ids=["both", "bsdf-only", "light-only", "4-light-0-bsdf", "2-light-3-bsdf", "3-light-1-bsdf-glass-env"],
)
def test_direct_image_agrees_with_mitsuba_rendering_the_file(tmp_path, params, extra):
    # an area light, a point light (delta: weight 1 per light sample whatever their
    # count, as Mitsuba 3.9 weighs it, so 4 light samples count it 4 times; unseen by
    # BSDF sampling only), a rough conductor (both strategies matter, their MIS weights
    # with the sample fractions 2/5 and 3/5 in 2-light-3-bsdf) and a diffuse box; 512 spp
    # x 8 batches, the means' s.e. < 0.3 % (more samples per path only lower it; with
    # GLASS_ENV measured 0.16-0.22 % at 256 spp)
    sc = load_scene(_xml(tmp_path, params, extra))
    a = batches(get_renderer("mitsuba", scene_source="xml"), sc, 512, 8, 0)
    b = batches(get_renderer("embree"), sc, 512, 8, 100)
    rel, ok = agreement(a, b)
    assert np.all(np.abs(rel) < 0.01), f"channel means differ by {rel}"
    assert ok >= 0.97, f"only {ok:.3f} of pixels with |z| < 4"
