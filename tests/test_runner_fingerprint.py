"""Reference cache keys follow the renderer's source code."""

from pathlib import Path

from harness.run import plan


def _tree(root: Path, tracer: str = "x = 1\n") -> Path:
    for rel, text in {
        "harness/renderers/embree/tracer.py": tracer,
        "harness/renderers/mitsuba/renderer.py": "m = 1\n",
        "samplers/base.py": "s = 1\n",
        "harness/scenes/loader.py": "l = 1\n",
    }.items():
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        (root / rel).write_text(text)
    return root


def _key(code: str) -> str:
    return plan.reference_cache_hash(
        scene_hash="abc",
        renderer="embree",
        options={},
        renderer_version="0.1",
        spp=64,
        batches=4,
        seed=0,
        integrator={"max_depth": 5},
        code=code,
    )


def test_changed_tracer_source_gives_a_new_reference_key(tmp_path):
    # the fingerprint is a sha256 of file contents: one changed byte changes it, and so the key
    a = plan.code_fingerprint("embree", root=_tree(tmp_path / "a"))
    b = plan.code_fingerprint("embree", root=_tree(tmp_path / "b", tracer="x = 2\n"))
    same = plan.code_fingerprint("embree", root=_tree(tmp_path / "c"))
    assert a != b and a == same
    assert _key(a) != _key(b) and _key(a) == _key(same)


def test_fingerprint_covers_only_the_renderers_own_code(tmp_path):
    a = plan.code_fingerprint("mitsuba", root=_tree(tmp_path / "a"))
    b = plan.code_fingerprint("mitsuba", root=_tree(tmp_path / "b", tracer="x = 2\n"))
    assert a == b  # an embree tracer edit keeps Mitsuba's references
    (tmp_path / "b" / "samplers" / "base.py").write_text("s = 2\n")
    plan._FINGERPRINTS.clear()
    assert plan.code_fingerprint("mitsuba", root=tmp_path / "b") != a  # shared samplers count


def test_renderer_version_stays_semantic():
    # `samplerbench check` compares renderer_version: the code hash must not leak into it
    from harness.renderers import get_renderer

    v = get_renderer("embree").version()
    assert plan.code_fingerprint("embree") not in str(v)


def test_metrics_fingerprint_follows_the_metrics_sources(tmp_path):
    # rows record it: an edit to the metrics code marks every row stale, a tracer edit none
    def tree(root, metric="m = 1\n"):
        _tree(root)
        (root / "harness/metrics").mkdir(parents=True, exist_ok=True)
        (root / "harness/metrics/error.py").write_text(metric)
        return root

    a = plan.metrics_fingerprint(root=tree(tmp_path / "a"))
    b = plan.metrics_fingerprint(root=tree(tmp_path / "b", metric="m = 2\n"))
    assert a != b and a == plan.metrics_fingerprint(root=tree(tmp_path / "c"))
    (tmp_path / "c/harness/renderers/embree/tracer.py").write_text("x = 3\n")
    plan._FINGERPRINTS.clear()
    assert plan.metrics_fingerprint(root=tmp_path / "c") == a
