"""Third-party samplers (issue 18): entry points, references, the points sampler, check-sampler.

A throwaway distribution (``*.dist-info`` with an ``entry_points.txt``) is written to a
temporary folder and put on ``sys.path`` -- how ``pip install`` exposes a plugin to
``importlib.metadata`` -- so the loader is exercised without installing anything.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
import warnings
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
import numpy as np
import samplers


class _Base(samplers.Sampler):
    nested = True
    randomized = True

    def h(self, xp, pixel, index, dim):
        return samplers.hash4(xp.opaque(self.seed), pixel, index, xp.asuint(dim))


class OutOfRange(_Base):
    """Values in [0, 2)."""

    def _sample(self, xp, pixel, index, dim):
        return xp.to_float(self.h(xp, pixel, index, dim)) * 2.0


class Impure(_Base):
    """A call counter leaks into the values: batch splits change them."""

    calls = 0

    def _sample(self, xp, pixel, index, dim):
        type(self).calls += 1
        return xp.to_float(self.h(xp, pixel, index, dim) ^ (type(self).calls << 8))


class NumpyOnlyBits(_Base):
    """Other low bits on Dr.Jit than on numpy."""

    def _sample(self, xp, pixel, index, dim):
        flip = 0 if xp.name == "numpy" else 1 << 9
        return xp.to_float(self.h(xp, pixel, index, dim) ^ flip)


class Untraceable(_Base):
    """Converts its input to numpy: fine in the tracer, impossible inside Dr.Jit kernels."""

    def _sample(self, xp, pixel, index, dim):
        h = np.asarray(self.h(xp, pixel, index, dim), dtype=np.uint32)
        return (h >> 8).astype(np.float32) * np.float32(2.0 ** -24)


class OverClaims(_Base):
    """Independent uniforms that claim jittered sampling's smooth rate N^-2."""

    mse_rates = {"smooth": samplers.Rate(-2.0, -2.0, "a wrong claim")}

    def _sample(self, xp, pixel, index, dim):
        return xp.to_float(self.h(xp, pixel, index, dim))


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
    return subprocess.run([sys.executable, "-m", "harness.cli", *args], capture_output=True, text=True,
                          env=env, cwd=cwd, timeout=600)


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
    assert samplers.provenance("halton") == {}          # built-ins: the harness fingerprints samplers/


def test_changed_plugin_source_changes_its_provenance(plugin_path):
    before = samplers.provenance("my-sampler")["source_sha256"]
    init = plugin_path / "mysampler_pkg" / "__init__.py"
    init.write_text(init.read_text() + "\n# a changed plugin\n")
    os.utime(init, ns=(1, 1))                         # a new stamp even within the mtime granularity
    assert samplers.provenance("my-sampler")["source_sha256"] != before


def test_reference_loading_and_its_errors(plugin_path):
    s = samplers.create("broken_samplers:OutOfRange", seed=1, spp=4)
    assert s.name == "broken_samplers:OutOfRange"
    cases = [("nomodule_xyz:Thing", "cannot import module 'nomodule_xyz'"),
             ("broken_samplers:Missing", "has no attribute 'Missing'"),
             ("broken_samplers:NotASampler", "not a samplers.Sampler subclass"),
             ("broken_samplers:_Base", "does not implement _sample")]
    for ref, msg in cases:
        with pytest.raises(SamplerError, match=msg) as e:
            samplers.create(ref, spp=4)
        assert e.value.key == "name" and "\n" not in str(e.value)
    with pytest.raises(SamplerError, match="raised RuntimeError while being constructed: salt 13 is unlucky"):
        samplers.create("my-sampler", salt=13)


# --------------------------------------------------------------------------- contract
def _failed(name, **kw):
    return {r.check: r.reason for r in contract.run_contract(name, kw.pop("params", None), **kw)
            if r.status == "FAIL"}


def test_contract_catches_broken_samplers(plugin_path):
    # three failure kinds the issue names; each must be caught by the check meant for it
    bad = _failed("broken_samplers:OutOfRange")
    assert "test_range_and_dtype" in bad and "outside [0, 1)" in bad["test_range_and_dtype"]
    bad = _failed("broken_samplers:Impure")
    assert "test_batch_split_and_order" in bad
    bad = _failed("broken_samplers:OverClaims")      # MC's -1 measured, -2 declared
    assert set(bad) == {"test_declared_rate_on_known_integrands"}, bad
    assert "declared -2" in bad["test_declared_rate_on_known_integrands"]
    if contract.drjit_llvm() is None:
        pytest.skip("drjit.llvm cannot load: the numpy = Dr.Jit check cannot run")
    bad = _failed("broken_samplers:NumpyOnlyBits")
    assert set(bad) == {"test_numpy_equals_drjit", "test_drjit_symbolic_loop"}, bad
    assert "differ from numpy" in bad["test_numpy_equals_drjit"]
    bad = _failed("broken_samplers:Untraceable")
    assert "returns ndarray for Dr.Jit input" in bad["test_numpy_equals_drjit"]
    assert "does not trace in a Dr.Jit loop" in bad["test_drjit_symbolic_loop"]


def test_contract_passes_the_plugin_and_the_example(plugin_path):
    for name, params in (("my-sampler", {"salt": 5}), ("examples.cp_lattice:CPLattice", {})):
        res = contract.run_contract(name, params)
        assert not [r for r in res if r.status == "FAIL"], [r for r in res if r.status == "FAIL"]
        assert sum(r.status == "pass" for r in res) >= 11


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


def test_check_sampler_command(plugin_path):
    r = _cli("check-sampler", "my-sampler", "--params", "salt=4", env_path=plugin_path)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "range_and_dtype" in r.stdout and "0 failed" in r.stdout
    r = _cli("check-sampler", "broken_samplers:OutOfRange", "--spp", "64", env_path=plugin_path)
    assert r.returncode == 1 and "FAIL" in r.stdout and "outside [0, 1)" in r.stdout
    for args, msg in ((["nomod_zz:X"], "cannot import module"),
                      (["my-sampler", "--params", "salt=13"], "salt 13 is unlucky")):
        r = _cli("check-sampler", *args, env_path=plugin_path)
        assert r.returncode == 2 and msg in r.stderr and "Traceback" not in r.stderr, r.stderr
        assert len(r.stderr.strip().splitlines()) == 1
    r = _cli("--debug", "check-sampler", "my-sampler", "--params", "salt=13", env_path=plugin_path)
    assert "Traceback" in r.stderr and "RuntimeError" in r.stderr


# --------------------------------------------------------------------------- points
def _point_sets(rng, shape):
    return rng.random(shape)


def test_points_formats_agree(tmp_path, rng):
    a = _point_sets(rng, (2, 3, 16, 4))
    np.save(tmp_path / "p.npy", a)
    np.savez(tmp_path / "p.npz", points=a, other=np.zeros(3))
    with open(tmp_path / "p.dat", "w") as f:       # UTK text: '#' separates the 6 sets
        for k, s in enumerate(a.reshape(6, 16, 4)):
            f.write("#\n" if k else "")
            f.writelines(" ".join(repr(float(v)) for v in row) + "\n" for row in s)
    px, ix = grid(48, 16)
    vals = {}
    for f, extra in (("p.npy", {}), ("p.npz", {}), ("p.dat", {"tile_width": 3})):
        s = samplers.create("points", seed=1, spp=16, file=str(tmp_path / f), width=8, shift="none", **extra)
        vals[f] = s.sample_dims(px, ix, [0, 1, 3, 4])
    np.testing.assert_array_equal(vals["p.npy"], vals["p.npz"])
    np.testing.assert_array_equal(vals["p.npy"], vals["p.dat"])
    # shift none returns the file's value truncated to 24 bits; pixel (x, y) -> tile cell
    # (y mod 2, x mod 3); dim 4 is past the file's 4 dims: padding
    x, y = 7, 5
    got = vals["p.npy"][(y * 8 + x) * 16 + 9]
    np.testing.assert_array_equal(got[:3], np.floor(a[y % 2, x % 3, 9, [0, 1, 3]] * 2**24) / 2**24)
    assert got[3] != 0 and 0 <= got[3] < 1


def test_points_shifts(tmp_path, rng):
    a = _point_sets(rng, (16, 2))
    np.save(tmp_path / "p.npy", a)
    px, ix = grid(4, 16)
    mk = lambda seed, shift: samplers.create("points", seed=seed, spp=16, file=str(tmp_path / "p.npy"),
                                             shift=shift).sample_2d(px, ix, 0).reshape(4, 16, 2)
    none, tor = mk(1, "none"), mk(1, "toroidal")
    assert (none == none[0]).all()                       # one shared set, no randomization
    # toroidal: each pixel's set is the file's set rotated mod 1 by one vector per pixel
    for p in range(4):
        diff = (tor[p].astype(np.float64) - none[p]) % 1.0
        assert np.ptp(diff, axis=0).max() < 2e-7 or np.ptp((diff + 0.5) % 1.0, axis=0).max() < 2e-7
    assert not np.array_equal(tor[0], tor[1]) and not np.array_equal(tor, mk(2, "toroidal"))
    assert samplers.facts("points", {"shift": "none"}).randomized is False
    # tile offsets move with the seed over a tiled file, values stay the file's
    b = _point_sets(rng, (4, 4, 8, 2))
    np.save(tmp_path / "t.npy", b)
    t = [samplers.create("points", seed=sd, spp=8, file=str(tmp_path / "t.npy"), width=4, shift="tile")
         .sample(np.zeros(8, np.uint32), np.arange(8, dtype=np.uint32), 0) for sd in range(6)]
    assert len({v.tobytes() for v in t}) > 1
    cells = {np.floor(b[i, j, :, 0] * 2**24).tobytes() for i in range(4) for j in range(4)}
    assert all((np.floor(v.astype(np.float64) * 2**24)).tobytes() in cells for v in t)


@pytest.mark.parametrize("content,msg", [
    (np.full((4, 2), np.nan), "non-finite value nan at index (0, 0)"),
    (np.array([[0.1, 1.0], [0.2, 0.3]]), "value 1.0 at index (0, 1) is outside [0, 1)"),
    (np.array([[-0.5, 0.1]]), "outside [0, 1)"),
    (np.zeros((2, 2, 2)), "shape (2, 2, 2) has rank 3"),
    (np.zeros((0, 2)), "holds no points"),
])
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
    cases = [(dict(file=f, spp=16), "spp", "exceeds the file's 8 points"),
             (dict(file=f, spp=4, shift="jitter"), "shift", "unknown shift 'jitter'"),
             (dict(spp=4), "file", "needs a point file"),
             (dict(file=str(tmp_path / "nope.npy"), spp=4), "file", "no such file"),
             (dict(file=str(tmp_path / "p.csv"), spp=4), "file", "unknown point-file format"),
             (dict(file=str(tmp_path / "p.dat"), spp=1), "file", "differ in size or dimension")]
    for kw, key, msg in cases:
        with pytest.raises(SamplerError, match=msg) as e:
            samplers.create("points", **kw)
        assert e.value.key == key


# --------------------------------------------------------------------------- configs and runs
def _config(tmp_path, samplers_yaml, renderers="[embree]"):
    cfg = tmp_path / "exp.yaml"
    cfg.write_text("\n".join([
        "experiment: plug", "resolution: 8", f"cache: {tmp_path / 'cache'}", "scenes: [cornell-box]",
        f"renderers: {renderers}", "samplers:", textwrap.indent(samplers_yaml.strip("\n"), "  "),
        "spp: [2, 4]", "seeds: 1", "reference: {spp: 64, batches: 2}", "report: false", ""]))
    return cfg


def test_config_errors_for_references(plugin_path, tmp_path):
    from harness import ConfigError
    from harness.config import load_config

    for name, msg in (("nomod_q:Thing", "cannot import module 'nomod_q'"),
                      ("broken_samplers:NotASampler", "not a samplers.Sampler subclass")):
        with pytest.raises(ConfigError, match=msg) as e:
            load_config(_config(tmp_path, f'- {{name: "{name}"}}'))
        assert "samplers[0]" in str(e.value) and "\n" not in str(e.value)
    np.save(tmp_path / "bad.npy", np.full((4, 2), 1.5))
    with pytest.raises(ConfigError, match=r"samplers\[0\].*outside \[0, 1\)"):
        load_config(_config(tmp_path, f"- {{name: points, params: {{file: {tmp_path / 'bad.npy'}}}}}"))
    np.save(tmp_path / "few.npy", np.full((3, 2), 0.5))
    with pytest.raises(ConfigError, match="exceeds the file's 3 points") as e:
        load_config(_config(tmp_path, f"- {{name: points, params: {{file: {tmp_path / 'few.npy'}}}}}"))
    assert e.value.key == "spp"                               # the levels are what is wrong


@pytest.mark.skipif(contract.drjit_llvm() is None, reason="drjit.llvm cannot load")
def test_untraceable_sampler_refused_for_mitsuba_but_runs_on_embree(plugin_path, tmp_path):
    from harness import ConfigError
    from harness.config import load_config

    both = "[embree, {name: mitsuba, variant: llvm_ad_rgb}]"
    with pytest.raises(ConfigError, match="cannot run on Mitsuba: it returns ndarray for Dr.Jit input") as e:
        load_config(_config(tmp_path, '- {name: "broken_samplers:Untraceable"}', both))
    assert "embree" in str(e.value)
    cfg = load_config(_config(tmp_path, '- {name: "broken_samplers:Untraceable", renderers: [embree]}', both))
    assert cfg.samplers[0].renderers == ["embree"]
    from harness.renderers import get_renderer
    from harness.scenes import load_scene

    scene = load_scene("cornell-box", resolution=8)
    img = get_renderer("embree").render(scene, "broken_samplers:Untraceable", {}, 2, 0)
    assert np.isfinite(np.asarray(img.pixels)).all()


@pytest.mark.slow
@pytest.mark.mitsuba
def test_run_mixing_builtin_and_third_party_on_both_renderers(plugin_path, tmp_path):
    import importlib.util

    if importlib.util.find_spec("mitsuba") is None:
        pytest.skip("mitsuba is not installed")
    import pandas as pd

    from harness.cli import main

    np.save(tmp_path / "pts.npy", np.random.default_rng(3).random((4, 4, 4, 6)))
    cfg = _config(tmp_path, textwrap.dedent(f"""\
        - random
        - {{name: my-sampler, params: {{salt: 3}}}}
        - {{name: "examples.cp_lattice:CPLattice", label: cp-lattice}}
        - {{name: points, params: {{file: {tmp_path / 'pts.npy'}}}, label: pts}}"""),
        "[embree, {name: mitsuba, variant: llvm_ad_rgb}]")
    out = tmp_path / "run"
    assert main(["run", str(cfg), "--out", str(out), "--no-report", "--quiet", "--workers", "1"]) == 0
    df = pd.read_csv(out / "results.csv")
    assert len(df) == 4 * 2 * 2
    for r in ("embree", "mitsuba"):
        got = set(df[df["renderer"] == r]["label"])
        assert got == {"random", "my-sampler-salt3", "cp-lattice", "pts"}, (r, got)
    assert np.isfinite(df["mse"]).all()
    # the run folder records where the plugin's code came from
    sources = json.loads((out / "sampler_sources.json").read_text())["samplers"]
    assert sources["my-sampler-salt3"]["package"] == "mysampler-pkg"
    assert sources["my-sampler-salt3"]["version"] == "1.2.3"
    assert sources["pts"]["points_sha256"]
    assert "random" not in sources


def test_changed_plugin_changes_its_job_hashes_only(plugin_path, tmp_path):
    # the cache fingerprint: a plugin's rows are keyed by its source hash, built-ins' not
    from harness.config import load_config
    from harness.run.plan import plan

    cfg_path = _config(tmp_path, '- random\n- {name: my-sampler}')

    def hashes():
        cfg = load_config(cfg_path)
        p = plan(cfg, tmp_path / "run")
        return {j.sampler.label: j.job_hash for j in p.renders if j.spp == 2}
    before = hashes()
    init = plugin_path / "mysampler_pkg" / "__init__.py"
    init.write_text(init.read_text() + "\n# changed\n")
    os.utime(init, ns=(2, 2))
    after = hashes()
    assert before["random"] == after["random"]
    assert before["my-sampler"] != after["my-sampler"]
