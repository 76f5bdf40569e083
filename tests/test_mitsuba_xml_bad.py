"""Bad Mitsuba XML input: every refusal is one line naming ``file:line`` (the including
file's for an ``<include>``), before Mitsuba's parser reads anything it should not."""

from __future__ import annotations

import os
import warnings
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from harness import SceneError
from harness.scenes import load_scene

CBOX = Path(__file__).parent / "data" / "xml" / "cbox-like"
HEAD = '<scene version="3.0.0">\n'


def _refusal(path) -> str:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(SceneError) as ei:
            load_scene(str(path))
    msg = str(ei.value)
    assert "\n" not in msg, msg
    return msg


def _write(p: Path, text: str) -> Path:
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(text)
    return p


def test_include_cycle_names_the_including_file_and_line(tmp_path):
    a = _write(tmp_path / "a.xml", HEAD + '<include filename="sub/b.xml"/>\n</scene>')
    b = _write(tmp_path / "sub" / "b.xml", HEAD + '\n<include filename="c.xml"/>\n</scene>')
    _write(tmp_path / "sub" / "c.xml", HEAD + '<include filename="b.xml"/>\n</scene>')
    msg = _refusal(a)
    assert msg.startswith(f"{b.parent / 'c.xml'}:2: <include> cycle"), msg
    assert "b.xml -> c.xml -> b.xml" in msg


def test_missing_include_names_the_including_file_and_line(tmp_path):
    a = _write(tmp_path / "a.xml", HEAD + '<include filename="inc/x.xml"/>\n</scene>')
    _write(tmp_path / "inc" / "x.xml", HEAD + '\n\n<include filename="nothere.xml"/>\n</scene>')
    msg = _refusal(a)
    assert msg.startswith(f"{tmp_path / 'inc' / 'x.xml'}:4: <include>: included file 'nothere.xml' not found"), msg


@pytest.mark.parametrize("kind", ["dtd", "entity", "oversized", "symlink-loop", "device", "folder", "syntax"])
def test_bad_included_files_are_refused_before_mitsuba_reads_them(tmp_path, kind):
    from harness.scenes import limits

    a = _write(tmp_path / "a.xml", HEAD + '  <include filename="inc.xml"/>\n</scene>')
    inc = tmp_path / "inc.xml"
    if kind == "dtd":
        inc.write_text('<?xml version="1.0"?><!DOCTYPE scene [<!ENTITY a "aaaa">]><scene version="3.0.0">&a;</scene>')
    elif kind == "entity":
        inc.write_text(
            '<?xml version="1.0"?><!DOCTYPE s [<!ENTITY x SYSTEM "file:///etc/passwd">]>'
            '<scene version="3.0.0">&x;</scene>'
        )
    elif kind == "oversized":
        with open(inc, "wb") as fh:
            fh.truncate(limits.MAX_XML_BYTES + 1)  # sparse: no disk use
    elif kind == "symlink-loop":
        os.symlink("inc.xml", inc)
    elif kind == "device":
        os.symlink("/dev/zero", inc)
    elif kind == "folder":
        inc.mkdir()
    else:
        inc.write_text('<scene version="3.0.0"><shape type="obj"')
    msg = _refusal(a)
    assert msg.startswith((f"{a}:2:", f"{inc}")), msg


def test_too_deep_includes_are_refused(tmp_path):
    for i in range(20):
        _write(tmp_path / f"f{i}.xml", HEAD + f'<include filename="f{i + 1}.xml"/>\n</scene>')
    _write(tmp_path / "f20.xml", HEAD + "</scene>")
    msg = _refusal(tmp_path / "f0.xml")
    assert "nested deeper than 15" in msg


def test_unknown_plugin_in_an_included_file_names_that_file(tmp_path):
    a = _write(tmp_path / "a.xml", HEAD + '<include filename="m.xml"/>\n</scene>')
    m = _write(tmp_path / "m.xml", HEAD + '\n<bsdf type="principled" id="p"/>\n</scene>')
    msg = _refusal(a)
    assert msg.startswith(f"{m}:3: <bsdf type='principled' id='p'>: unsupported Mitsuba plugin 'principled'"), msg


def test_missing_mesh_and_undefined_parameter(tmp_path):
    sensor = '<sensor type="perspective"><float name="fov" value="40"/></sensor>\n'
    a = _write(
        tmp_path / "a.xml",
        HEAD + sensor + '<shape type="obj">\n<string name="filename" value="no.obj"/>'
        '<emitter type="area"/></shape>\n</scene>',
    )
    msg = _refusal(a)
    assert msg.startswith(f"{a}:3:") and "mesh file not found" in msg, msg
    b = _write(tmp_path / "b.xml", HEAD + sensor + '<bsdf type="$what" id="x"/>\n</scene>')
    msg = _refusal(b)
    assert msg.startswith(f"{b}:3:") and "$what" in msg, msg


_FRAGMENT = (CBOX / "fragments" / "shapes.xml").read_text()


@pytest.fixture(scope="module")
def cbox_copy(tmp_path_factory):
    """A copy of the cbox-like scene (its includes and mesh folder), whose fragment the fuzzer edits."""
    import shutil

    d = tmp_path_factory.mktemp("xml-include-fuzz")
    shutil.copytree(CBOX, d / "cbox-like")
    shutil.copytree(CBOX.parent / "common", d / "common")
    return d / "cbox-like"


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    st.integers(0, len(_FRAGMENT) - 1),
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
            "$",
            "$res",
            "0",
            "-1",
            "nan",
            '<include filename="shapes.xml"/>',
            '<include filename="../scene.xml"/>',
            '<ref id="nothing"/>',
            "\x00",
        ]
    ),
)
def test_fuzz_edits_of_an_included_file(cbox_copy, pos, cut, ins):
    """Edits of an included fragment (replace 0-3 characters, or insert an include of
    itself or of the including scene): a Scene or one SceneError line, nothing else."""
    (cbox_copy / "fragments" / "shapes.xml").write_text(_FRAGMENT[:pos] + ins + _FRAGMENT[pos + cut :])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            load_scene(str(cbox_copy / "scene.xml"))
        except SceneError as exc:
            assert "\n" not in str(exc)


def test_oversized_mesh_and_texture_named_by_the_xml_line(tmp_path):
    # the mesh and texture limits hold for XML scenes: a PLY header declaring more
    # faces than the triangle limit and a PNG over the texel limit are refused before
    # they are parsed, at the line of the shape that names them
    from harness.scenes import limits
    from harness.scenes.loader import MAX_TEXELS

    (tmp_path / "big.ply").write_bytes(
        b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n"
        b"property float y\nproperty float z\n"
        + f"element face {limits.MAX_TRIANGLES + 1}\n".encode()
        + b"property list uchar int vertex_indices\nend_header\n"
    )
    sensor = '<sensor type="perspective"><float name="fov" value="40"/></sensor>\n'
    a = _write(
        tmp_path / "a.xml",
        HEAD + sensor + '<shape type="ply">\n<string name="filename" value="big.ply"/>'
        '<emitter type="area"/></shape>\n</scene>',
    )
    msg = _refusal(a)
    assert msg.startswith(f"{a}:3:") and "over the limit" in msg, msg
    # a PNG whose header declares more texels than the limit (the pixels are never read)
    import struct
    import zlib

    w, h = MAX_TEXELS, 2
    ihdr = struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0)
    chunk = b"IHDR" + ihdr
    png = b"\x89PNG\r\n\x1a\n" + struct.pack(">I", len(ihdr)) + chunk + struct.pack(">I", zlib.crc32(chunk))
    (tmp_path / "big.png").write_bytes(png)
    b = _write(
        tmp_path / "b.xml",
        HEAD + sensor + '<shape type="rectangle">\n<bsdf type="diffuse">'
        '<texture type="bitmap" name="reflectance"><string name="filename" value="big.png"/></texture>'
        '</bsdf><emitter type="area"/></shape>\n</scene>',
    )
    msg = _refusal(b)
    assert msg.startswith(f"{b}:3:") and "too large" in msg, msg


def test_spectrum_file_is_checked_before_mitsubas_parser_reads_it(tmp_path):
    # Mitsuba's parser opens a <spectrum filename=...> itself: a device there is refused first
    os.symlink("/dev/zero", tmp_path / "zero.spd")
    a = _write(
        tmp_path / "a.xml",
        HEAD + '<emitter type="constant">\n<spectrum name="radiance" filename="zero.spd"/></emitter>\n</scene>',
    )
    msg = _refusal(a)
    assert msg.startswith(f"{a}:3: spectrum") and "not a regular file" in msg, msg


def test_blackbody_is_refused_as_mitsubas_rgb_variants_refuse_it(tmp_path):
    # Mitsuba's RGB variants load a blackbody spectrum but refuse to render it
    # ("Not implemented for non-spectral modes"): the converter says so at once
    a = _write(
        tmp_path / "a.xml",
        HEAD + '<sensor type="perspective"/>\n<emitter type="constant">'
        '<spectrum type="blackbody" name="radiance"><float name="temperature" value="3000"/></spectrum>'
        "</emitter>\n</scene>",
    )
    msg = _refusal(a)
    assert msg.startswith(f"{a}:3: <emitter type='constant'>") and "blackbody" in msg, msg
