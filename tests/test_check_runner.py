"""`samplerbench check` end to end on real runs: it passes on unchanged code and fails on a
deliberately broken sampler (stratified with its jitter removed)."""

from __future__ import annotations

import math
import os
import re

import numpy as np
import pytest

import samplers
from harness import cli
from harness.report import build_report
from samplers.base import _REGISTRY
from samplers.stratified import StratifiedSampler

CONFIG = """\
experiment: check-e2e
resolution: 32
scenes: [checker-plane]
renderers: [embree]
samplers:
  - {{name: {name}, label: stratified}}
spp: {{min: 4, max: 64, factor: 4}}
seeds: 8
reference: {{spp: 1024, batches: 8}}
executor: {{kind: local, workers: 1}}
cache: {cache}
report: false
"""


class StratifiedNoJitter(StratifiedSampler):
    """Stratified with every point moved to its stratum's centre: the jitter removed.

    For square spp (4, 16, 64) each dimension pair is an sqrt(spp) x sqrt(spp) grid, so
    the centre of a point's 1D stratum is ``(floor(u k) + 1/2) / k`` with ``k = sqrt(spp)``.
    The estimate of each pixel becomes a fixed midpoint rule (per-pixel permutations
    still shuffle which pairs meet), biased on edges and with spatially structured error.
    """

    def _centre(self, u):
        k = math.isqrt(self.spp)
        return ((np.floor(np.asarray(u, dtype=np.float64) * k) + 0.5) / k).astype(np.float32)

    def _sample(self, xp, pixel, index, dim):
        return self._centre(super()._sample(xp, pixel, index, dim))

    # the renderers draw through sample_dims, which the stratified sampler serves itself
    def _sample_dims(self, xp, pixel, index, dims):
        return [self._centre(u) for u in super()._sample_dims(xp, pixel, index, dims)]


@pytest.fixture(autouse=True)
def _restore_thread_env(monkeypatch):
    # an inline run sets thread-count variables in this process; give them back afterwards
    from harness.run.jobs import THREAD_ENV

    for k in (*THREAD_ENV, "SAMPLERBENCH_THREADS"):
        if k in os.environ:
            monkeypatch.setenv(k, os.environ[k])
        else:  # recorded as absent, so undo removes what the run sets
            monkeypatch.setenv(k, "1")
            monkeypatch.delenv(k)


@pytest.fixture
def broken_sampler():
    samplers.register("stratified_nojitter")(StratifiedNoJitter)
    yield "stratified_nojitter"
    _REGISTRY.pop("stratified_nojitter", None)


def _run(tmp_path, name, out):
    cfg = tmp_path / f"{out}.yaml"
    cfg.write_text(CONFIG.format(name=name, cache=tmp_path / "cache"))
    # one inline worker: the jobs run in this process, where the test registered its sampler
    assert cli.main(["run", str(cfg), "--out", str(tmp_path / out), "--quiet", "--workers", "1"]) == 0
    return tmp_path / out


@pytest.mark.slow
def test_check_passes_unchanged_and_fails_broken_sampler(tmp_path, capsys, broken_sampler):
    good = _run(tmp_path, "stratified", "good")
    # the report of a real run: every figure it links exists inside the run folder
    index = build_report(good)
    srcs = re.findall(r'src="([^"]+)"', index.read_text())
    assert srcs and all((good / s).is_file() for s in srcs)
    base = tmp_path / "baseline.json"
    assert cli.main(["baseline", str(good), "-o", str(base)]) == 0

    # unchanged code, fresh run folder (cached reference, renders redone): bit-identical
    # renders, so identical slopes; the check must pass
    again = _run(tmp_path, "stratified", "again")
    capsys.readouterr()
    assert cli.main(["check", str(again), "--baseline", str(base)]) == 0
    assert "OK: no regression" in capsys.readouterr().out

    bad = _run(tmp_path, broken_sampler, "bad")
    capsys.readouterr()
    assert cli.main(["check", str(bad), "--baseline", str(base)]) == 1
    out = capsys.readouterr().out
    assert "FAILED" in out
    # only failing or changed items are listed: the broken sampler's levels (log MSE per
    # spp, Welch over the 8 + 8 seeds, Holm over all tests) and/or its flags
    lines = [ln for ln in out.splitlines() if "checker-plane/embree/stratified/" in ln]
    assert lines, out
    # centred strata: a biased midpoint rule with structured error -> a worse level or a new flag
    assert any(ln[0] in "+!" for ln in lines), out
