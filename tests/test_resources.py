"""Memory and disk estimates: refused before anything is written, and close to measured use."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from harness import resources
from harness.cli import main
from harness.config import parse_config_text
from harness.run.plan import plan

ROOT = Path(__file__).resolve().parent.parent

TINY = """experiment: tiny
resolution: {res}
cache: {cache}
scenes: [soft-shadow]
renderers: [embree]
samplers: [random]
spp: [1, 2]
seeds: 1
reference: {{spp: 8, batches: 2}}
"""


def _plan(tmp_path, res=16):
    cfg = parse_config_text(TINY.format(res=res, cache=tmp_path / "cache"), str(tmp_path / "c.yaml"))
    return cfg, plan(cfg, tmp_path / "run")


def test_resolution_2000000_is_refused_with_its_estimate(tmp_path, capsys):
    """4e12 pixels need petabytes; one line, exit 2, no run folder."""
    cfg = tmp_path / "c.yaml"
    cfg.write_text(TINY.format(res=2000000, cache=tmp_path / "cache"))
    out = tmp_path / "run"
    rc = main(["run", str(cfg), "--out", str(out), "--no-report"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1, err
    assert f"{cfg}:2: the run needs about" in err and "PiB of memory" in err and "available" in err
    assert not out.exists() and not (tmp_path / "cache").exists()


def test_estimate_scales_with_pixels_and_workers(tmp_path):
    _, p16 = _plan(tmp_path, 16)
    _, p64 = _plan(tmp_path, 64)
    e16, e64 = resources.estimate(p16, 2), resources.estimate(p64, 2)
    px16 = 16 * 16
    # one worker's job beyond the process: render + metrics per pixel (the module's model)
    job = lambda px: resources.EMBREE_RENDER_BYTES * px + resources.CHUNK_BYTES + resources.METRICS_BYTES * px
    assert e16.memory_parts["2 workers"] == 2 * (resources.PROCESS_BYTES + job(px16))
    assert e64.memory - e16.memory > 0
    # disk: 2 renders + 2 batches + mean/var, 12 B/pixel + per-file overhead; x2 for refs (copies)
    per = lambda px: px * resources.EXR_BYTES + resources.FILE_OVERHEAD_BYTES
    assert e16.disk_parts["renders"] == 2 * per(px16)
    assert e16.disk_parts["references"] == 2 * 4 * per(px16)
    assert resources.estimate(p16, 1).memory < e16.memory  # inline: one process


def test_check_memory_and_disk(tmp_path):
    _, p = _plan(tmp_path)
    est = resources.estimate(p, 2)
    resources.check(est, tmp_path / "run", tmp_path / "cache", memory=est.memory)  # exactly fits
    with pytest.raises(resources.ResourceError, match="of memory"):
        resources.check(est, tmp_path / "run", tmp_path / "cache", memory=est.memory - 1, where="c.yaml:2")
    free = {str(tmp_path / "run"): 1000, str(tmp_path / "cache"): 1000}
    with pytest.raises(resources.ResourceError, match="of disk, but 1000 bytes is free.*--force"):
        resources.check(est, tmp_path / "run", tmp_path / "cache", free=free)
    resources.check(est, tmp_path / "run", tmp_path / "cache", free=free, force=True)


def test_disk_refusal_and_force_on_the_command_line(tmp_path, capsys, monkeypatch):
    cfg = tmp_path / "c.yaml"
    cfg.write_text(TINY.format(res=8, cache=tmp_path / "cache"))
    out = tmp_path / "run"
    monkeypatch.setattr(resources, "free_disk", lambda path: 4096)
    rc = main(["run", str(cfg), "--out", str(out), "--no-report", "--quiet"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and "of disk, but 4096 bytes is free" in err and len(err.splitlines()) == 1, err
    assert not out.exists()
    # inline (one process): the refusal is what is tested, not the pool
    assert main(["run", str(cfg), "--out", str(out), "--no-report", "--quiet", "--force", "--workers", "1"]) == 0
    assert len(list((out / "rows").glob("*.json"))) == 2


MEASURE = """
import resource, sys
from harness.scenes import load_scene
from harness.renderers import get_renderer
from harness.metrics import Reference, compute_row
res = int(sys.argv[1])
r = get_renderer("embree", threads=1)
small = r.render(load_scene("cornell-box", resolution=(8, 8)), "random", {}, 2, 0)   # imports, JIT
compute_row(small, Reference(mean=small.pixels, var_of_mean=small.pixels * 0 + 1e-4, spp=64, batches=4), seed=0)
scene = load_scene("cornell-box", resolution=(res, res))
import gc, psutil
gc.collect()
# the current RSS, not the high-water mark: a first numba compile can peak above the job
base = psutil.Process().memory_info().rss
# Linux resets the high-water mark (VmHWM) on writing 5 to clear_refs, so the peak read
# below is the job's own and not a warm-up compile's (which a fresh CI machine can push
# past 1 GB); without it, fall back to the whole process's peak
try:
    with open("/proc/self/clear_refs", "w") as f:
        f.write("5")
    def peak():
        line = next(l for l in open("/proc/self/status") if l.startswith("VmHWM:"))
        return int(line.split()[1]) * 1024
except OSError:
    def peak():
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
img = r.render(scene, "random", {}, 4, 0)
compute_row(img, Reference(mean=img.pixels.copy(), var_of_mean=img.pixels * 0 + 1e-4, spp=64, batches=4), seed=0)
print(peak() - base, base)
"""


@pytest.mark.slow
def test_embree_job_model_bounds_measured_peak():
    """A 512^2 embree render + metrics row: measured peak RSS growth <= the model <= 3x it.

    The model's constants come from such measurements (module docstring); this keeps
    them honest when the tracer or the metrics change.
    """
    res = 512
    out = subprocess.run(
        [sys.executable, "-c", MEASURE, str(res)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
        env=dict(os.environ, PYTHONPATH=str(ROOT)),
    )
    grown, base = map(int, out.stdout.split()[-2:])
    assert grown > 0, "the job's peak did not exceed the warm-up's: use a larger image"
    px = res * res
    model = resources.render_bytes("embree", px, 4) + resources.METRICS_BYTES * px
    assert grown <= model <= 3 * grown, (grown, model)
    assert base <= resources.PROCESS_BYTES, base
