"""Bounded loading: YAML limits, scene-file checks (meshes, textures, XML), scene fuzzing.

Every refusal here must be one :class:`harness.UserError` line naming the file and the
limit, and must come from counting, never from building the oversized object first
(tests patch the composer to prove it was not reached).  ``pytest-timeout`` guards
against hangs; no test asserts a wall-clock time.
"""

from __future__ import annotations

import os
import re
import struct
import zlib
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings, strategies as st

from harness import ConfigError, SceneError, UserError
from harness.cli import main
from harness.config import load_config, parse_config_text
from harness.safeyaml import CONFIG_LIMITS, SCENE_LIMITS, check_events
from harness.scenes import limits
from harness.scenes.loader import BUILTIN_DIR, load_scene, parse_scene

ROOT = Path(__file__).resolve().parent.parent

BOMB = (
    "".join(
        [
            f"{c}: &{c} [" + ",".join([f"*{p}" if p else '"lol"'] * 9) + "]\n"
            for p, c in zip([None, *"abcdefgh"], "abcdefghi")
        ]
    )
    + "experiment: bomb\n"
)


@pytest.fixture
def no_compose(monkeypatch):
    """Fail the test if PyYAML's composer or constructor is reached."""

    def boom(*a, **k):
        raise AssertionError("the document was composed before its limits were checked")

    monkeypatch.setattr(yaml.SafeLoader, "get_single_node", boom)
    monkeypatch.setattr(yaml.SafeLoader, "construct_document", boom)


def _refused(text, match, no_compose_fixture=None):
    with pytest.raises(ConfigError) as e:
        parse_config_text(text, "t.yaml")
    msg = str(e.value)
    assert "\n" not in msg
    assert re.match(r"t\.yaml(:\d+)?: ", msg), msg
    assert match in msg, msg
    return msg


# -- YAML limits ---------------------------------------------------------------------
@pytest.mark.timeout(30)
@pytest.mark.parametrize(
    "text, match, line",
    [
        # 9 anchors x 9 aliases: 9**9 = 387 million strings if expanded (a 342-byte bomb)
        (BOMB, "aliases expand to more than 2000 YAML nodes", 4),
        # 50,000 levels, flow style; libyaml stops at its own 1000-level cap
        ("experiment: x\nscenes: " + "[" * 50_000 + "]" * 50_000, "nesting deeper than 64 levels", 2),
        ("experiment: x\nscenes: " + "{a: " * 50_000 + "1" + "}" * 50_000, "nesting deeper than 64", 2),
        # block style: '- - - ...' on one line, and one level of indentation per line
        ("experiment: x\nscenes:\n" + "- " * 50_000 + "1\n", "nesting deeper than 64", 3),
        ("experiment: x\n" + "".join(" " * i + f"k{i}:\n" for i in range(200)), "nesting deeper than 64", 66),
        ("experiment: x\nspp: [" + ",".join(["1"] * 30_000) + "]\n", "more than 20000 YAML nodes", 2),
    ],
    ids=["alias-bomb", "flow-seq-50000", "flow-map-50000", "block-seq-50000", "indent-200", "nodes-30000"],
)
def test_yaml_limits_refuse_before_composing(text, match, line, no_compose):
    msg = _refused(text, match)
    assert msg.startswith(f"t.yaml:{line}: "), msg


@pytest.mark.timeout(30)
@pytest.mark.parametrize(
    "text, most",
    [
        ("experiment: x\nscenes: " + "[" * 50_000 + "]" * 50_000, 2 * 64),  # 100,004 events
        ("experiment: x\nspp: [" + ",".join(["1"] * 30_000) + "]\n", 20_010),  # 30,008 events
    ],
    ids=["nesting-50000", "nodes-30000"],
)
def test_refusal_work_is_bounded_by_the_limit(text, most, monkeypatch):
    """The refusal stops at the first event over a limit: the events read are bounded by
    the limit, not by the input's (expanded) size.  This is the test's stand-in for the
    target "< 1 s" (tests assert no wall-clock time).  The alias bomb is only ~90
    events; what bounds its cost is that nothing is composed (``no_compose`` above), and
    the 40 MB config is refused from its size without being opened (below)."""
    from harness import safeyaml

    seen = []
    real = safeyaml._event_parser

    def counting(text, fast):
        for ev in real(text, fast):
            seen.append(ev)
            yield ev

    monkeypatch.setattr(safeyaml, "_event_parser", counting)
    with pytest.raises(ConfigError):
        parse_config_text(text, "t.yaml")
    assert 0 < len(seen) <= most, len(seen)


def test_alias_budget_counts_expansion_not_aliases():
    """Small aliases are fine; the budget is the number of nodes aliases would add."""
    ok = "base: &b {x: 1}\n" + "".join(f"k{i}: *b\n" for i in range(300))  # 300 x 3 nodes
    check_events(ok, "ok.yaml", CONFIG_LIMITS, ConfigError)
    big = "base: &b [" + ",".join(["1"] * 100) + "]\n" + "".join(f"k{i}: *b\n" for i in range(20))
    with pytest.raises(ConfigError, match="aliases expand to more than 2000"):
        check_events(big, "big.yaml", CONFIG_LIMITS, ConfigError)  # 20 x 101 = 2020 nodes


def _stats(text):
    depth = maxdepth = nodes = 0
    for ev in yaml.parse(text, Loader=yaml.SafeLoader):
        if isinstance(ev, (yaml.ScalarEvent, yaml.AliasEvent, yaml.CollectionStartEvent)):
            nodes += 1
        if isinstance(ev, yaml.CollectionStartEvent):
            depth += 1
            maxdepth = max(maxdepth, depth)
        elif isinstance(ev, yaml.CollectionEndEvent):
            depth -= 1
    return maxdepth, nodes


def test_limits_leave_room_for_real_files():
    """The shipped configs and scenes nest under 1/8 of the depth limit and use under a
    tenth of the node and size limits (the margin the limits were chosen with)."""
    for p in sorted((ROOT / "configs").glob("*.yaml")):
        d, n = _stats(p.read_text())
        assert d * 8 <= CONFIG_LIMITS.max_depth and n * 10 <= CONFIG_LIMITS.max_nodes, (p, d, n)
        assert p.stat().st_size * 10 <= CONFIG_LIMITS.max_bytes
    for p in sorted(BUILTIN_DIR.glob("*.yaml")):
        d, n = _stats(p.read_text())
        assert d * 8 <= SCENE_LIMITS.max_depth and n * 10 <= SCENE_LIMITS.max_nodes, (p, d, n)


def _run_refuses(tmp_path, capsys, cfg_path, match):
    out = tmp_path / "run"
    rc = main(["run", str(cfg_path), "--out", str(out), "--no-report"])
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert rc == 2 and len(lines) == 1 and "Traceback" not in err, err
    assert match in lines[0], lines[0]
    assert str(cfg_path) in lines[0]
    assert not out.exists()  # no run folder created
    return lines[0]


@pytest.mark.timeout(30)
def test_oversized_config_is_not_read(tmp_path, capsys, monkeypatch):
    """A 40 MB config is refused from its size alone."""
    p = tmp_path / "big.yaml"
    with open(p, "wb") as f:
        f.write(b"experiment: big\ndescription: ")
        f.truncate(40_000_000)  # sparse: nothing to write
    opened = []
    real_open = open
    monkeypatch.setattr("builtins.open", lambda f, *a, **k: (opened.append(str(f)), real_open(f, *a, **k))[1])
    line = _run_refuses(tmp_path, capsys, p, "config file is 40,000,000 bytes, over the limit of 1 MiB")
    assert str(p) not in opened, line


def test_config_just_over_limit_after_stat(tmp_path):
    p = tmp_path / "c.yaml"
    p.write_text("experiment: x\ndescription: " + "a" * CONFIG_LIMITS.max_bytes + "\n")
    with pytest.raises(ConfigError, match="over the limit of 1 MiB"):
        load_config(p)


@pytest.mark.timeout(30)
def test_special_config_paths(tmp_path, capsys):
    loop = tmp_path / "loop.yaml"
    loop.symlink_to(tmp_path / "loop.yaml")
    _run_refuses(tmp_path, capsys, loop, "Too many levels of symbolic links")
    fifo = tmp_path / "fifo.yaml"
    os.mkfifo(fifo)  # open() would block forever
    _run_refuses(tmp_path, capsys, fifo, "not a regular file")
    _run_refuses(tmp_path, capsys, Path("/dev/zero"), "not a regular file")


# -- scene YAML and mesh files -------------------------------------------------------
SCENE = """name: t
camera: {origin: [0, 1, 4], target: [0, 0, 0], up: [0, 1, 0], fov: 40, resolution: 8}
shapes:
  - type: mesh
    file: MESH
    material: {type: diffuse, albedo: 0.5}
  - type: rectangle
    material: {type: diffuse, albedo: 0.5}
    emitter: {radiance: 1}
"""


def _scene_with_mesh(tmp_path, mesh) -> Path:
    p = tmp_path / "scene.yaml"
    p.write_text(SCENE.replace("MESH", str(mesh)))
    return p


def _scene_error(path, match):
    with pytest.raises(SceneError) as e:
        load_scene(str(path))
    msg = str(e.value)
    assert "\n" not in msg and match in msg, msg
    return msg


@pytest.mark.timeout(30)
def test_scene_yaml_limits(tmp_path, no_compose):
    p = tmp_path / "bomb.yaml"
    p.write_text(BOMB.replace("experiment", "name"))
    assert _scene_error(p, "aliases expand to more than 20000").startswith(f"{p}:")
    p.write_text("shapes: " + "[" * 50_000)
    _scene_error(p, "nesting deeper than 64")
    big = tmp_path / "big.yaml"
    with open(big, "wb") as f:
        f.truncate(SCENE_LIMITS.max_bytes + 1)
    _scene_error(big, "over the limit of 16 MiB")


@pytest.mark.timeout(30)
def test_special_mesh_paths(tmp_path):
    loop = tmp_path / "loop.obj"
    loop.symlink_to(tmp_path / "loop.obj")
    msg = _scene_error(_scene_with_mesh(tmp_path, loop), "Too many levels of symbolic links")
    assert msg.startswith(f"{tmp_path / 'scene.yaml'}: shapes[0].file: mesh {loop}")
    fifo = tmp_path / "fifo.obj"
    os.mkfifo(fifo)
    _scene_error(_scene_with_mesh(tmp_path, fifo), "not a regular file")
    _scene_error(_scene_with_mesh(tmp_path, tmp_path), "mesh path is a folder")
    loop_scene = tmp_path / "loop.yaml"
    loop_scene.symlink_to(loop_scene)
    _scene_error(loop_scene, "Too many levels of symbolic links")


def test_obj_triangle_count_read_before_parsing(tmp_path, monkeypatch):
    """An OBJ with more face lines than the limit is refused by counting lines."""
    monkeypatch.setattr(limits, "MAX_TRIANGLES", 1000)
    p = tmp_path / "m.obj"
    p.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\n" + "f 1 2 3\n" * 1001)
    import trimesh

    monkeypatch.setattr(trimesh, "load", lambda *a, **k: pytest.fail("trimesh reached"))
    _scene_error(_scene_with_mesh(tmp_path, p), "declares 1,001 faces, over the limit of 1,000 triangles")
    assert limits.count_triangles_upper_bound(p) == 1001


def test_triangle_count_after_parsing(tmp_path, monkeypatch):
    """Quads (4 face lines -> 8 triangles) pass the line count and fail the exact one."""
    monkeypatch.setattr(limits, "MAX_TRIANGLES", 6)
    p = tmp_path / "q.obj"
    p.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n" + "f 1 2 3 4\n" * 4)
    _scene_error(_scene_with_mesh(tmp_path, p), "has 8 triangles, over the limit of 6")


def test_obj_nan_and_index_errors(tmp_path):
    p = tmp_path / "n.obj"
    p.write_text("v 0 0 0\nv inf 0 0\nv 0 1 0\nf 1 2 3\n")
    _scene_error(_scene_with_mesh(tmp_path, p), "vertex 1 is not finite")
    arr = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], float)
    with pytest.raises(SceneError, match="face 1 has vertex index out of range"):
        limits.check_mesh_arrays(arr, [[0, 1, 2], [0, -1, 2]], "m.ply")
    limits.check_mesh_arrays(arr, [[0, 1, 2]], "m.ply")  # a good mesh passes


def test_good_mesh_still_loads(tmp_path):
    p = tmp_path / "ok.obj"
    p.write_text("v -1 0 -1\nv 1 0 -1\nv 1 0 1\nv -1 0 1\nf 1 2 3 4\n")
    scene = load_scene(str(_scene_with_mesh(tmp_path, p)))
    assert len(scene.shapes[0].faces) == 2


# -- textures ------------------------------------------------------------------------
def _png(path, w=4, h=3):
    from PIL import Image

    Image.fromarray(np.arange(w * h * 3, dtype=np.uint8).reshape(h, w, 3)).save(path)
    return path


def _png_header_only(path, w, h):
    """A PNG whose IHDR (with a valid CRC) declares w x h pixels and has no pixel data."""

    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    path.write_bytes(
        b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0)) + chunk(b"IEND", b"")
    )
    return path


TEX_SCENE = """name: t
camera: {origin: [0, 1, 4], target: [0, 0, 0], up: [0, 1, 0], fov: 40, resolution: 8}
shapes:
  - type: rectangle
    material: {type: bitmap, file: TEX}
  - type: rectangle
    to_world: [{translate: [0, 0, 2]}]
    material: {type: diffuse, albedo: 0.5}
    emitter: {radiance: 1}
"""


def _scene_with_texture(tmp_path, tex) -> Path:
    p = tmp_path / "tex-scene.yaml"
    p.write_text(TEX_SCENE.replace("TEX", str(tex)))
    return p


def test_texture_checks(tmp_path):
    scene = load_scene(str(_scene_with_texture(tmp_path, _png(tmp_path / "ok.png"))))
    assert scene.shapes[0].material.type == "bitmap"
    big = _png(tmp_path / "big.png", 64, 64)
    data = big.read_bytes()
    trunc = tmp_path / "trunc.png"
    trunc.write_bytes(data[: len(data) // 2])
    msg = _scene_error(_scene_with_texture(tmp_path, trunc), "truncated")
    assert msg.startswith(f"{tmp_path / 'tex-scene.yaml'}: shapes[0].material.file: ")
    corpus = ROOT / "tests" / "bad_configs" / "scenes" / "textures" / "truncated.png"  # half a 32x32 noise PNG
    _scene_error(_scene_with_texture(tmp_path, corpus), "truncated")
    _scene_error(
        _scene_with_texture(tmp_path, _png_header_only(tmp_path / "huge.png", 10000, 10000)),
        "too large (10000 x 10000 texels)",
    )
    (tmp_path / "text.png").write_text("not an image")
    _scene_error(_scene_with_texture(tmp_path, tmp_path / "text.png"), "cannot read texture")
    _scene_error(_scene_with_texture(tmp_path, "/dev/zero"), "not a regular file")
    loop = tmp_path / "loop.png"
    loop.symlink_to(loop)
    _scene_error(_scene_with_texture(tmp_path, loop), "Too many levels of symbolic links")


def _exr_declaring(path, w, h):
    """A 2x2 EXR whose header's data window is patched to declare w x h pixels."""
    import OpenEXR

    OpenEXR.File(
        {"compression": OpenEXR.NO_COMPRESSION, "type": OpenEXR.scanlineimage},
        {"RGB": np.full((2, 2, 3), 0.5, np.float32)},
    ).write(str(path))
    data = bytearray(path.read_bytes())
    key = b"dataWindow\0box2i\0" + struct.pack("<i", 16)
    i = data.index(key) + len(key)
    data[i : i + 16] = struct.pack("<4i", 0, 0, w - 1, h - 1)
    path.write_bytes(bytes(data))
    return path


def test_oversized_textures_are_refused_from_their_headers(tmp_path, monkeypatch):
    """PNG and EXR headers declaring more texels than the limit: refused before any pixel
    is decoded (reading the EXR's pixels would allocate 37 GiB per channel)."""
    import OpenEXR
    from PIL import Image as PILImage

    exr = _exr_declaring(tmp_path / "huge.exr", 100_000, 100_000)
    real = OpenEXR.File

    def header_only(path, *a, **k):
        assert k.get("header_only"), "pixels read before the size was checked"
        return real(path, *a, **k)

    monkeypatch.setattr(OpenEXR, "File", header_only)
    monkeypatch.setattr(PILImage, "open", lambda *a, **k: pytest.fail("Pillow reached"))
    msg = _scene_error(_scene_with_texture(tmp_path, exr), "is too large (100000 x 100000 texels)")
    assert str(exr) in msg and "at most 33554432 texels" in msg
    # 30000^2 is past Pillow's own bomb limit (2 x 89 M pixels): our limit speaks first
    png = _png_header_only(tmp_path / "huge.png", 30_000, 30_000)
    _scene_error(_scene_with_texture(tmp_path, png), "is too large (30000 x 30000 texels)")
    monkeypatch.setattr(OpenEXR, "File", real)
    ok = _exr_declaring(tmp_path / "ok.exr", 2, 2)  # the patch itself leaves a good file
    scene = load_scene(str(_scene_with_texture(tmp_path, ok)))
    assert scene.shapes[0].material.type == "bitmap"


def test_file_size_limits_of_meshes_and_textures(tmp_path, monkeypatch):
    """Files over the documented byte limits are refused from stat() alone."""
    monkeypatch.setattr(limits, "MAX_MESH_BYTES", 100)
    monkeypatch.setattr(limits, "MAX_TEXTURE_BYTES", 100)
    mesh = tmp_path / "m.obj"
    mesh.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\n" + "f 1 2 3\n" * 20)
    msg = _scene_error(_scene_with_mesh(tmp_path, mesh), "mesh file is 184 bytes, over the limit of 100 bytes")
    assert str(mesh) in msg
    tex = _png(tmp_path / "t.png", 16, 16)
    _scene_error(_scene_with_texture(tmp_path, tex), f"texture file is {tex.stat().st_size:,} bytes, over the limit")


# -- XML -----------------------------------------------------------------------------
@pytest.mark.timeout(30)
@pytest.mark.parametrize(
    "xml, match",
    [
        (
            '<?xml version="1.0"?><!DOCTYPE lolz [<!ENTITY lol "lol"><!ENTITY lol2 "&lol;&lol;&lol;">]>'
            '<scene version="3.0.0">&lol2;</scene>',
            "not allowed",
        ),
        (
            '<?xml version="1.0"?><!DOCTYPE s [<!ENTITY x SYSTEM "file:///etc/passwd">]><scene>&x;</scene>',
            "not allowed",
        ),
        ('<scene version="3.0.0">\n<shape type="obj">\n</scene>', "invalid XML"),
    ],
    ids=["billion-laughs", "external-entity", "syntax"],
)
def test_xml_refuses_entities(tmp_path, xml, match):
    p = tmp_path / "s.xml"
    p.write_text(xml)
    with pytest.raises(SceneError, match=match) as e:
        limits.parse_xml(p)
    assert "\n" not in str(e.value) and "root:" not in str(e.value)


def test_xml_good(tmp_path):
    p = tmp_path / "s.xml"
    p.write_text('<scene version="3.0.0"><shape type="rectangle"/></scene>')
    assert limits.parse_xml(p)[0].get("type") == "rectangle"


# -- fuzzing the scene loader (as tests/test_config.py fuzzes the config loader) -----
_scalars = st.one_of(
    st.none(), st.booleans(), st.integers(-(2**40), 2**40), st.floats(allow_nan=True), st.text(max_size=8)
)
_values = st.recursive(
    _scalars,
    lambda c: st.one_of(st.lists(c, max_size=4), st.dictionaries(st.text(max_size=6), c, max_size=4)),
    max_leaves=10,
)
_SCENE_KEYS = ["name", "camera", "shapes", "materials", "integrator", "bogus"]
_SHAPE = st.fixed_dictionaries(
    {"type": st.sampled_from(["rectangle", "cube", "mesh", "sphere"])},
    optional={"material": _values, "to_world": _values, "file": _values, "emitter": _values, "flip_normals": _values},
)
_CAMERA = st.fixed_dictionaries(
    {},
    optional={
        "origin": _values,
        "target": _values,
        "fov": _values,
        "up": _values,
        "resolution": _values,
        "fov_axis": _values,
    },
)


def _ok_or_scene_error(fn):
    try:
        fn()
    except SceneError as exc:
        assert "\n" not in str(exc)


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.dictionaries(st.sampled_from(_SCENE_KEYS), _values, max_size=6), _CAMERA, st.lists(_SHAPE, max_size=3))
def test_fuzz_scene_structures(tmp_path_factory, data, camera, shapes):
    """Any structure is a Scene or one SceneError line (never another exception)."""
    base = tmp_path_factory.getbasetemp()
    _ok_or_scene_error(lambda: parse_scene(data, "fuzz.yaml", base))
    _ok_or_scene_error(lambda: parse_scene({"camera": camera, "shapes": shapes}, "fuzz.yaml", base))


_GOOD_SCENE = (BUILTIN_DIR / "cornell-box.yaml").read_text()


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    st.integers(0, len(_GOOD_SCENE) - 1),
    st.sampled_from(["", ":", "-", "{", "]", " ", "x", "\n  ", "'", "0", "&a", "*a", "!!binary"]),
)
def test_fuzz_mutations_of_good_scene(tmp_path, pos, ins):
    """One-character edits of a built-in scene file: a Scene or one SceneError line."""
    p = tmp_path / "m.yaml"
    p.write_text(_GOOD_SCENE[:pos] + ins + _GOOD_SCENE[pos + 1 :])
    _ok_or_scene_error(lambda: load_scene(str(p)))


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.binary(max_size=300))
def test_fuzz_scene_bytes(tmp_path, data):
    """Arbitrary bytes as a scene file, and as a mesh file: one UserError line at most."""
    p = tmp_path / "b.yaml"
    p.write_bytes(data)
    _ok_or_scene_error(lambda: load_scene(str(p)))
    for ext in (".obj", ".ply"):
        m = tmp_path / f"m{ext}"
        m.write_bytes(data)
        try:
            load_scene(str(_scene_with_mesh(tmp_path, m)))
        except UserError as exc:
            assert "\n" not in str(exc)


# -- the corpus: the hostile inputs are in tests/bad_configs (run by test_config.py) ---
HOSTILE_CASES = {
    "yaml_alias_bomb.yaml": "9 anchors x 9 aliases in a config",
    "yaml_deep_nesting.yaml": "a config nested 50,000 levels deep",
    "yaml_too_many_nodes.yaml": "more nodes than the node limit",
    "resolution_2000000.yaml": "a run whose memory estimate is over the machine's",
    "scene_alias_bomb.yaml": "an alias bomb in a scene file",
    "scene_xml_entity_bomb.yaml": "XML entity expansion",
    "scene_xml_external_entity.yaml": "an XML external entity",
    "scene_mesh_too_many_triangles.yaml": "a mesh over the triangle limit",
    "scene_texture_too_large.yaml": "a PNG texture over the texel limit",
    "scene_texture_exr_too_large.yaml": "an EXR texture over the texel limit",
    "scene_mesh_nan_vertex.yaml": "NaN/Inf vertices",
    "scene_mesh_index_out_of_range.yaml": "out-of-range indices",
    "scene_mesh_not_a_mesh.yaml": "a mesh that is not a mesh",
    "scene_mesh_empty.yaml": "an empty mesh",
    "scene_symlink_loop.yaml": "a scene file that is a symlink loop",
    "scene_mesh_symlink_loop.yaml": "a mesh file that is a symlink loop",
    "scene_dev_zero.yaml": "/dev/zero as the scene file",
    "scene_mesh_dev_zero.yaml": "/dev/zero as the mesh file",
    "scene_texture_dev_zero.yaml": "/dev/zero as the texture",
    "scene_texture_truncated.yaml": "a truncated PNG texture",
}


@pytest.mark.parametrize("name", sorted(HOSTILE_CASES))
def test_corpus_holds_the_hostile_cases(name):
    """Each case is a corpus file with its expected message (tests/test_config.py's
    test_bad_config runs it: one line naming the file, exit 2, nothing written).  The
    40 MB config is made by test_oversized_config_is_not_read instead (a 40 MB file in
    the repository would be the only thing in it bigger than the limit it tests)."""
    p = ROOT / "tests" / "bad_configs" / name
    assert p.is_file(), HOSTILE_CASES[name]
    assert p.read_text().startswith("# expect: ")
    if "symlink_loop" in name:  # the loop itself is committed (git keeps symlinks)
        target = {
            "scene_symlink_loop.yaml": "scenes/loop.yaml",
            "scene_mesh_symlink_loop.yaml": "scenes/meshes/loop.obj",
        }[name]
        loop = p.parent / target
        assert loop.is_symlink() and os.readlink(loop) == loop.name


# -- fuzzing the Mitsuba XML import (scene files in XML go through the same loader) ---
_GOOD_XML = (ROOT / "tests" / "data" / "xml" / "textured-ggx-thinlens-envmap.xml").read_text()


@pytest.fixture(scope="module")
def xml_assets(tmp_path_factory):
    """The test XML's texture and envmap (small, seeded), in a folder the fuzzed files share."""
    from PIL import Image as PILImage

    from harness.images import write_exr

    d = tmp_path_factory.mktemp("xml-fuzz")
    rng = np.random.default_rng(5)
    PILImage.fromarray((rng.random((8, 8, 3)) * 255).astype(np.uint8)).save(d / "tex.png")
    write_exr(d / "sky.exr", rng.random((16, 32, 3)).astype(np.float32))
    (d / "good.xml").write_text(_GOOD_XML)
    load_scene(str(d / "good.xml"))  # the unmutated file is a scene
    return d


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    st.integers(0, len(_GOOD_XML) - 1),
    st.integers(0, 3),
    st.sampled_from(
        [
            "",
            "<",
            ">",
            '"',
            "&",
            "&x;",
            "<!DOCTYPE s>",
            "/",
            "=",
            " ",
            "0",
            "-1",
            "nan",
            "1e309",
            "inf",
            '<shape type="obj"/>',
            "\x00",
        ]
    ),
)
def test_fuzz_mutations_of_good_xml_scene(xml_assets, pos, cut, ins):
    """Edits of the Mitsuba XML test scene (replace 0-3 characters): a Scene or one
    SceneError line, never another exception."""
    p = xml_assets / f"m{os.getpid()}.xml"
    p.write_text(_GOOD_XML[:pos] + ins + _GOOD_XML[pos + cut :])
    _ok_or_scene_error(lambda: load_scene(str(p)))


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.binary(max_size=300))
def test_fuzz_xml_scene_bytes(xml_assets, data):
    """Arbitrary bytes as an XML scene file: a Scene or one SceneError line."""
    p = xml_assets / "b.xml"
    p.write_bytes(data)
    _ok_or_scene_error(lambda: load_scene(str(p)))


@pytest.mark.timeout(60)
@pytest.mark.parametrize("name", ["yaml_alias_bomb", "yaml_deep_nesting", "yaml_too_many_nodes"])
def test_cli_refuses_yaml_limits_before_heavy_imports(name, tmp_path):
    """``samplerbench run`` checks a config's size and YAML limits with only PyYAML
    imported: numpy, pydantic and the samplers (most of a refusal's ~1 s CPU before)
    are never imported, so the refusal costs a bare interpreter's start-up."""
    import subprocess
    import sys

    code = (
        "import sys; from harness.cli import main; "
        f"rc = main(['run', {str(ROOT / 'tests' / 'bad_configs' / (name + '.yaml'))!r}, '--out', "
        f"{str(tmp_path / 'out')!r}, '--no-report']); "
        "print(rc, sorted(m for m in ('numpy', 'pydantic', 'samplers', 'harness.config') if m in sys.modules))"
    )
    r = subprocess.run(
        [sys.executable, "-c", code],
        cwd=ROOT,
        capture_output=True,
        text=True,
        env=dict(os.environ, PYTHONPATH=str(ROOT)),
    )
    assert r.stdout.strip() == "2 []", (r.stdout, r.stderr)
    assert len(r.stderr.strip().splitlines()) == 1 and "YAML" in r.stderr
    assert not (tmp_path / "out").exists()
