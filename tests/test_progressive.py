"""Progressive (nested) spp sweeps: every level of a nested sampler from one render.

Provenance of the expectations: for a nested sampler the first n samples of a pixel at
spp N are its samples at spp n (``samplers.facts(name).nested``, checked by the sampler
contract tests), and the tracer sums a pixel's samples in sample order in float64, so
each level must be bit-identical to a separate render.  Mitsuba averages each pass
inside its kernels in float32 and the bridge combines passes in float64, so there the
levels agree with separate renders only up to float accumulation order.
"""

from __future__ import annotations

import numpy as np
import pytest

from harness import store
from harness.cli import main
from harness.config import parse_config_text
from harness.images import read_exr
from harness.renderers import get_renderer
from harness.run.jobs import NestedRenderJob
from harness.run.plan import plan
from harness.scenes import load_scene

LEVELS = [1, 2, 4, 8]


@pytest.mark.parametrize("name", ["random", "sobol", "pmj02", "fixed"])
def test_embree_levels_bit_identical_to_separate_renders(name):
    sc = load_scene("cornell-box", resolution=16)
    r = get_renderer("embree", threads=2, chunk_size=1000)  # chunks split pixels' sample runs
    images = r.render_levels(sc, name, {}, LEVELS, 5)
    assert [im.metadata["spp"] for im in images] == LEVELS
    for im in images:
        sep = r.render(sc, name, {}, im.metadata["spp"], 5)
        np.testing.assert_array_equal(im.pixels, sep.pixels)
        assert im.nan_count == sep.nan_count
        assert im.metadata["progressive_spp"] == LEVELS[-1]
    # each level is charged what a render of its own costs under the model the passes are
    # fitted with (harness.renderers.level_time): setup + F + c n, affine in n, c >= 0
    secs = np.array([im.render_seconds for im in images])
    c, a = np.polyfit(LEVELS, secs, 1)
    np.testing.assert_allclose(secs, a + c * np.array(LEVELS), rtol=1e-9, atol=1e-12)
    assert c >= 0 and a >= 0


def test_levels_refuse_a_sampler_that_is_not_nested():
    from harness import RendererError

    sc = load_scene("soft-shadow", resolution=8)
    with pytest.raises(RendererError, match="not nested"):
        get_renderer("embree").render_levels(sc, "stratified", {}, LEVELS, 0)


@pytest.mark.mitsuba
@pytest.mark.parametrize("max_lanes", [None, 16 * 16 * 2])
def test_mitsuba_levels_equal_separate_renders_up_to_float_order(max_lanes):
    # max_lanes = 2 spp per pass: levels 4 and 8 take several passes each
    sc = load_scene("cornell-box", resolution=16)
    r = get_renderer("mitsuba", **({"max_lanes": max_lanes} if max_lanes else {}))
    images = r.render_levels(sc, "sobol", {}, LEVELS, 2)
    for im in images:
        sep = get_renderer("mitsuba").render(sc, "sobol", {}, im.metadata["spp"], 2)
        # float32 means of up to 8 samples of O(1) radiance, combined in another order:
        # a few ulps (2^-23 relative) of the pixel value
        np.testing.assert_allclose(im.pixels, sep.pixels, rtol=1e-5, atol=1e-6)


CFG = """experiment: prog
resolution: 16
cache: {cache}
scenes: [soft-shadow]
renderers: [embree]
samplers: [random, stratified]
spp: [1, 2, 4, 8]
seeds: 2
reference: {{spp: 64, batches: 4}}
executor: {{kind: local, workers: 1}}
{extra}"""


def _cfg(tmp_path, extra="", name="prog.yaml"):
    p = tmp_path / name
    p.write_text(CFG.format(cache=tmp_path / "cache", extra=extra))
    return p


def test_plan_groups_nested_samplers_only(tmp_path):
    cfg = parse_config_text(_cfg(tmp_path).read_text(), str(tmp_path / "prog.yaml"))
    p = plan(cfg, tmp_path / "run")
    assert p.progressive == {("embree", "random")}
    assert len(p.groups) == 2  # one per seed
    assert all([j.spp for j in g] == [1, 2, 4, 8] and j.sampler.name == "random" for g in p.groups for j in g)
    units = p.units_todo()
    nested = [u for u in units if isinstance(u, NestedRenderJob)]
    assert len(nested) == 2 and len(units) == 2 + 8  # stratified: one job per level
    npx = 16 * 16
    assert sum(u.cost for u in units) == npx * (2 * 8 + 2 * (1 + 2 + 4 + 8))
    off = parse_config_text(_cfg(tmp_path, "progressive: false\n").read_text(), str(tmp_path / "prog.yaml"))
    q = plan(off, tmp_path / "run")
    assert not q.groups and len(q.units_todo()) == 16
    # progressive is how, not what: the run folder's config hash is the same
    assert off.content_hash() == cfg.content_hash()


def test_dry_run_says_which_samplers_are_progressive(tmp_path, capsys):
    assert main(["run", str(_cfg(tmp_path)), "--out", str(tmp_path / "run"), "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert "progressive (all spp levels from one render): random (embree)" in out
    assert "stratified (embree)" not in out


def _rows(run_dir):
    return {r["job_id"]: r for r in (store.read_json(f) for f in sorted((run_dir / "rows").glob("*.json")))}


def test_run_progressive_equals_per_level_and_resumes_whole_groups(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    assert main(["run", str(_cfg(tmp_path)), "--out", str(a), "--no-report", "--quiet"]) == 0
    assert (
        main(
            [
                "run",
                str(_cfg(tmp_path, "progressive: false\n", name="p2.yaml")),
                "--out",
                str(b),
                "--no-report",
                "--quiet",
            ]
        )
        == 0
    )
    ra, rb = _rows(a), _rows(b)
    assert set(ra) == set(rb) and len(ra) == 16
    skip = {"render_seconds", "samples_per_second", "exr_sha256"}  # timing; the EXR header: progressive_spp
    for jid in ra:
        ka, kb = ra[jid]["row"], rb[jid]["row"]
        assert {k: v for k, v in ka.items() if k not in skip} == {k: v for k, v in kb.items() if k not in skip}
        pa, _ = read_exr(a / ka["exr"])
        pb, _ = read_exr(b / kb["exr"])
        np.testing.assert_array_equal(pa, pb)

    # an interrupted progressive group (one level's row and image missing) reruns whole;
    # every other job keeps its files (attempt ids unchanged)
    victim = next(j for j in ra if "random" in j and "spp2-seed1" in j)
    (a / "rows" / f"{victim}.json").unlink()
    (a / ra[victim]["exr"]).unlink()
    before = {j: r["attempt"] for j, r in ra.items()}
    assert main(["run", str(_cfg(tmp_path)), "--out", str(a), "--no-report", "--quiet"]) == 0
    after = _rows(a)
    rerun = {j for j in after if after[j]["attempt"] != before.get(j)}
    assert rerun == {j for j in ra if "random" in j and j.endswith("seed1")}
    for j in rerun:
        pa, _ = read_exr(a / after[j]["row"]["exr"])
        pb, _ = read_exr(b / rb[j]["row"]["exr"])
        np.testing.assert_array_equal(pa, pb)
    assert after[victim]["row"]["spp"] == 2
