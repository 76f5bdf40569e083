"""The experiment runner end to end, with the real embree renderer at tiny resolution.

Resolutions are 16x16 (the smallest SSIM's 11-pixel window accepts with margin) so a
whole experiment renders in seconds on CI's 2 cores.
"""

from __future__ import annotations

import json
import shutil
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from harness import store
from harness.cli import main
from harness.config import parse_config_text
from harness.images import read_exr


@dataclass(frozen=True)
class _FakeJob:
    """The fields of a job that LocalExecutor reads (it decides by renderer name and kind)."""

    id: str
    renderer: SimpleNamespace
    kind: str | None = None
    phase: str | None = None
    rendered_before: bool = False


def _job(jid, renderer, kind=None):
    return _FakeJob(jid, SimpleNamespace(name=renderer), kind)


TINY = """experiment: tiny
resolution: 16
cache: {cache}
scenes: [soft-shadow]
renderers: [embree]
samplers: [random, {{name: halton, params: {{randomization: owen}}}}]
spp: [1, 4]
seeds: 2
reference: {{spp: 64, batches: 4}}
executor: {{kind: local, workers: {workers}}}
"""


def write_cfg(tmp_path, text=TINY, workers=1, name="tiny.yaml", **fmt):
    p = tmp_path / name
    p.write_text(text.format(cache=tmp_path / "cache", workers=workers, **fmt))
    return p


def run_cli(*argv):
    return main(["run", *map(str, argv), "--no-report", "--quiet"])


def rows_by_id(run_dir: Path) -> dict:
    return {p.stem: json.loads(p.read_text()) for p in (run_dir / "rows").glob("*.json")}


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    """One finished tiny run (shared by the read-only tests below)."""
    tmp = tmp_path_factory.mktemp("tiny")
    cfg = write_cfg(tmp)
    out = tmp / "run"
    assert run_cli(cfg, "--out", out) == 0
    return tmp, cfg, out


def test_run_folder_layout(tiny_run, capsys):
    tmp, cfg, out = tiny_run
    # 1 scene x 1 renderer x 2 samplers x 2 spp x 2 seeds
    rows = rows_by_id(out)
    assert len(rows) == 8
    for name in ("config.yaml", "machine.json", "run.json", "results.csv"):
        assert (out / name).is_file(), name
    machine = json.loads((out / "machine.json").read_text())
    assert machine["version"] == store.VERSION and machine["versions"]["numpy"] == np.__version__
    for jid, r in rows.items():
        exr = out / r["exr"]
        assert store.sha256_file(exr) == r["exr_sha256"]
        assert store.verify(exr)["sha256"] == r["exr_sha256"]
        px, meta = read_exr(exr)
        assert px.shape == (16, 16, 3)
        assert (meta["spp"], meta["seed"]) == (r["row"]["spp"], r["row"]["seed"])
    df = pd.read_csv(out / "results.csv")
    assert len(df) == 8 and df["job_id"].is_unique and (df["version"] == store.VERSION).all()
    assert set(df["label"]) == {"random", "halton-owen"} and set(df["sampler"]) == {"random", "halton"}
    ref = out / "references" / "soft-shadow" / "embree.exr"
    meta = json.loads((out / "references" / "soft-shadow" / "embree.json").read_text())
    assert store.sha256_file(ref) == meta["mean_sha256"] and (meta["spp"], meta["batches"]) == (64, 4)


def test_reference_is_batch_mean_and_variance(tiny_run):
    """mean = average of the batch images; var_of_mean = s^2 / B (batch means, ddof=1)."""
    tmp, cfg, out = tiny_run
    meta = json.loads((out / "references" / "soft-shadow" / "embree.json").read_text())
    batches = [
        read_exr(tmp / "cache" / "references" / meta["key"] / f"batch-{b}.exr")[0].astype(np.float64) for b in range(4)
    ]
    for b, seed in enumerate(meta["batch_seeds"]):
        assert read_exr(tmp / "cache" / "references" / meta["key"] / f"batch-{b}.exr")[1]["seed"] == seed
    stack = np.stack(batches)
    mean, _ = read_exr(out / "references" / "soft-shadow" / "embree.exr")
    var, _ = read_exr(out / "references" / "soft-shadow" / "embree.var.exr")
    # float32 storage: agreement to float32 rounding of the float64 result
    np.testing.assert_allclose(mean, stack.mean(0), rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(var, stack.var(0, ddof=1) / 4, rtol=1e-5, atol=1e-12)
    # batch seeds are distinct from the render seeds (independent reference)
    assert not set(meta["batch_seeds"]) & {0, 1}


def test_rerun_recomputes_nothing(tiny_run, capsys):
    tmp, cfg, out = tiny_run
    before = rows_by_id(out)
    mtimes = {p: p.stat().st_mtime_ns for p in (out / "renders").rglob("*.exr")}
    capsys.readouterr()
    assert run_cli(cfg, "--out", out) == 0
    text = capsys.readouterr().out
    assert "0 rendered, 8 cached" in text and "references: 0 built, 1 cached" in text
    # the unique attempt id of every row is unchanged: no job ran again
    assert {k: v["attempt"] for k, v in rows_by_id(out).items()} == {k: v["attempt"] for k, v in before.items()}
    assert {p: p.stat().st_mtime_ns for p in (out / "renders").rglob("*.exr")} == mtimes
    # the last line names the run folder and its index.html
    assert text.strip().splitlines()[-1].startswith(f"run folder: {out}")
    assert "index.html" in text.strip().splitlines()[-1]


def test_dry_run_writes_nothing(tmp_path, capsys):
    cfg = write_cfg(tmp_path)
    out = tmp_path / "run"
    assert main(["run", str(cfg), "--out", str(out), "--dry-run"]) == 0
    text = capsys.readouterr().out
    assert not out.exists() and not (tmp_path / "cache").exists()
    assert "job matrix" in text and "renders: 8 jobs, 8 to run" in text
    # path samples of the renders: 16*16 px * 2 seeds * (random, nested: one render at
    # 4 spp; halton owen, not nested: 1 + 4 spp)
    assert f"{16 * 16 * 2 * (4 + 5):.3g} path samples" in text


def test_only_runs_a_subset(tmp_path):
    cfg = write_cfg(tmp_path)
    out = tmp_path / "run"
    assert run_cli(cfg, "--out", out, "--only", "sampler=halton-owen,spp=4") == 0
    assert sorted(rows_by_id(out)) == [
        "soft-shadow--embree--halton-owen--spp4-seed0",
        "soft-shadow--embree--halton-owen--spp4-seed1",
    ]


def test_only_rejects_unknown_values(tmp_path, capsys):
    cfg = write_cfg(tmp_path)
    assert main(["run", str(cfg), "--out", str(tmp_path / "r"), "--only", "sampler=sobol"]) == 2
    err = capsys.readouterr().err
    assert "sampler 'sobol' is not in this experiment" in err and "allowed: random, halton-owen" in err
    assert not (tmp_path / "r").exists()


def test_corrupt_render_is_recomputed_identically(tmp_path):
    cfg = write_cfg(tmp_path)
    out = tmp_path / "run"
    assert run_cli(cfg, "--out", out) == 0
    before = rows_by_id(out)
    victim = "soft-shadow--embree--random--spp4-seed1"
    exr = out / before[victim]["exr"]
    good = exr.read_bytes()
    exr.write_bytes(good[:100])  # truncate one finished render
    assert run_cli(cfg, "--out", out) == 0
    after = rows_by_id(out)
    assert exr.read_bytes() == good  # deterministic: the same bytes again
    assert after[victim]["attempt"] != before[victim]["attempt"]
    # random is nested: its levels of seed 1 are one progressive job, which reruns whole
    group = {k for k in before if "--random--" in k and k.endswith("seed1")}
    assert all(after[k]["attempt"] != before[k]["attempt"] for k in group)
    assert all(after[k]["attempt"] == before[k]["attempt"] for k in before if k not in group)


def test_truncated_cached_reference_is_rebuilt(tmp_path, recwarn):
    cfg = write_cfg(tmp_path)
    out = tmp_path / "run"
    assert run_cli(cfg, "--out", out) == 0
    meta = json.loads((out / "references" / "soft-shadow" / "embree.json").read_text())
    cached = tmp_path / "cache" / "references" / f"{meta['key']}.exr"
    good = cached.read_bytes()
    cached.write_bytes(good[: len(good) // 3])
    shutil.rmtree(tmp_path / "cache" / "references" / meta["key"])  # batches gone too: re-render
    before = rows_by_id(out)
    assert run_cli(cfg, "--out", out) == 0
    # rebuilt from freshly rendered batches: bit-identical (counter-based sampler, fixed seeds)
    assert cached.read_bytes() == good
    assert store.verify_cached_reference(tmp_path / "cache", meta["key"]) is not None
    # the reference content did not change, so no render row is stale
    assert {k: v["attempt"] for k, v in rows_by_id(out).items()} == {k: v["attempt"] for k, v in before.items()}


def test_changed_reference_recomputes_metrics_not_images(tmp_path):
    """A row measured against another reference is stale; its verified image is reused."""
    cfg = write_cfg(tmp_path)
    out = tmp_path / "run"
    assert run_cli(cfg, "--out", out) == 0
    before = rows_by_id(out)
    meta = json.loads((out / "references" / "soft-shadow" / "embree.json").read_text())
    victim = next(iter(before))
    r = before[victim]
    r["reference_sha256"] = "0" * 64
    store.write_json_atomic(out / "rows" / f"{victim}.json", r)
    exr = out / r["exr"]
    mtime = exr.stat().st_mtime_ns
    assert run_cli(cfg, "--out", out) == 0
    after = rows_by_id(out)
    assert after[victim]["reference_sha256"] == meta["mean_sha256"]
    assert after[victim]["row"]["rmse"] == before[victim]["row"]["rmse"]
    assert exr.stat().st_mtime_ns == mtime  # image not re-rendered


def test_row_from_other_metrics_code_is_remeasured_not_rerendered(tmp_path):
    """A row whose metrics_code differs from today's metrics sources is stale; its image is reused."""
    from harness.run.plan import metrics_fingerprint

    cfg = write_cfg(tmp_path)
    out = tmp_path / "run"
    assert run_cli(cfg, "--out", out) == 0
    before = rows_by_id(out)
    # the metrics sources' fingerprint and the optional metrics of the row's level
    assert {r["metrics_code"].split(":")[0] for r in before.values()} == {metrics_fingerprint()}
    victim = next(iter(before))
    r = dict(before[victim], metrics_code="0" * 64)  # as if measured by older metrics code
    store.write_json_atomic(out / "rows" / f"{victim}.json", r)
    exr = out / r["exr"]
    mtime = exr.stat().st_mtime_ns
    assert run_cli(cfg, "--out", out) == 0
    after = rows_by_id(out)
    assert after[victim]["metrics_code"] == before[victim]["metrics_code"]
    assert after[victim]["attempt"] != before[victim]["attempt"]  # measured again
    assert after[victim]["row"]["rmse"] == before[victim]["row"]["rmse"]  # same code, same number
    assert exr.stat().st_mtime_ns == mtime  # image not re-rendered
    assert all(after[k]["attempt"] == v["attempt"] for k, v in before.items() if k != victim)


def test_other_config_into_same_folder_is_refused(tiny_run, tmp_path, capsys):
    _, _, out = tiny_run
    other = write_cfg(tmp_path, TINY.replace("seeds: 2", "seeds: 3"))
    before = sorted(p.name for p in out.iterdir())
    assert main(["run", str(other), "--out", str(out), "--no-report"]) == 2
    assert "different config" in capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == before


def test_locked_run_folder_is_refused(tmp_path, capsys):
    cfg = write_cfg(tmp_path)
    out = tmp_path / "run"
    out.mkdir()
    with store.RunLock(out):
        rc = main(["run", str(cfg), "--out", str(out), "--no-report"])
    err = capsys.readouterr().err
    assert rc == 2 and "another samplerbench run is writing into this run folder" in err
    assert len(err.strip().splitlines()) == 1


def test_default_run_folder_is_deterministic(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    cfg = write_cfg(tmp_path, TINY.replace("spp: [1, 4]", "spp: [1]"))
    assert run_cli(cfg) == 0
    c = parse_config_text(cfg.read_text(), str(cfg))
    run_dir = tmp_path / "reports" / "tiny" / c.default_run_id()
    assert run_dir.is_dir() and len(list((run_dir / "rows").glob("*.json"))) == 4
    assert capsys.readouterr().out.strip().splitlines()[-1].startswith(f"run folder: {run_dir}")


def test_two_workers_give_identical_images(tiny_run, tmp_path):
    """Parallelism does not change results: workers=2 reproduces workers=1 bit for bit."""
    _, _, out1 = tiny_run
    cfg = write_cfg(tmp_path, workers=2)
    out2 = tmp_path / "run"
    assert run_cli(cfg, "--out", out2) == 0
    r1, r2 = rows_by_id(out1), rows_by_id(out2)
    assert r1.keys() == r2.keys()
    for k in r1:
        assert r1[k]["exr_sha256"] == r2[k]["exr_sha256"]
        assert r1[k]["row"]["mse"] == r2[k]["row"]["mse"]


def test_reference_agreement_statistics():
    """Two independent batch-means references of one image: rejection rate ~ alpha;
    a 30% bias: nearly every pixel rejected."""
    from harness.metrics import Reference
    from harness.metrics.agreement import reference_agreement

    rng = np.random.default_rng(7)
    mu = rng.uniform(0.2, 1.0, (48, 48, 3))
    sd, B = 0.05, 4  # per-batch noise; 4 batches as in the shipped configs' smallest
    ref = lambda scale=1.0: Reference.from_batches(  # noqa: E731
        [scale * (mu + rng.normal(0, sd, mu.shape)) for _ in range(B)], spp=16
    )
    a, b = ref(), ref()
    row = reference_agreement(a, b, "s", "embree", "mitsuba", alpha=0.01)
    n = mu.size
    # Welch's t is exact here up to the Satterthwaite approximation (equal variances:
    # df = 2(B-1) exactly); binomial(n, 0.01): 5 standard deviations of the fraction
    assert abs(row["reject_fraction"] - 0.01) < 5 * np.sqrt(0.01 * 0.99 / n)
    for c in "rgb":
        # relative noise of an image mean: sd / sqrt(B * n/3) / 0.6 ~ 6e-4; 5 sigma
        assert abs(row[f"mean_ratio_{c}"] - 1) < 3e-3
    assert row["sidak_global_p"] > 0.05  # H0 true: the global p-value is uniform
    assert (row["reference_spp_a"], row["batches_a"]) == (64, 4)
    # |t| < 4 in all three channels: P = (1 - 2 sf_t(4; 6 dof))^3 = 0.979 per pixel;
    # binomial over the 2304 pixels, 5 standard deviations
    import scipy.stats

    p4 = (1 - 2 * scipy.stats.t.sf(4, 2 * (B - 1))) ** 3
    assert abs(row["z4_share"] - p4) < 5 * np.sqrt(p4 * (1 - p4) / (48 * 48))
    biased = ref(scale=1.3)
    row2 = reference_agreement(a, biased, "s", "embree", "mitsuba")
    # smallest shift 0.3 * 0.2 = 0.06 against sd(diff) = 0.05 * sqrt(2/4) = 0.035: t ~ 1.7
    # at the darkest pixels, > 8 at the brightest; most pixel-channels reject at 1%.
    # (t with 6 dof has heavy tails, so the Sidak p of one extreme pixel stays ~1e-3)
    assert row2["reject_fraction"] > 0.5 and row2["sidak_global_p"] < 0.01
    assert abs(row2["mean_ratio_r"] - 1 / 1.3) < 3e-3
    assert row2["z4_share"] < 0.5


def test_only_builds_only_the_references_it_needs(tmp_path):
    text = TINY.replace("scenes: [soft-shadow]", "scenes: [soft-shadow, checker-plane]")
    cfg = write_cfg(tmp_path, text)
    out = tmp_path / "run"
    assert run_cli(cfg, "--out", out, "--only", "scene=checker-plane,spp=1") == 0
    assert sorted(p.name for p in (out / "references").iterdir()) == ["checker-plane"]
    assert len(rows_by_id(out)) == 4  # 2 samplers x 1 spp x 2 seeds


def test_dry_run_estimates_from_measured_rates(tiny_run, capsys):
    """After a run, --dry-run of more work estimates its time from the measured rate."""
    tmp, cfg, out = tiny_run
    timings = json.loads((tmp / "cache" / "timings.json").read_text())
    rate = next(v["seconds_per_sample"] for k, v in timings.items() if k.startswith("embree/"))
    assert rate > 0
    bigger = write_cfg(tmp, TINY.replace("spp: [1, 4]", "spp: [1, 4, 16]"), name="bigger.yaml")
    capsys.readouterr()
    assert main(["run", str(bigger), "--out", str(tmp / "bigger"), "--dry-run"]) == 0
    text = capsys.readouterr().out
    # the reference is cached; 2 seeds x 256 px x (random, nested: one render at 16 spp;
    # halton owen, not nested: 1 + 4 + 16 spp) path samples are new
    expect = rate * (16 * 16 * 2 * (16 + 1 + 4 + 16))
    line = next(l for l in text.splitlines() if l.startswith("estimated render time"))
    assert f"{expect:.3g} s of CPU" in line


def test_local_executor_runs_mitsuba_jobs_alone():
    """Dispatch policy: embree jobs fill the workers; a Mitsuba job starts only when all
    workers are idle and nothing else starts while it runs (see LocalExecutor)."""
    from concurrent.futures import Future

    from harness.run.executors import LocalExecutor

    started = []

    class FakePool:
        def submit(self, fn, job):
            f = Future()
            started.append((job.id, f))
            return f

    ex = LocalExecutor(2, 1, policy="alone")
    ex._pool = lambda i: FakePool()
    jobs = [
        _job(n, r)
        for n, r in [("m1", "mitsuba"), ("e1", "embree"), ("e2", "embree"), ("e3", "embree"), ("m2", "mitsuba")]
    ]
    proxies = {j.id: ex.submit(j) for j in jobs}
    assert started == []  # submit only queues
    ex.wait_any([])  # nothing finished yet; dispatches

    def finish(jid):
        next(f for i, f in started if i == jid).set_result({"id": jid})
        return {p for p in ex.wait_any(list(proxies.values()))}

    assert [i for i, _ in started] == ["e1", "e2"]
    assert finish("e1") == {proxies["e1"]} and [i for i, _ in started] == ["e1", "e2", "e3"]
    finish("e2")
    assert [i for i, _ in started] == ["e1", "e2", "e3"]  # m1 waits for e3
    finish("e3")
    assert [i for i, _ in started] == ["e1", "e2", "e3", "m1"]  # alone now
    finish("m1")
    assert [i for i, _ in started][-1] == "m2"
    assert ex.outcome(proxies["e1"]) == ({"id": "e1"}, None)


def test_overwrite_empties_another_configs_run_folder(tmp_path, capsys):
    cfg = write_cfg(tmp_path)
    out = tmp_path / "run"
    assert run_cli(cfg, "--out", out, "--only", "spp=1") == 0
    other = write_cfg(tmp_path, TINY.replace("seeds: 2", "seeds: 1"), name="other.yaml")
    assert run_cli(other, "--out", out) == 2  # refused without --overwrite
    assert run_cli(other, "--out", out, "--overwrite") == 0
    rows = rows_by_id(out)
    assert len(rows) == 4 and all(k.endswith("seed0") for k in rows)  # only the new config's jobs
    # a folder that is not a run folder is never emptied
    plain = tmp_path / "plain"
    plain.mkdir()
    (plain / "keep.txt").write_text("x")
    assert run_cli(other, "--out", plain, "--overwrite") == 2
    assert (plain / "keep.txt").read_text() == "x"


def test_local_executor_lane_policy_splits_mitsuba_metrics():
    """Default dispatch: Mitsuba renders one at a time on worker 0 (warm Dr.Jit kernels),
    other jobs beside them; a Mitsuba render's metrics run as a separate ordinary job
    and its future resolves only after both phases (see LocalExecutor)."""
    from concurrent.futures import Future

    from harness.run.executors import LocalExecutor

    started = []  # (worker, job id, phase, future)

    class FakePool:
        def __init__(self, i):
            self.i = i

        def submit(self, fn, job):
            f = Future()
            started.append((self.i, job.id, job.phase, f))
            return f

    ex = LocalExecutor(2, 1)
    ex._pool = FakePool
    jobs = [_job(n, r, "render") for n, r in [("e1", "embree"), ("m1", "mitsuba"), ("m2", "mitsuba"), ("e2", "embree")]]
    proxies = {j.id: ex.submit(j) for j in jobs}
    ex.wait_any([])

    def finish(jid, phase, res):
        next(f for _, i, ph, f in started if i == jid and ph == phase).set_result(res)
        return ex.wait_any(list(proxies.values()))

    assert [(w, i, ph) for w, i, ph, _ in started] == [(0, "m1", "render"), (1, "e1", None)]
    # render phase done: nothing resolves yet; worker 0 goes on with the next Mitsuba render
    assert finish("m1", "render", {"id": "m1", "rendered": True, "seconds": 0.5}) == set()
    assert started[-1][:3] == (0, "m2", "render")
    # m1's metrics go ahead of e2 on the next free worker
    finish("e1", None, {"id": "e1", "seconds": 1.0})
    assert started[-1][:3] == (1, "m1", "metrics")
    assert started[-1][3] is ex._busy[1][0]
    done = finish("m1", "metrics", {"id": "m1", "seconds": 0.25, "rendered": True})
    assert done == {proxies["m1"]}
    assert ex.outcome(proxies["m1"])[0]["seconds"] == 0.75  # both phases' seconds (exact in binary)


def test_local_executor_calls_go_to_the_next_idle_worker():
    """submit_call (fits, report figures after the jobs): one queue, a worker takes the
    next call when it finishes one; results and exceptions reach the caller's Future."""
    from concurrent.futures import Future

    from harness.run.executors import LocalExecutor

    started = []

    class FakePool:
        def __init__(self, i):
            self.i = i

        def submit(self, fn, *args):
            f = Future()
            started.append((self.i, args[0], f))
            return f

    pools = {}
    ex = LocalExecutor(2, 1)
    ex._pool = lambda i: pools.setdefault(i, FakePool(i))
    proxies = [ex.submit_call(len, n) for n in ("a", "b", "c", "d")]
    assert [(w, a) for w, a, _ in started] == [(0, "a"), (1, "b")]  # one call per worker
    started[1][2].set_result(1)  # worker 1 finishes first
    assert [(w, a) for w, a, _ in started][2:] == [(1, "c")]
    started[0][2].set_exception(ValueError("boom"))
    assert [(w, a) for w, a, _ in started][3:] == [(0, "d")]
    started[2][2].set_result(3)
    started[3][2].set_result(4)
    assert proxies[1].result() == 1 and proxies[2].result() == 3 and proxies[3].result() == 4
    with pytest.raises(ValueError, match="boom"):
        proxies[0].result()
    ex.submit(_job("j", "embree"))
    with pytest.raises(RuntimeError, match="while jobs are running"):
        ex.submit_call(len, "e")


def test_busy_machine_is_recorded_and_warned(tmp_path, monkeypatch, capsys):
    # machine.json records the cores other processes use as the run starts (system-wide CPU
    # use sampled before the workers start); a run that measured render times while others
    # used more than half the cores says so, since its render seconds (and the report's
    # equal-time speed-ups) include their work
    import os

    import psutil

    from harness.machine import busy_warning

    cores = os.cpu_count()
    cfg = write_cfg(tmp_path, TINY.replace("seeds: 2", "seeds: 1").replace("spp: [1, 4]", "spp: [1]"))
    monkeypatch.setattr(psutil, "cpu_percent", lambda interval=None: 80.0)
    assert main(["run", str(cfg), "--out", str(tmp_path / "busy"), "--no-report"]) == 0
    text = capsys.readouterr().out
    machine = json.loads((tmp_path / "busy" / "machine.json").read_text())
    assert machine["busy_cores"] == pytest.approx(0.8 * cores, abs=0.01)
    assert len(machine["load_average"]) == 3
    assert "warning: the machine was busy" in " ".join(text.split())
    # quiet: at or below half the cores, no warning (the threshold is the documented one)
    monkeypatch.setattr(psutil, "cpu_percent", lambda interval=None: 50.0)
    assert main(["run", str(cfg), "--out", str(tmp_path / "quiet"), "--no-report"]) == 0
    assert "machine was busy" not in capsys.readouterr().out
    assert busy_warning({"cores": 2, "busy_cores": 1.01}) is not None
    assert busy_warning({"cores": 2, "load_average": [9.0, 9.0, 9.0]}) is None  # a decaying average alone: no
