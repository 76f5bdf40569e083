"""Experiment config: schema, line-numbered errors, the malformed-config corpus, fuzzing."""

from __future__ import annotations

import hashlib
import json
import re
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings, strategies as st

from harness import ConfigError
from harness.cli import main
from harness.config import ExperimentConfig, json_schema, load_config, parse_config_text

ROOT = Path(__file__).resolve().parent.parent
BAD = sorted((Path(__file__).parent / "bad_configs").glob("*.yaml"))

GOOD = """experiment: good
resolution: [24, 16]
scenes:
  - cornell-box
  - {name: checker-plane, resolution: 8, label: checker}
renderers: [embree, {name: mitsuba, variant: llvm_ad_rgb}]
samplers:
  - random
  - {name: halton, params: {randomization: owen}}
  - {name: halton, params: {randomization: owen}, label: h2}
  - {name: "mitsuba:ldsampler", renderers: [mitsuba], spp: [4, 16]}
spp: {min: 2, max: 32}
seeds: [3, 5]
reference: {spp: 64, batches: 4}
"""


def test_good_config_derived_values():
    cfg = parse_config_text(GOOD, "good.yaml")
    # geometric range 2, 4, ..., 32 with the default factor 2
    assert cfg.spp_levels() == [2, 4, 8, 16, 32]
    assert cfg.sampler_spp(cfg.samplers[3]) == [4, 16]
    assert cfg.seed_list() == [3, 5]
    assert [s.key for s in cfg.samplers] == ["random", "halton-owen", "h2", "mitsuba-ldsampler"]
    assert [s.key for s in cfg.scenes] == ["cornell-box", "checker"]
    assert cfg.scene_resolution(cfg.scenes[0]) == (24, 16)
    assert cfg.scene_resolution(cfg.scenes[1]) == (8, 8)
    assert cfg.renderers[1].get_options() == {"variant": "llvm_ad_rgb"}
    assert cfg.executor.kind == "local"


def test_content_hash_ignores_where_and_how():
    """The run id (resume key) depends on what is computed, not on output/executor."""
    a = parse_config_text(GOOD, "a.yaml")
    b = parse_config_text(GOOD + "output: elsewhere\nexecutor: {kind: local, workers: 1}\n", "b.yaml")
    c = parse_config_text(GOOD.replace("seeds: [3, 5]", "seeds: [3, 6]"), "c.yaml")
    assert a.content_hash() == b.content_hash()
    assert a.content_hash() != c.content_hash()


def test_shipped_configs_load():
    for name in ("quick", "seed-figure", "ci", "full"):
        cfg = load_config(ROOT / "configs" / f"{name}.yaml")
        assert cfg.experiment


def test_error_names_line_and_key():
    text = GOOD.replace("reference: {spp: 64, batches: 4}", "reference:\n  spp: 64\n  batchs: 4")
    with pytest.raises(ConfigError) as e:
        parse_config_text(text, "x.yaml")
    # 'batchs' is on line 16 of the text above (GOOD has 13 lines, reference: is line 14)
    assert str(e.value).startswith("x.yaml:16: reference.batchs: unknown key 'batchs' (did you mean 'batches'?)")


def test_error_line_of_list_item():
    text = GOOD.replace("  - random\n", "  - randm\n")
    with pytest.raises(ConfigError) as e:
        parse_config_text(text, "x.yaml")
    assert str(e.value).startswith("x.yaml:8: samplers[0]: unknown sampler 'randm' (did you mean 'random'?)")


@pytest.fixture
def existing_run(tmp_path):
    """A folder that looks like an earlier run; bad configs must leave it untouched."""
    d = tmp_path / "run"
    (d / "rows").mkdir(parents=True)
    (d / "run.json").write_text(json.dumps({"version": 1, "config_hash": "0" * 64}))
    (d / "rows" / "a.json").write_text("{}")
    (d / "config.yaml").write_text("experiment: old\n")
    return d


def _snapshot(d: Path) -> dict:
    return {
        str(p.relative_to(d)): (p.stat().st_mtime_ns, hashlib.sha256(p.read_bytes()).hexdigest())
        for p in sorted(d.rglob("*"))
        if p.is_file()
    }


def test_corpus_is_large_enough():
    assert len(BAD) >= 30


@pytest.mark.parametrize("path", BAD, ids=[p.stem for p in BAD])
def test_bad_config(path, existing_run, capsys):
    expect = re.match(r"# expect: (.*)", path.read_text().splitlines()[0]).group(1)
    before = _snapshot(existing_run)
    rc = main(["run", str(path), "--out", str(existing_run), "--no-report"])
    out, err = capsys.readouterr()
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err  # one line, no traceback
    assert "Traceback" not in err
    assert expect in lines[0], lines[0]
    # where: file:line, or at least the file and a key path
    assert re.search(re.escape(str(path)) + r"(:\d+)?:", lines[0]), lines[0]
    assert _snapshot(existing_run) == before  # nothing written into the run folder


def test_missing_config_file(tmp_path, capsys):
    rc = main(["run", str(tmp_path / "nope.yaml"), "--no-report"])
    err = capsys.readouterr().err
    assert rc == 2 and "config file not found" in err and len(err.strip().splitlines()) == 1


def test_schema_command_prints_json_schema(capsys):
    assert main(["schema"]) == 0
    schema = json.loads(capsys.readouterr().out)
    assert schema["title"] == "samplerbench experiment"
    assert schema["additionalProperties"] is False  # unknown keys are errors for editors too
    assert {"experiment", "scenes", "renderers", "samplers", "spp"} <= set(schema["required"])
    # shorthand strings are part of the schema (editors must accept `- cornell-box`)
    assert json_schema() == schema


def test_schema_validates_shipped_configs():
    """The printed schema accepts the shipped configs (checked with a real validator)."""
    jsonschema = pytest.importorskip("jsonschema")
    schema = json_schema()
    for name in ("quick", "seed-figure", "ci", "full"):
        jsonschema.validate(yaml.safe_load((ROOT / "configs" / f"{name}.yaml").read_text()), schema)


# -- fuzzing -------------------------------------------------------------------------
_scalars = st.one_of(
    st.none(), st.booleans(), st.integers(-(2**40), 2**40), st.floats(allow_nan=True), st.text(max_size=12)
)
_values = st.recursive(
    _scalars,
    lambda c: st.one_of(st.lists(c, max_size=4), st.dictionaries(st.text(max_size=8), c, max_size=4)),
    max_leaves=12,
)
_KEYS = [
    "experiment",
    "scenes",
    "renderers",
    "samplers",
    "spp",
    "seeds",
    "reference",
    "executor",
    "resolution",
    "metrics",
    "output",
    "cache",
    "bogus",
]


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.dictionaries(st.sampled_from(_KEYS), _values, max_size=9))
def test_fuzz_structures(data):
    """Any YAML mapping either validates or raises ConfigError (never anything else)."""
    text = yaml.safe_dump(data)
    try:
        cfg = parse_config_text(text, "fuzz.yaml")
    except ConfigError as exc:
        assert "\n" not in str(exc)
        assert str(exc).startswith("fuzz.yaml")
    else:
        assert isinstance(cfg, ExperimentConfig)


@settings(max_examples=150, deadline=None)
@given(st.text(max_size=200))
def test_fuzz_text(text):
    """Arbitrary text (mostly invalid YAML) raises ConfigError only."""
    try:
        parse_config_text(text, "fuzz.yaml")
    except ConfigError as exc:
        assert "\n" not in str(exc)


@settings(max_examples=100, deadline=None)
@given(st.integers(0, len(GOOD) - 1), st.sampled_from(["", ":", "-", "{", "]", " ", "x", "\n  ", "'", "0"]))
def test_fuzz_mutations_of_good_config(pos, ins):
    """One-character edits of a good config: valid, or one ConfigError line."""
    text = GOOD[:pos] + ins + GOOD[pos + 1 :]
    try:
        parse_config_text(text, "m.yaml")
    except ConfigError as exc:
        assert "\n" not in str(exc) and str(exc).startswith("m.yaml")
