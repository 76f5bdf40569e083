"""``samplerbench run --dry-run --calibrate``: a time estimate for a cache that has no rates."""

from __future__ import annotations

import re

from harness.cli import main

CFG = """experiment: dry
resolution: 8
cache: {cache}
scenes: [soft-shadow]
renderers: [embree]
samplers: [random, stratified]
spp: [1, 4]
seeds: 2
reference: {{spp: 8, batches: 2}}
executor: {{kind: local, workers: 1}}
"""


def test_calibrated_dry_run_prints_a_time_and_writes_nothing(tmp_path, capsys):
    cfg = tmp_path / "dry.yaml"
    cfg.write_text(CFG.format(cache=tmp_path / "cache"))
    out = tmp_path / "run"
    assert main(["run", str(cfg), "--dry-run", "--out", str(out)]) == 0
    assert "estimated render time: unknown" in capsys.readouterr().out
    assert main(["run", str(cfg), "--dry-run", "--calibrate", "--out", str(out)]) == 0
    text = " ".join(capsys.readouterr().out.split())
    m = re.search(r"estimated render time: ([0-9.e+-]+) s of CPU, ~([0-9.e+-]+) s wall \(.*calibration", text)
    assert m and float(m.group(1)) > 0 and float(m.group(2)) > 0, text
    assert not out.exists() and not (tmp_path / "cache").exists()
