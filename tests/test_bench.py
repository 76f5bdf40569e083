"""The benchmark runner (harness.bench, `samplerbench bench`) on a tiny fake suite; no timings."""

from __future__ import annotations

import json

import pytest

from harness import bench
from harness.cli import main

FAKE = """
from harness.bench import Param, Suite, Target


def measure(params, log):
    log("measuring")
    return {"double": 2 * params["n"], "half": params["n"] / 2, "label_len": len(params["label"])}


SUITE = Suite(
    name="fake", description="a suite whose figures are arithmetic on its parameters",
    run=measure,
    params={"n": Param(3, "a number"), "label": Param("ab", "a string"), "flag": Param(False, "a bool")},
    targets=(Target("double", ">=", 6, "n doubled"), Target("half", "<=", 1.0, "n halved"),
             Target("never_measured", ">=", 0, "not among the figures")),
)
"""


@pytest.fixture
def bench_dir(tmp_path, monkeypatch):
    d = tmp_path / "benchmarks"
    d.mkdir()
    (d / "bench_fake.py").write_text(FAKE)
    (d / "bench_nosuite.py").write_text("x = 1\n")
    monkeypatch.setattr(bench, "BENCH_DIR", d)
    return d


def test_suite_figures_targets_and_result_document(bench_dir):
    logged = []
    doc = bench.run_suite(bench.load_suite("fake"), {"n": "4"}, log=logged.append)
    assert logged == ["measuring"]
    assert doc["kind"] == bench.KIND and doc["version"] == bench.VERSION and doc["suite"] == "fake"
    assert doc["params"] == {"n": 4, "label": "ab", "flag": False}  # "4" converted to the default's int
    assert doc["figures"] == {"double": 8.0, "half": 2.0, "label_len": 2.0}
    status = {t["figure"]: t["status"] for t in doc["targets"]}
    assert status == {"double": "pass", "half": "miss", "never_measured": "absent"}
    assert {"cpu", "vector_width", "cores", "platform", "versions"} <= set(doc["machine"])
    assert "commit" in doc and "dirty" in doc


def test_target_boundaries_are_inclusive():
    assert bench.Target("x", ">=", 1.0).status({"x": 1.0}) == "pass"
    assert bench.Target("x", "<=", 1.0).status({"x": 1.0}) == "pass"
    assert bench.Target("x", "<=", 1.0).status({"x": float("nan")}) == "absent"
    with pytest.raises(ValueError):
        bench.Target("x", "==", 1.0)


def test_parameter_errors_name_the_parameter(bench_dir):
    suite = bench.load_suite("fake")
    with pytest.raises(bench.BenchError, match="unknown parameter 'm'") as exc:
        bench.resolve_params(suite, {"m": 1})
    assert exc.value.allowed == "flag, label, n"
    with pytest.raises(bench.BenchError, match="is not of type int"):
        bench.resolve_params(suite, {"n": "many"})
    with pytest.raises(bench.BenchError, match="is not of type bool"):
        bench.resolve_params(suite, {"flag": "sometimes"})
    with pytest.raises(bench.BenchError, match="unknown benchmark 'nope'") as exc:
        bench.load_suite("nope")
    assert exc.value.allowed == "fake, nosuite"
    with pytest.raises(bench.BenchError, match="defines no SUITE"):
        bench.load_suite("nosuite")


def test_cli_prints_a_table_and_writes_json(bench_dir, tmp_path, capsys):
    out = tmp_path / "r.json"
    assert main(["bench", "fake", "--param", "n=5", "--param", "flag=true", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "double" in text and "pass" in text and "miss" in text
    doc = json.loads(out.read_text())
    assert doc["figures"]["double"] == 10.0 and doc["params"]["flag"] is True
    assert main(["bench", "fake", "--param", "x=1"]) == 2  # a user error: exit 2
    assert main(["bench", "fake", "--list"]) == 0
    assert "target double >= 6" in capsys.readouterr().out


def test_the_shipped_suites_load_and_declare_targets():
    names = bench.available()
    assert names == ["harness", "metrics", "mitsuba", "progressive", "samplers", "stratified", "tracer"]
    for name in names:
        suite = bench.load_suite(name)
        assert suite.name == name and suite.targets
        assert bench.resolve_params(suite, {}) == {k: p.default for k, p in suite.params.items()}
