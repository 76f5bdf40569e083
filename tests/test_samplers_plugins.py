"""Third-party samplers: entry points, references, the points sampler, check-sampler.

A throwaway distribution (``*.dist-info`` with an ``entry_points.txt``) is written to a
temporary folder and put on ``sys.path`` -- how ``pip install`` exposes a plugin to
``importlib.metadata`` -- so the loader is exercised without installing anything.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import samplers
from samplers import SamplerError, contract, plugins
from samplers.contract import grid

ROOT = Path(__file__).resolve().parent.parent

PLUGIN_SRC = '''
import samplers


class MySampler(samplers.Sampler):
    """Independent uniforms from a salted hash (a stand-in for someone's sampler)."""

    nested = True
    randomized = True
    param_names = ("salt",)
    mse_rates = {"smooth": samplers.Rate(-1.0, -1.0, "Monte Carlo")}

    def __init__(self, seed=0, spp=None, salt=7, **params):
        super().__init__(seed=seed, spp=spp, **params)
        if salt == 13:
            raise RuntimeError("salt 13 is unlucky")
        self.salt = salt
        self.params = {"salt": salt}

    def _sample(self, xp, pixel, index, dim):
        return xp.to_float(samplers.hash4(xp.opaque(self.seed ^ self.salt), pixel, index, xp.asuint(dim)))
'''

BROKEN_SRC = '''
# the broken samplers of the contract's power study (samplers.contract_rates), and the
# kinds only these tests need
import numpy as np
import samplers
from samplers.contract_rates import Impure, OutOfRange  # noqa: F401  (the references name them)
from samplers.contract_rates import _Uniform as _Base


class NumpyOnlyBits(_Base):
    """Other low bits on Dr.Jit than on numpy."""

    def _sample(self, xp, pixel, index, dim):
        flip = 0 if xp.name == "numpy" else 1 << 9
        return xp.to_float(self._bits(xp, pixel, index, dim) ^ flip)


class Untraceable(_Base):
    """Converts its input to numpy: fine in the tracer, impossible inside Dr.Jit kernels."""

    def _sample(self, xp, pixel, index, dim):
        h = np.asarray(self._bits(xp, pixel, index, dim), dtype=np.uint32)
        return (h >> 8).astype(np.float32) * np.float32(2.0 ** -24)


class OverClaims(_Base):
    """Independent uniforms that claim jittered sampling's smooth rate N^-2."""

    mse_rates = {"smooth": samplers.Rate(-2.0, -2.0, "a wrong claim")}

    def _sample(self, xp, pixel, index, dim):
        return xp.to_float(self._bits(xp, pixel, index, dim))


class NotASampler:
    pass
'''


def _write_dist(root: Path, name="mysampler-pkg", version="1.2.3", module="mysampler_pkg", src=PLUGIN_SRC):
    pkg = root / module
    pkg.mkdir(parents=True, exist_ok=True)
    (pkg / "__init__.py").write_text(src)
    info = root / f"{name.replace('-', '_')}-{version}.dist-info"
    info.mkdir(exist_ok=True)
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: {version}\n")
    (info / "top_level.txt").write_text(module + "\n")
    (info / "entry_points.txt").write_text(f"[samplerbench.samplers]\nmy-sampler = {module}:MySampler\n")
    return pkg


@pytest.fixture
def plugin_path(tmp_path, monkeypatch):
    site = tmp_path / "site"
    _write_dist(site)
    (site / "broken_samplers.py").write_text(BROKEN_SRC)
    monkeypatch.syspath_prepend(str(site))
    yield site
    for m in [m for m in sys.modules if m.startswith(("mysampler_pkg", "broken_samplers"))]:
        del sys.modules[m]


def _cli(*args, env_path=None, cwd=ROOT):
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT)] + ([str(env_path)] if env_path else []))
    return subprocess.run(
        [sys.executable, "-m", "harness.cli", *args], capture_output=True, text=True, env=env, cwd=cwd, timeout=600
    )


# --------------------------------------------------------------------------- loading
def test_entry_point_plugin_is_a_sampler_name(plugin_path):
    assert "my-sampler" in samplers.names() and "my-sampler" not in samplers.builtin_names()
    s = samplers.create("my-sampler", seed=2, spp=4, salt=3)
    assert s.name == "my-sampler" and s.describe()["salt"] == 3
    px, ix = grid(3, 4)
    # the plugin's documented definition: hash4(seed ^ salt, pixel, index, dim), top 24 bits
    want = samplers.create("random", seed=2 ^ 3).sample(px, ix, 5)
    np.testing.assert_array_equal(s.sample(px, ix, 5), want)
    prov = samplers.provenance("my-sampler")
    assert (prov["package"], prov["version"], prov["module"]) == ("mysampler-pkg", "1.2.3", "mysampler_pkg")
    assert len(prov["source_sha256"]) == 64
    assert samplers.provenance("halton") == {}  # built-ins: the harness fingerprints samplers/


def test_changed_plugin_source_changes_its_provenance(plugin_path):
    before = samplers.provenance("my-sampler")["source_sha256"]
    init = plugin_path / "mysampler_pkg" / "__init__.py"
    init.write_text(init.read_text() + "\n# a changed plugin\n")
    os.utime(init, ns=(1, 1))  # a new stamp even within the mtime granularity
    assert samplers.provenance("my-sampler")["source_sha256"] != before


def test_reference_loading_and_its_errors(plugin_path):
    s = samplers.create("broken_samplers:OutOfRange", seed=1, spp=4)
    assert s.name == "broken_samplers:OutOfRange"
    cases = [
        ("nomodule_xyz:Thing", "cannot import module 'nomodule_xyz'"),
        ("broken_samplers:Missing", "has no attribute 'Missing'"),
        ("broken_samplers:NotASampler", "not a samplers.Sampler subclass"),
        ("broken_samplers:_Base", "does not implement _sample"),
    ]
    for ref, msg in cases:
        with pytest.raises(SamplerError, match=msg) as e:
            samplers.create(ref, spp=4)
        assert e.value.key == "name" and "\n" not in str(e.value)
    with pytest.raises(SamplerError, match="raised RuntimeError while being constructed: salt 13 is unlucky"):
        samplers.create("my-sampler", salt=13)


# --------------------------------------------------------------------------- contract
def _check_sampler(capsys, *args):
    """``samplerbench check-sampler ARGS`` in this process: (exit code, {check: (result, reason)}, stderr)."""
    from harness.cli import main

    rc = main(["check-sampler", *args])
    out = capsys.readouterr()
    rows = {}
    lines = [ln for ln in out.out.splitlines() if ln and not ln.startswith("#")]
    assert lines and lines[0].split() == ["check", "result", "reason"], out.out
    for line in lines[1:]:
        check, result, *reason = line.split(None, 2)
        rows[check] = (result, reason[0] if reason else "")
    return rc, rows, out.err


@pytest.mark.drjit
def test_check_sampler_catches_broken_samplers(plugin_path, capsys):
    # the failure kinds of the contract, through the command: exit 1, a table row per
    # check, each broken sampler failed by the check meant for it, with the reason
    def failed(ref):
        rc, rows, _ = _check_sampler(capsys, ref, "--spp", "64")
        bad = {c: why for c, (res, why) in rows.items() if res == "FAIL"}
        assert rc == (1 if bad else 0) and set(rows) == {c[5:] for c in contract.contract_checks()}, rows
        return bad

    bad = failed("broken_samplers:OutOfRange")
    assert "range_and_dtype" in bad and "outside [0, 1)" in bad["range_and_dtype"]
    bad = failed("broken_samplers:Impure")
    assert "values change when the batch is" in bad["batch_split_and_order"]
    bad = failed("broken_samplers:OverClaims")  # MC's -1 measured, -2 declared
    assert set(bad) == {"declared_rate_on_known_integrands"}, bad
    assert "declared -2" in bad["declared_rate_on_known_integrands"]
    if contract.drjit_llvm() is None:
        pytest.skip("drjit.llvm cannot load: the numpy = Dr.Jit check cannot run")
    bad = failed("broken_samplers:NumpyOnlyBits")
    assert set(bad) == {"numpy_equals_drjit", "drjit_symbolic_loop"}, bad
    assert "differ from numpy" in bad["numpy_equals_drjit"]
    bad = failed("broken_samplers:Untraceable")
    assert "returns ndarray for Dr.Jit input" in bad["numpy_equals_drjit"]
    assert "does not trace in a Dr.Jit loop" in bad["drjit_symbolic_loop"]


@pytest.mark.parametrize("args", [["fixed"], ["halton", "--params", "randomization=none"]])
def test_check_sampler_passes_one_point_set_samplers(capsys, args):
    # samplers that repeat one point set in every pixel are checked on one pixel (as their
    # pytest classes are): 64 copies of a set would inflate the chi-square 64-fold
    rc, rows, _ = _check_sampler(capsys, *args)
    assert rc == 0 and not [c for c, (res, _) in rows.items() if res == "FAIL"], rows


def test_distinct_pixels_drops_repeated_sets():
    x = np.arange(24, dtype=np.float32).reshape(12, 2)  # 4 pixels x 3 samples x 2 dims
    x[6:9] = x[0:3]  # pixel 2 repeats pixel 0
    got = contract.distinct_pixels(x, 3)
    np.testing.assert_array_equal(got, np.concatenate([x[:6], x[9:]]))
    np.testing.assert_array_equal(contract.distinct_pixels(x[:6], 3), x[:6])  # nothing repeated


def test_contract_rates_script_runs():
    # python -m samplers.contract_rates (the false-fail / power table of docs/SAMPLERS.md)
    # at one seed: each fixture is caught by the check meant for it when broken enough,
    # and a correct sampler passes
    from samplers import contract_rates as cr

    broken = [
        ("bias", cr._ref(cr.MarginalBias), {"p": 0.2}, "test_uniform_histogram", cr.STATISTICAL),
        ("corr", cr._ref(cr.Correlated), {"rho": 0.2}, "test_no_correlation_between_dimensions", cr.STATISTICAL),
        ("claim", cr._ref(cr.OverClaimsMC), {"delta": 1.0}, "test_declared_rate_on_known_integrands", cr.STATISTICAL),
    ]
    res = cr.measure(1, builtins=[("random", {})], broken=broken, log=lambda *a: None)
    assert [(r["sampler"], r["runs"], r["failed"]) for r in res["correct"]] == [
        ("random", 1, 0),
        ("points (Sobol' file, toroidal)", 1, 0),
    ]
    assert all(r["caught_by_meant"] == 1 for r in res["broken"]), res["broken"]
    assert "| random | 1 | 0 |" in cr.markdown(res)
    # weakly broken versions pass: the checks are not stricter than their bounds say
    ok = contract.run_contract(cr._ref(cr.Correlated), {"rho": 0.0}, checks=list(cr.STATISTICAL), seed=1000)
    assert all(r.status != "FAIL" for r in ok), ok


def test_check_sampler_command_errors(plugin_path, capsys):
    from harness.cli import main

    for args, msg in (
        (["nomod_zz:X"], "cannot import module 'nomod_zz'"),
        (["broken_samplers:Missing"], "has no attribute 'Missing'"),
        (["broken_samplers:NotASampler"], "not a samplers.Sampler subclass"),
        (["my-sampler", "--params", "salt=13"], "salt 13 is unlucky"),
        (["random", "--seed", "-2"], "--seed -2"),
    ):
        assert main(["check-sampler", *args]) == 2
        err = capsys.readouterr().err
        assert msg in err and "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    # the console script in a fresh process: a plugin's entry point and its traceback on --debug
    r = _cli("check-sampler", "my-sampler", "--params", "salt=13", env_path=plugin_path)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "salt 13 is unlucky" in r.stderr, r.stderr
    r = _cli("--debug", "check-sampler", "my-sampler", "--params", "salt=13", env_path=plugin_path)
    assert "Traceback" in r.stderr and "RuntimeError: salt 13 is unlucky" in r.stderr


def test_contract_passes_the_plugin_and_the_example(plugin_path):
    for name, params in (("my-sampler", {"salt": 5}), ("examples.cp_lattice:CPLattice", {})):
        res = contract.run_contract(name, params)
        assert not [r for r in res if r.status == "FAIL"], [r for r in res if r.status == "FAIL"]
        assert sum(r.status == "pass" for r in res) >= 11
    # docs/SAMPLERS.md: with a = 5 (= 1 mod 4) dims 0 and 1 coincide at spp 4 and 16, and
    # the rate check says so
    bad = contract.run_contract(
        "examples.cp_lattice:CPLattice", {"a": 5}, checks=["test_declared_rate_on_known_integrands"]
    )
    assert bad[0].status == "FAIL" and "declared -2 .. -2" in bad[0].reason, bad


def _without_docstrings(src: str) -> str:
    import ast

    tree = ast.parse(src)
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if (
            isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef))
            and body
            and isinstance(body[0], ast.Expr)
            and isinstance(body[0].value, ast.Constant)
            and isinstance(body[0].value.value, str)
        ):
            node.body = body[1:]
    return ast.dump(tree)


def test_tutorial_code_is_the_tested_example():
    # docs/SAMPLERS.md shows examples/cp_lattice.py (docstrings aside), which the tests
    # below run: the tutorial cannot drift from code that works; and it is ~30 lines
    import re

    doc = (ROOT / "docs" / "SAMPLERS.md").read_text()
    block = re.search(r"## 1\. The class\n\n```python\n(.*?)```", doc, re.S).group(1)
    assert _without_docstrings(block) == _without_docstrings((ROOT / "examples" / "cp_lattice.py").read_text())
    assert len([ln for ln in block.splitlines() if ln.strip()]) <= 30


class TestCPLatticeExample(contract.SamplerContract):
    """The tutorial's example (examples/cp_lattice.py) under the built-ins' pytest contract."""

    name = "examples.cp_lattice:CPLattice"

    def skip(self, reason):
        pytest.skip(reason)

    def test_rank1_structure(self):
        # after removing the pixel's rotation, n * x_d is i * a^d mod n (Korobov lattice)
        s = self.make(spp=64)
        px, ix = grid(2, 64)
        for d in (0, 1, 3):
            v = s.sample(px, ix, d).astype(np.float64).reshape(2, 64)
            k = np.rint(((v[1] - v[1, 0]) % 1.0) * 64).astype(int) % 64
            np.testing.assert_array_equal(k, (np.arange(64) * int(s.z[d])) % 64)

    def test_beats_random_on_a_smooth_integrand(self):
        # declared smooth rate N^-2 vs MC's N^-1: at 64 spp over 2000 pixel replicates the MSE
        # of e^(x+y) must be far below random's (ratio ~1/64 in theory; 1/8 leaves room)
        px, ix = grid(2000, 64)
        mse = {}
        for name in ("random", self.name):
            uv = samplers.create(name, seed=4, spp=64).sample_2d(px, ix, 0).astype(np.float64)
            est = np.exp(uv.sum(1)).reshape(2000, 64).mean(1)
            mse[name] = np.mean((est - (np.e - 1) ** 2) ** 2)
        assert mse[self.name] * 8 < mse["random"], mse


# --------------------------------------------------------------------------- points
def _point_sets(rng, shape):
    return rng.random(shape)


def _write_utk(path, sets):
    """UTK's plain-text layout: one point per line, '#' lines between point sets."""
    with open(path, "w") as f:
        for k, pts in enumerate(sets):
            f.write("#\n" if k else "")
            f.writelines(" ".join(repr(float(v)) for v in row) + "\n" for row in pts)


@pytest.mark.parametrize("shape", [(2, 3, 16, 4), (16, 4)], ids=["tiles", "shared"])
def test_points_formats_agree(tmp_path, rng, shape):
    # the same table as .npy, .npz (named array among others) and UTK text gives the same
    # values; (tile_h, tile_w, spp, dims) maps pixel (x, y) to cell (y mod th, x mod tw),
    # (spp, dims) is one set in every pixel
    a = _point_sets(rng, shape)
    tiles = a if a.ndim == 4 else a[None, None]
    np.save(tmp_path / "p.npy", a)
    np.savez(tmp_path / "p.npz", points=a, other=np.zeros(3))
    _write_utk(tmp_path / "p.dat", tiles.reshape(-1, *shape[-2:]))
    px, ix = grid(48, 16)
    vals = {}
    for f, extra in (("p.npy", {}), ("p.npz", {}), ("p.dat", {"tile_width": tiles.shape[1]})):
        s = samplers.create("points", seed=1, spp=16, file=str(tmp_path / f), width=8, shift="none", **extra)
        assert samplers.provenance("points", {"file": str(tmp_path / f), **extra})["points_shape"] == list(tiles.shape)
        vals[f] = s.sample_dims(px, ix, [0, 1, 3, 4])
    np.testing.assert_array_equal(vals["p.npy"], vals["p.npz"])
    np.testing.assert_array_equal(vals["p.npy"], vals["p.dat"])
    # shift none returns the file's value truncated to 24 bits; dim 4 is past the file's
    # 4 dims: padding
    th, tw = tiles.shape[:2]
    for x, y, i in ((7, 5, 9), (0, 0, 0), (4, 1, 15)):
        got = vals["p.npy"][(y * 8 + x) * 16 + i]
        np.testing.assert_array_equal(got[:3], np.floor(tiles[y % th, x % tw, i, [0, 1, 3]] * 2**24) / 2**24)
        assert 0 <= got[3] < 1 and got[3] not in got[:3]


def test_points_shifts(tmp_path, rng):
    a = _point_sets(rng, (16, 2))
    np.save(tmp_path / "p.npy", a)
    px, ix = grid(4, 16)
    mk = lambda seed, shift: (
        samplers.create("points", seed=seed, spp=16, file=str(tmp_path / "p.npy"), shift=shift)
        .sample_2d(px, ix, 0)
        .reshape(4, 16, 2)
    )
    none, tor = mk(1, "none"), mk(1, "toroidal")
    assert (none == none[0]).all()  # one shared set, no randomization
    # toroidal: each pixel's set is the file's set rotated mod 1 by one vector per pixel
    for p in range(4):
        diff = (tor[p].astype(np.float64) - none[p]) % 1.0
        assert np.ptp(diff, axis=0).max() < 2e-7 or np.ptp((diff + 0.5) % 1.0, axis=0).max() < 2e-7
    assert not np.array_equal(tor[0], tor[1]) and not np.array_equal(tor, mk(2, "toroidal"))
    assert samplers.facts("points", {"shift": "none"}).randomized is False
    # tile offsets move with the seed over a tiled file, values stay the file's
    b = _point_sets(rng, (4, 4, 8, 2))
    np.save(tmp_path / "t.npy", b)
    t = [
        samplers.create("points", seed=sd, spp=8, file=str(tmp_path / "t.npy"), width=4, shift="tile").sample(
            np.zeros(8, np.uint32), np.arange(8, dtype=np.uint32), 0
        )
        for sd in range(6)
    ]
    assert len({v.tobytes() for v in t}) > 1
    cells = {np.floor(b[i, j, :, 0] * 2**24).tobytes() for i in range(4) for j in range(4)}
    assert all((np.floor(v.astype(np.float64) * 2**24)).tobytes() in cells for v in t)


@pytest.mark.parametrize(
    "content,msg",
    [
        (np.full((4, 2), np.nan), "non-finite value nan at index (0, 0)"),
        (np.array([[0.1, 1.0], [0.2, 0.3]]), "value 1.0 at index (0, 1) is outside [0, 1)"),
        (np.array([[-0.5, 0.1]]), "outside [0, 1)"),
        (np.zeros((2, 2, 2)), "shape (2, 2, 2) has rank 3"),
        (np.zeros((0, 2)), "holds no points"),
    ],
)
def test_points_bad_files(tmp_path, content, msg):
    np.save(tmp_path / "bad.npy", content)
    with pytest.raises(SamplerError, match=msg.replace("(", r"\(").replace(")", r"\)").replace("[", r"\[")) as e:
        samplers.create("points", spp=1, file=str(tmp_path / "bad.npy"))
    assert e.value.key == "file" and "\n" not in str(e.value) and "bad.npy" in str(e.value)


def test_points_bad_params(tmp_path, rng):
    np.save(tmp_path / "p.npy", _point_sets(rng, (8, 2)))
    (tmp_path / "p.dat").write_text("0.1 0.2\n0.3\n")
    (tmp_path / "p.csv").write_text("0.1,0.2\n")
    f = str(tmp_path / "p.npy")
    cases = [
        (dict(file=f, spp=16), "spp", "exceeds the file's 8 points"),
        (dict(file=f, spp=4, shift="jitter"), "shift", "unknown shift 'jitter'"),
        (dict(spp=4), "file", "needs a point file"),
        (dict(file=str(tmp_path / "nope.npy"), spp=4), "file", "no such file"),
        (dict(file=str(tmp_path / "p.csv"), spp=4), "file", "unknown point-file format"),
        (dict(file=str(tmp_path / "p.dat"), spp=1), "file", "differ in size or dimension"),
    ]
    for kw, key, msg in cases:
        with pytest.raises(SamplerError, match=msg) as e:
            samplers.create("points", **kw)
        assert e.value.key == key


# --------------------------------------------------------------------------- configs and runs
def _config(tmp_path, samplers_yaml, renderers="[embree]"):
    cfg = tmp_path / "exp.yaml"
    cfg.write_text(
        "\n".join(
            [
                "experiment: plug",
                "resolution: 8",
                f"cache: {tmp_path / 'cache'}",
                "scenes: [cornell-box]",
                f"renderers: {renderers}",
                "samplers:",
                textwrap.indent(samplers_yaml.strip("\n"), "  "),
                "spp: [2, 4]",
                "seeds: 1",
                "reference: {spp: 64, batches: 2}",
                "report: false",
                "",
            ]
        )
    )
    return cfg


def _bad_points(tmp_path, what):
    f = tmp_path / f"{what}.npy"
    np.save(
        f,
        {
            "rank3": np.full((2, 4, 2), 0.5),
            "range": np.full((4, 2), 1.5),
            "nan": np.full((4, 2), np.nan),
            "few": np.full((3, 2), 0.5),
        }[what],
    )
    return f"- {{name: points, params: {{file: {f}}}}}"


BAD_RUN_INPUTS = [  # (sampler YAML or a builder, what the one line must say); located at samplers[0]
    ('- {name: "nomod_q:Thing"}', "cannot import module 'nomod_q' (ModuleNotFoundError"),
    ('- {name: "broken_samplers:Missing"}', "module 'broken_samplers' has no attribute 'Missing'"),
    ('- {name: "broken_samplers:NotASampler"}', "not a samplers.Sampler subclass"),
    ("- {name: my-sampler, params: {salt: 13}}", "raised RuntimeError while being constructed: salt 13 is unlucky"),
    (lambda t: _bad_points(t, "rank3"), "array shape (2, 4, 2) has rank 3"),
    (lambda t: _bad_points(t, "range"), "value 1.5 at index (0, 0) is outside [0, 1)"),
    (lambda t: _bad_points(t, "nan"), "non-finite value nan at index (0, 0)"),
    # the config's levels are what is wrong: located at its spp: line
    (lambda t: _bad_points(t, "few"), ":8: spp: at spp 4: sampler 'points': spp 4 exceeds the file's 3 points per set"),
]


@pytest.mark.parametrize(
    "sampler,msg",
    BAD_RUN_INPUTS,
    ids=[
        "no-module",
        "no-attribute",
        "not-a-sampler",
        "constructor-raises",
        "points-rank",
        "points-range",
        "points-nan",
        "points-spp",
    ],
)
def test_run_bad_sampler_inputs_are_one_line_errors(plugin_path, tmp_path, capsys, sampler, msg):
    # through the CLI's main (what the console script calls): exit 2, one line naming the
    # config file and samplers[0], no traceback, and no run folder written
    from harness.cli import main

    cfg = _config(tmp_path, sampler(tmp_path) if callable(sampler) else sampler)
    out = tmp_path / "run"
    assert main(["run", str(cfg), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    assert msg in err and str(cfg) in err and ("samplers[0]" in err or ":8: spp:" in msg), err
    assert not out.exists()


def test_run_debug_shows_the_plugins_exception(plugin_path, tmp_path):
    # --debug re-raises the user error with the plugin's own exception chained (its
    # traceback is what the console script prints)
    from harness import UserError
    from harness.cli import main

    cfg = _config(tmp_path, "- {name: my-sampler, params: {salt: 13}}")
    with pytest.raises(UserError) as e:
        main(["--debug", "run", str(cfg), "--out", str(tmp_path / "run")])
    cause = e.value.__cause__.__cause__ if isinstance(e.value.__cause__, SamplerError) else e.value.__cause__
    assert isinstance(cause, RuntimeError) and str(cause) == "salt 13 is unlucky"


@pytest.mark.drjit
@pytest.mark.skipif(contract.drjit_llvm() is None, reason="drjit.llvm cannot load")
def test_untraceable_sampler_refused_for_mitsuba_but_runs_on_embree(plugin_path, tmp_path, capsys):
    # refused when the config loads (one line naming the way out, exit 2, nothing written);
    # restricted to embree it is accepted (and renders there: the mixed run below)
    from harness.cli import main
    from harness.config import load_config

    both = "[embree, {name: mitsuba, variant: llvm_ad_rgb}]"
    cfg = _config(tmp_path, '- {name: "broken_samplers:Untraceable"}', both)
    assert main(["run", str(cfg), "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "samplers[0]" in err, err
    assert "cannot run on Mitsuba: it returns ndarray for Dr.Jit input" in err
    assert "it runs on embree" in err and not (tmp_path / "run").exists()
    cfg = load_config(_config(tmp_path, '- {name: "broken_samplers:Untraceable", renderers: [embree]}', both))
    assert cfg.samplers[0].renderers == ["embree"]


def _console_script(*args, env_path, cwd):
    """``samplerbench ARGS`` through the installed console script (``python -m harness.cli``
    where none is installed), with ``env_path`` on PYTHONPATH as a pip-installed plugin is."""
    exe = shutil.which("samplerbench", path=str(Path(sys.executable).parent))
    cmd = [exe] if exe else [sys.executable, "-m", "harness.cli"]
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), str(env_path)])
    return subprocess.run(cmd + list(args), capture_output=True, text=True, env=env, cwd=cwd, timeout=900)


@pytest.mark.slow
@pytest.mark.mitsuba
def test_run_mixing_builtin_and_third_party_on_both_renderers(plugin_path, tmp_path):
    # end to end through `samplerbench run` in a fresh process: a built-in, an entry-point
    # plugin with params, a 'module:Class' reference with params and a tiled points file,
    # on the embree tracer and Mitsuba (bridge), plus a sampler Dr.Jit cannot trace on
    # embree only; then a changed plugin re-renders its rows and only its rows
    import importlib.util

    if importlib.util.find_spec("mitsuba") is None:
        pytest.skip("mitsuba is not installed")
    import pandas as pd

    np.savez(tmp_path / "pts.npz", points=np.random.default_rng(3).random((4, 4, 4, 6)))
    cfg = _config(
        tmp_path,
        textwrap.dedent(f"""\
        - random
        - {{name: my-sampler, params: {{salt: 3}}}}
        - {{name: "examples.cp_lattice:CPLattice", params: {{a: 3}}, label: cp-lattice}}
        - {{name: points, params: {{file: {tmp_path / "pts.npz"}}}, label: pts}}
        - {{name: "broken_samplers:Untraceable", renderers: [embree], label: numpy-only}}"""),
        "[embree, {name: mitsuba, variant: llvm_ad_rgb}]",
    )
    out = tmp_path / "run"
    args = ["run", str(cfg), "--out", str(out), "--no-report", "--workers", "1"]
    r = _console_script(*args, env_path=plugin_path, cwd=tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "18 rendered, 0 cached" in r.stdout, r.stdout
    df = pd.read_csv(out / "results.csv")
    assert len(df) == 4 * 2 * 2 + 2
    both = {"random", "my-sampler-salt3", "cp-lattice", "pts"}
    assert set(df[df["renderer"] == "embree"]["label"]) == both | {"numpy-only"}
    assert set(df[df["renderer"] == "mitsuba"]["label"]) == both
    assert np.isfinite(df["mse"]).all()
    # the run folder records where the plugin's code came from
    sources = json.loads((out / "sampler_sources.json").read_text())["samplers"]
    mine = sources["my-sampler-salt3"]
    assert (mine["package"], mine["version"], mine["module"]) == ("mysampler-pkg", "1.2.3", "mysampler_pkg")
    assert mine["source_sha256"] == plugins.source_hash("mysampler_pkg")
    assert sources["cp-lattice"]["module"] == "examples.cp_lattice" and sources["cp-lattice"]["package"] is None
    assert len(sources["pts"]["points_sha256"]) == 64 and sources["pts"]["points_shape"] == [4, 4, 4, 6]
    assert "random" not in sources

    def stamps():
        return {f.relative_to(out).as_posix(): f.stat().st_mtime_ns for f in (out / "renders").rglob("*.exr")}

    before = stamps()
    init = plugin_path / "mysampler_pkg" / "__init__.py"
    init.write_text(init.read_text() + "\n# a changed plugin\n")
    r = _console_script(*args, env_path=plugin_path, cwd=tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "4 rendered, 14 cached" in r.stdout, r.stdout  # 2 renderers x 2 spp
    after = stamps()
    changed = {k for k in before if after[k] != before[k]}
    assert len(before) == 18 and changed and all("/my-sampler-salt3/" in k for k in changed), changed
    new = json.loads((out / "sampler_sources.json").read_text())["samplers"]["my-sampler-salt3"]
    assert new["source_sha256"] != mine["source_sha256"]
