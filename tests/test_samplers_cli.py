"""`samplerbench points`: output matches samplers + analysis; user errors exit 2."""

from __future__ import annotations

import numpy as np
import pytest

import samplers
from harness.cli import main
from samplers.analysis import l2_star_discrepancy, star_discrepancy


def test_points_prints_points_and_discrepancy(capsys, tmp_path):
    png = tmp_path / "p.png"
    rc = main(
        [
            "points",
            "halton",
            "--param",
            "randomization=owen",
            "--spp",
            "32",
            "--seed",
            "4",
            "--pixel",
            "7",
            "--dims",
            "2,3",
            "--png",
            str(png),
        ]
    )
    out = capsys.readouterr().out
    assert rc == 0
    rows = [line.split("\t") for line in out.splitlines() if line[:1].isdigit()]
    got = np.array([[float(v) for v in r[1:]] for r in rows])
    s = samplers.create("halton", seed=4, spp=32, randomization="owen")
    want = s.sample_2d(np.full(32, 7, np.uint32), np.arange(32, dtype=np.uint32), 2)
    np.testing.assert_allclose(got, want, atol=5e-8)  # printed with 7 decimals
    l2 = float(next(line for line in out.splitlines() if line.startswith("l2_star")).split("\t")[1])
    assert l2 == pytest.approx(l2_star_discrepancy(want), rel=1e-5)
    ds = float(next(line for line in out.splitlines() if line.startswith("star_disc")).split("\t")[1])
    assert ds == pytest.approx(star_discrepancy(want), rel=1e-5)
    assert png.stat().st_size > 1000


@pytest.mark.parametrize(
    "argv,msg",
    [
        (["points", "nope"], "unknown sampler 'nope'"),
        (["points", "halton", "--param", "randomization=x"], "allowed: none, rotation, permute, owen"),
        (["points", "random", "--dims", "a,b"], "--dims"),
        (["points", "random", "--spp", "0"], "--spp"),
        (["points", "random", "--seed", "-1"], "seed must be a non-negative integer"),
    ],
)
def test_points_user_errors_exit_2(capsys, argv, msg):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert msg in err and len(err.strip().splitlines()) == 1
