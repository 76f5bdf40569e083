"""The CLI's error contract: user mistakes print one line and exit 2, no traceback."""

import subprocess
import sys


def _run(*args):
    return subprocess.run([sys.executable, "-m", "harness.cli", *args], capture_output=True, text=True)


def test_path_that_is_a_folder_is_one_line_exit_2(tmp_path):
    # an OSError from a path the user named (here: a folder where a file is expected)
    r = _run("check", str(tmp_path), "--baseline", str(tmp_path))
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and str(tmp_path) in lines[0]
    assert "Traceback" not in r.stderr


def test_binary_baseline_is_one_line_exit_2(tmp_path):
    bad = tmp_path / "baseline.json"
    bad.write_bytes(bytes(range(256)))
    r = _run("check", str(tmp_path), "--baseline", str(bad))
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_unknown_benchmark_lists_the_allowed_ones():
    r = _run("bench", "nope")
    assert (
        r.returncode == 2
        and "allowed: harness, metrics, mitsuba, progressive, samplers, stratified, tracer" in r.stderr
    )


def test_bad_sampler_parameters_are_one_line_errors(tmp_path):
    """Parameter mistakes raised inside samplers (SamplerError, a ValueError) reach the
    user as one line on both renderers, not as a traceback."""
    out = str(tmp_path / "x.exr")
    for args in (
        ["--sampler", "halton_fixed", "--param", "randomization=owen"],
        ["--sampler", "zsobol", "--param", "width=0"],
        ["--sampler", "random", "--seed", "-1"],
    ):
        r = _run("render", "--scene", "cornell-box", "--resolution", "8", "--spp", "1", *args, "-o", out)
        assert r.returncode == 2, (args, r.stderr)
        assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
