"""``samplerbench scenes``: rows, checks, cache, exit codes and bad input on small XML files.

The scenes are written for these tests (``tests/data/survey/``): ``tiny/room_path.xml``
renders on both renderers (flattened cubes, a cube light, a sphere), ``tiny/sub/hair.xml`` is
refused (no hair BSDF).  The room's committed reference is made per test by Mitsuba
itself rendering the original file, as Mitsuba's own render-test references are.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from harness.cli import main

DATA = Path(__file__).parent / "data" / "survey" / "tiny"


def _fake_reference(scene_path: Path) -> None:
    """``refs/room_ref_rgb.exr`` and its per-sample variance, from Mitsuba on the file itself.

    64 independent batches of 4096 spp: the per-sample variance is the variance of the
    batch means times the samples per batch (what Mitsuba's moment integrator estimates;
    63 degrees of freedom keep its relative error near 18 %: with 8 batches some of the
    192 pixel-channels' variances come out several times too small and even Mitsuba on
    the file itself fails).
    The statistic neglects the reference's own noise: 262144 spp against the render's
    2e6 / 64 = 31250 inflate ``z`` by sqrt(1 + 31250 / 262144) = 1.06 only.
    """
    from harness.images import write_exr
    from harness.renderers import get_renderer
    from harness.scenes import load_scene

    scene = load_scene(scene_path)  # the file's own 8x8 film
    r = get_renderer("mitsuba", scene_source="xml")
    batches = np.stack([r.render(scene, "mitsuba:independent", {}, 4096, 100 + b).pixels for b in range(64)])
    refs = scene_path.parent / "refs"
    refs.mkdir()
    write_exr(refs / "room_ref_rgb.exr", batches.mean(0))
    write_exr(refs / "room_ref_rgb_var.exr", batches.var(0, ddof=1) * 4096)


@pytest.fixture
def tiny(tmp_path):
    folder = tmp_path / "tiny"
    shutil.copytree(DATA, folder)
    return folder


@pytest.mark.mitsuba
def test_command_on_a_tiny_folder(tiny, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["scenes", str(tiny), "--size", "8", "--out", str(out), "--quiet"]) == 0
    text = capsys.readouterr().out
    assert "2 XML scenes" in text and "(0 of 2 rows from the cache)" in text
    df = pd.read_csv(out / "scenes.csv")
    for col in (
        "scene",
        "status",
        "reason",
        "plugin",
        "embree",
        "mitsuba",
        "conversion_rel_rmse",
        "conversion_ok",
        "mean_ratio_r",
        "z4_share",
        "rendertest_embree",
        "sha256",
    ):
        assert col in df.columns
    rows = {r["scene"]: r for r in df.to_dict("records")}
    room, hair = rows["tiny/room_path.xml"], rows["tiny/sub/hair.xml"]
    assert room["status"] == "rendered" and room["embree"] == "ok" and room["mitsuba"] == "ok"
    # cubes are the converter's own triangles and the sphere is tessellated: named, and
    # the conversion measured with
    # Mitsuba's objects swapped for the converted meshes (same paths: float rounding,
    # ~1e-7 relative; the bound is the specified 1e-4)
    assert "cube x3 (own triangles)" in room["approximated"]
    assert "sphere x1 (triangle mesh)" in room["approximated"]
    assert room["conversion_rel_rmse"] <= 1e-4 and room["conversion_ok"]
    assert room["approximation_rel_rmse"] > 1e-3  # different paths: 4 spp of noise
    assert pd.isna(room["rendertest_embree"])  # no refs/ folder
    assert hair["status"] == "refused" and hair["plugin"] == "bsdf hair"
    assert "hair.xml:" in hair["reason"] and "\n" not in hair["reason"]
    page = (out / "index.html").read_text()
    for img in ("embree", "mitsuba", "xml"):
        rel = room[f"img_{img}"]
        assert not rel.startswith("/") and (out / rel).is_file() and f'src="{rel}"' in page
    # cached by file hash: a rerun renders nothing; an edit re-surveys that scene only
    assert main(["scenes", str(tiny), "--size", "8", "--out", str(out), "--quiet"]) == 0
    assert "(2 of 2 rows from the cache)" in capsys.readouterr().out
    p = tiny / "sub" / "hair.xml"
    p.write_text(p.read_text().replace("<!--", "<!-- edited"))
    assert main(["scenes", str(tiny), "--size", "8", "--out", str(out), "--quiet"]) == 0
    assert "(1 of 2 rows from the cache)" in capsys.readouterr().out


@pytest.mark.slow
@pytest.mark.mitsuba
def test_render_test_against_a_reference_mitsuba_made(tiny, tmp_path):
    """Where the folder has ``refs/``, both renderers pass Mitsuba's render test against
    Mitsuba's own reference of the file (~20 s: the reference is 16.7 M samples)."""
    _fake_reference(tiny / "room_path.xml")
    out = tmp_path / "out"
    assert main(["scenes", str(tiny / "room_path.xml"), "--size", "8", "--out", str(out), "--quiet"]) == 0
    room = pd.read_csv(out / "scenes.csv").to_dict("records")[0]
    assert room["refs"] == "room_ref_rgb.exr"
    assert room["rendertest_embree"] == "pass" and room["rendertest_mitsuba"] == "pass"
    assert room["rendertest_xml"] == "pass"  # the control: Mitsuba on the file it was made from
    assert (out / room["img_ref"]).is_file()


def test_bad_path_is_one_line_and_exit_2(tmp_path, capsys):
    assert main(["scenes", str(tmp_path / "missing"), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "missing" in err and "no such file or folder" in err
    (tmp_path / "a.txt").write_text("x")
    assert main(["scenes", str(tmp_path / "a.txt")]) == 2
    assert "not a Mitsuba XML scene file" in capsys.readouterr().err
    assert main(["scenes", str(DATA), "--size", "0"]) == 2
    assert "--size" in capsys.readouterr().err


def test_included_fragments_are_not_scenes(tmp_path):
    from harness.survey.files import dependencies, find_scenes

    (tmp_path / "frag").mkdir()
    (tmp_path / "frag" / "shapes.xml").write_text(
        '<scene version="3.0.0"><shape type="obj"><string name="filename" value="m.obj"/></shape></scene>'
    )
    (tmp_path / "frag" / "bsdfs.xml").write_text('<scene version="3.0.0"><bsdf type="diffuse" id="w"/></scene>')
    (tmp_path / "m.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    (tmp_path / "main.xml").write_text('<scene version="3.0.0"><include filename="frag/shapes.xml"/></scene>')
    found = find_scenes([tmp_path])
    assert found.scenes == [(tmp_path / "main.xml").resolve()]
    assert set(found.included) == {(tmp_path / "frag" / "shapes.xml").resolve()}
    assert found.empty == [(tmp_path / "frag" / "bsdfs.xml").resolve()]  # nothing to render
    # the mesh a fragment names resolves against the including scene's folder (Mitsuba's resolver)
    assert (tmp_path / "m.obj").resolve() in dependencies(tmp_path / "main.xml")
    # named on the command line, a fragment is a scene
    assert find_scenes([tmp_path / "frag" / "shapes.xml"]).scenes == [(tmp_path / "frag" / "shapes.xml").resolve()]


def test_a_scene_past_its_timeout_is_a_row(tmp_path, capsys):
    out = tmp_path / "out"
    # 0.2 s: the worker cannot even import the renderers in that time
    assert main(["scenes", str(DATA / "room_path.xml"), "--out", str(out), "--timeout", "0.2", "--quiet"]) == 1
    df = pd.read_csv(out / "scenes.csv")
    assert df["status"].tolist() == ["timeout"] and "killed" in df["reason"][0]
    assert "timeout                     1" in capsys.readouterr().out


def test_render_test_statistic():
    """Mitsuba's render-test statistic: its colour conversion is Mitsuba's, it passes a render
    whose noise has the reference's variance and fails a 5 % bias."""
    import mitsuba as mi

    from harness.renderers.mitsuba import load_mitsuba
    from harness.survey.rendertest import render_test, spp_for, to_xyz

    load_mitsuba()
    x = np.random.default_rng(1).random((4, 5, 3)).astype(np.float32)
    xyz = mi.Bitmap(x, mi.Bitmap.PixelFormat.RGB).convert(mi.Bitmap.PixelFormat.XYZ, mi.Struct.Type.Float32, False)
    np.testing.assert_allclose(to_xyz(x), np.array(xyz), atol=1e-6)  # float32 rounding
    rng = np.random.default_rng(2)
    ref = rng.uniform(0.2, 1.0, (32, 32, 3))
    var = np.full_like(ref, 0.05)  # per-sample variance: sd of the mean 0.005
    spp = spp_for(32, 32)
    assert spp == 2_000_000 // 1024
    # noise of the mean of spp samples: sd sqrt(var / spp); independent channels in RGB
    # map to XYZ variances sum_j M_ij^2 v, below the statistic's sum_j M_ij v (M_ij < 1)
    noisy = ref + rng.normal(0, np.sqrt(0.05 / spp), ref.shape)
    assert render_test(noisy, spp, ref, var)["passed"]
    assert not render_test(ref * 1.05, spp, ref, var)["passed"]  # z = 0.01..0.05 / 0.005


def test_means_check_takes_a_channel_black_in_both_images_as_agreeing():
    """A channel that is exactly 0 in both references (scenes/hello.xml: a yellow teapot
    under white point lights, blue 0) has no ratio; it agrees, a channel 0 in one only
    does not, and the other channels still need their ratio within MEAN_RTOL."""
    from harness.survey.checks import MEAN_RTOL, means_agree

    a = np.zeros((2, 2, 3))
    a[..., :2] = 0.5
    assert means_agree([1.0, 1.0, float("nan")], a, a)
    b = a.copy()
    b[0, 0, 2] = 0.1  # blue in one image only
    assert not means_agree([1.0, 1.0, float("nan")], a, b)
    assert not means_agree([1.0, 1.0, 0.0], b, a)
    assert not means_agree([1.0, 1 + 2 * MEAN_RTOL, float("nan")], a, a)


def test_page_writes_an_undefined_mean_ratio_as_a_dash(tmp_path):
    """The page shows a channel without a ratio (0 in both images) as "-", as the printed
    rows do, and a ratio of exactly 0 (light in one image only) as 0.0000, not as NaN."""
    from harness.survey.page import write_page

    row = {
        "scene": "s.xml",
        "status": "rendered",
        "mean_ratio_r": 1.0,
        "mean_ratio_g": 0.0,
        "mean_ratio_b": float("nan"),
        "z4_share": 0.99,
        "agreement_spp": 64,
        "agreement_ok": True,
    }
    page = write_page(tmp_path, [row], []).read_text()
    assert "means 1.0000/0.0000/-," in page


def _run_config(tmp_path, scene: Path) -> Path:
    cfg = tmp_path / "run.yaml"
    cfg.write_text(f"""experiment: xml-check
resolution: 8
cache: {tmp_path / "cache"}
scenes: [{scene}]
renderers: [embree]
samplers: [random]
spp: [1]
seeds: 1
reference: {{spp: 4, batches: 2}}
executor: {{kind: local, workers: 1}}
""")
    return cfg


@pytest.mark.mitsuba
def test_a_run_stops_on_a_conversion_mismatch_before_rendering(tmp_path, capsys, monkeypatch):
    """The run-time conversion check: a converter that gets a BSDF wrong (injected here:
    every BSDF becomes a red diffuse) stops the run with one line; nothing is rendered."""
    from harness.renderers.mitsuba import conversion

    monkeypatch.setattr(
        conversion,
        "bsdf_dict",
        lambda material: {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0.9, 0.1, 0.1]}},
    )
    scene = tmp_path / "room_path.xml"
    shutil.copy(DATA / "room_path.xml", scene)
    out = tmp_path / "run"
    assert main(["run", str(_run_config(tmp_path, scene)), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "room_path.xml" in err[0] and "conversion check" in err[0], err
    assert not list(out.glob("renders/**/*.exr")) and not list((tmp_path / "cache").glob("references/*/*.exr"))


@pytest.mark.mitsuba
def test_an_instance_is_checked_against_its_flattened_copies(tmp_path):
    """Instances are flattened into world-space copies (a sphere tessellated): the check
    swaps Mitsuba's instance for those copies and then traces the same paths (relative
    RMSE 0 up to float rounding, <= 1e-4 as every check), while the approximation alone
    (the analytic sphere against its triangles, different paths at 4 spp) is far from 0."""
    from harness.survey import conversion

    found = conversion.check_file(DATA.parent / "instanced_sphere.xml", tmp_path / "cache")
    assert found["conversion_ok"] and found["conversion_rel_rmse"] <= 1e-4, found
    assert "instance x1" in found["approximated"]
    assert found["approximation_rel_rmse"] > 1e-3, found


@pytest.mark.mitsuba
def test_a_run_checks_each_xml_file_once(tmp_path, monkeypatch):
    from harness.survey import conversion

    scene = tmp_path / "room_path.xml"
    shutil.copy(DATA / "room_path.xml", scene)
    found = conversion.check_file(scene, tmp_path / "cache")
    assert found["conversion_ok"] and found["conversion_rel_rmse"] <= 1e-4  # float rounding
    assert len(list((tmp_path / "cache" / "conversion").glob("*.json"))) == 1

    def no_render(path):
        raise AssertionError("the cached verdict was not used")

    monkeypatch.setattr(conversion, "measure", no_render)
    out = tmp_path / "run"
    assert main(["run", str(_run_config(tmp_path, scene)), "--out", str(out), "--no-report", "--quiet"]) == 0
    assert list(out.glob("renders/**/*.exr"))


def test_plugin_inventory_counts_includes_and_takes_status_from_the_rows(tmp_path):
    from harness.survey.inventory import inventory, markdown

    (tmp_path / "frag.xml").write_text(
        '<scene version="3.0.0"><integrator type="$integ"><integer name="max_depth" value="3"/></integrator></scene>'
    )
    (tmp_path / "a.xml").write_text(
        '<scene version="3.0.0"><default name="integ" value="path"/>'
        '<include filename="frag.xml"/><shape type="rectangle">'
        '<bsdf type="plastic"><float name="int_ior" value="1.5"/></bsdf></shape></scene>'
    )
    (tmp_path / "b.xml").write_text('<scene version="3.0.0"><shape type="rectangle"/></scene>')
    rows = [
        {
            "scene": "a.xml",
            "file": str(tmp_path / "a.xml"),
            "status": "refused",
            "reason": f"{tmp_path / 'a.xml'}:1: <bsdf type='plastic'>: unsupported",
            "plugin": "bsdf plastic",
        },
        {"scene": "b.xml", "file": str(tmp_path / "b.xml"), "status": "rendered"},
    ]
    items = {(i["plugin"], i["parameter"]): i for i in inventory(rows)}
    assert items[("integrator path", "max_depth")]["scenes"] == 1  # through the include, $integ expanded
    assert items[("bsdf plastic", "")]["status"] == "refused"
    assert items[("bsdf plastic", "")]["reason"] == "<bsdf type='plastic'>: unsupported"  # no file:line
    assert items[("shape rectangle", "")] == {
        "plugin": "shape rectangle",
        "parameter": "",
        "scenes": 2,
        "rendered": 1,
        "status": "converted",
        "reason": "",
    }
    assert items[("include", "")]["status"] == "not reached"
    assert "| `shape rectangle` | 2 | 1 | converted |" in markdown(list(items.values()))
