"""The conversion check traces the same paths in every process: the file's emitter order.

Mitsuba's default load of an XML file merges its meshes (the ``merge`` shape) and lists
them, and their area lights, in the order of a hash table keyed by pointers: another
order in each load, so the same light sample picks another emitter.  The check renders
the file from Mitsuba's unmerged load (:func:`harness.survey.checks.original_scene`) and
the conversion reads its emitter order from an unmerged load too: the file's order.
The file here is our own: six OBJ quads sharing two BSDFs, three of them area lights of
different radiance.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

QUADS = {
    "floor": ((0, 0, 0), (2, 0, 0), (0, 0, -2)),
    "back": ((0, 1, -2), (2, 0, 0), (0, 1, 0)),
    "left": ((-2, 1, 0), (0, 0, 2), (0, 1, 0)),
    "light1": ((-0.8, 1.9, -0.5), (0.3, 0, 0), (0, 0, 0.3)),
    "light2": ((0.8, 1.9, -0.5), (0, 0, 0.3), (0.3, 0, 0)),
    "light3": ((0.0, 1.5, -1.9), (0.3, 0, 0), (0, 0.3, 0)),
}
#: the lights' radiances in the file's order
RADIANCES = [(10.0, 10.0, 10.0), (2.0, 6.0, 12.0), (8.0, 4.0, 1.0)]


def _write_scene(folder):
    for name, (c, u, v) in QUADS.items():
        c, u, v = (np.array(x, np.float64) for x in (c, u, v))
        pts = [c - u - v, c + u - v, c + u + v, c - u + v]
        (folder / f"{name}.obj").write_text("".join("v %g %g %g\n" % tuple(p) for p in pts) + "f 1 2 3\nf 1 3 4\n")

    def shape(name, bsdf, radiance=None):
        em = ""
        if radiance is not None:
            em = f'<emitter type="area"><rgb name="radiance" value="{", ".join(map(str, radiance))}"/></emitter>'
        return f'<shape type="obj"><string name="filename" value="{name}.obj"/><ref id="{bsdf}"/>{em}</shape>'

    text = f"""<scene version="3.0.0">
    <integrator type="path"><integer name="max_depth" value="4"/></integrator>
    <sensor type="perspective">
        <float name="fov" value="60"/>
        <transform name="to_world"><lookat origin="0, 1, 4" target="0, 1, 0" up="0, 1, 0"/></transform>
        <film type="hdrfilm"><integer name="width" value="16"/><integer name="height" value="16"/></film>
    </sensor>
    <bsdf type="twosided" id="white"><bsdf type="diffuse"><rgb name="reflectance" value="0.7"/></bsdf></bsdf>
    <bsdf type="twosided" id="red"><bsdf type="diffuse"><rgb name="reflectance" value="0.6, 0.1, 0.1"/></bsdf></bsdf>
    {shape("floor", "white")}
    {shape("back", "red")}
    {shape("left", "white")}
    {shape("light1", "white", RADIANCES[0])}
    {shape("light2", "white", RADIANCES[1])}
    {shape("light3", "red", RADIANCES[2])}
</scene>
"""
    path = folder / "three-lights.xml"
    path.write_text(text)
    return path


def _radiances(mscene) -> list:
    import mitsuba as mi

    return [
        tuple(round(float(x), 5) for x in np.ravel(np.array(mi.traverse(em)["radiance.value"])))
        for em in mscene.emitters()
    ]


@pytest.mark.mitsuba
def test_conversion_check_renders_the_files_emitter_order_in_every_load(tmp_path):
    from harness.renderers.mitsuba import MitsubaRenderer
    from harness.scenes import load_scene
    from harness.survey.checks import CHECK_SAMPLER, compare_conversion, original_renderer, original_scene

    path = _write_scene(tmp_path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sc = load_scene(path, resolution=16)
    # the unmerged load's order is the file's (Mitsuba's merged load gave another order
    # in about half of the processes tried, in this file's scalar_rgb and llvm loads)
    assert tuple(sc.emitter_order) == (0, 1, 2)
    conv = MitsubaRenderer()
    assert _radiances(conv.mitsuba_scene(sc)) == RADIANCES
    # four loads, each by a new renderer: the same order each time (with the merged load
    # each had about one chance in two of another order)
    for _ in range(4):
        assert _radiances(original_scene(MitsubaRenderer(scene_source="xml"), sc)) == RADIANCES
    xml = MitsubaRenderer(scene_source="xml")
    a = original_renderer(xml, sc).render(sc, CHECK_SAMPLER, {}, 4, 0)
    b = conv.render(sc, CHECK_SAMPLER, {}, 4, 0)
    found = compare_conversion(sc, xml, b, a, 4)
    # the same paths: float rounding only (2.3e-7 measured; the check's bound 1e-4),
    # where another emitter order gave 0.64-0.71
    assert b.pixels.mean() > 0
    assert found["conversion_ok"] and found["conversion_rel_rmse"] < 1e-5
