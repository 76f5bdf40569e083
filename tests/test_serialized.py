"""Mitsuba ``.serialized`` meshes: our reader against Mitsuba's own ``serialized`` plugin.

The files are written here from the format Mitsuba documents (``_write``); Mitsuba 3
reads each back and its vertex and index buffers must equal ours, so both renderers
get the same triangles (they already agree on a given mesh: tests/test_scene_features).
"""

from __future__ import annotations

import struct
import zlib

import numpy as np
import pytest

from harness import SceneError
from harness.scenes.serialized import read_serialized


def _write(path, meshes, version=4, double=False):
    """Write ``meshes`` [(vertices, faces, uv or None, normals or None)] as a .serialized file."""
    real = "<f8" if double else "<f4"
    out, offsets = b"", []
    for i, (v, f, uv, n) in enumerate(meshes):
        flags = (0x2000 if double else 0x1000) | (0x0001 if n is not None else 0) | (0x0002 if uv is not None else 0)
        body = struct.pack("<I", flags)
        if version == 4:
            body += f"mesh{i}".encode() + b"\0"
        body += struct.pack("<QQ", len(v), len(f)) + np.asarray(v, real).tobytes()
        if n is not None:
            body += np.asarray(n, real).tobytes()
        if uv is not None:
            body += np.asarray(uv, real).tobytes()
        body += np.asarray(f, "<u4").tobytes()
        offsets.append(len(out))
        out += struct.pack("<HH", 0x041C, version) + zlib.compress(body)
    out += b"".join(struct.pack("<Q" if version == 4 else "<I", o) for o in offsets)
    path.write_bytes(out + struct.pack("<I", len(meshes)))
    return path


def _meshes(rng):
    tet = (
        rng.random((4, 3)),
        np.array([[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]]),
        rng.random((4, 2)),
        rng.normal(size=(4, 3)),
    )
    quad = (rng.random((4, 3)) + 2, np.array([[0, 1, 2], [0, 2, 3]]), None, None)
    return [tet, quad]


@pytest.mark.parametrize("version, double", [(4, False), (4, True), (3, False)])
def test_reader_round_trip(tmp_path, rng, version, double):
    ms = _meshes(rng)
    p = _write(tmp_path / "m.serialized", ms, version, double)
    for i, (v, f, uv, _) in enumerate(ms):
        gv, gf, guv = read_serialized(p, i)
        tol = 0 if double else 1e-7
        np.testing.assert_allclose(gv, v, atol=tol)
        np.testing.assert_array_equal(gf, f)
        assert (guv is None) == (uv is None)
        if uv is not None:
            np.testing.assert_allclose(guv, uv, atol=tol)


@pytest.mark.mitsuba
def test_equals_mitsubas_serialized_plugin(tmp_path, rng):
    mi = pytest.importorskip("mitsuba")
    from harness.renderers.mitsuba import load_mitsuba

    load_mitsuba("scalar_rgb")
    p = _write(tmp_path / "m.serialized", _meshes(rng))
    for i in range(2):
        ours_v, ours_f, ours_uv = read_serialized(p, i)
        m = mi.load_dict({"type": "serialized", "filename": str(p), "shape_index": i})
        params = mi.traverse(m)
        np.testing.assert_array_equal(np.array(params["vertex_positions"]).reshape(-1, 3), ours_v.astype(np.float32))
        np.testing.assert_array_equal(np.array(params["faces"]).reshape(-1, 3), ours_f)
        if ours_uv is not None:
            np.testing.assert_array_equal(
                np.array(params["vertex_texcoords"]).reshape(-1, 2), ours_uv.astype(np.float32)
            )


def test_xml_and_yaml_scenes_load_serialized_meshes(tmp_path, rng):
    from harness.scenes import load_scene

    ms = _meshes(rng)
    _write(tmp_path / "m.serialized", ms)
    (tmp_path / "s.xml").write_text(
        '<scene version="3.0.0"><sensor type="perspective"><transform name="to_world">'
        '<lookat origin="0, 0, 6" target="1, 1, 1" up="0, 1, 0"/></transform></sensor>'
        '<shape type="serialized"><string name="filename" value="m.serialized"/>'
        '<integer name="shape_index" value="1"/><boolean name="face_normals" value="true"/>'
        '<transform name="to_world"><translate x="1"/></transform>'
        '<emitter type="area"><rgb name="radiance" value="1, 1, 1"/></emitter></shape></scene>'
    )
    sc = load_scene(tmp_path / "s.xml", resolution=8)
    np.testing.assert_allclose(sc.shapes[0].vertices, ms[1][0] + [1, 0, 0], rtol=1e-6)
    (tmp_path / "s.yaml").write_text(
        "camera: {origin: [0, 0, 6], target: [0, 0, 0], fov: 40}\n"
        "shapes: [{type: mesh, file: m.serialized, material: {type: diffuse}, emitter: {radiance: 1}}]\n"
    )
    np.testing.assert_allclose(load_scene(tmp_path / "s.yaml").shapes[0].vertices, ms[0][0], rtol=1e-6)


@pytest.mark.parametrize(
    "damage, text",
    [
        (lambda b: b[:40], "truncated"),
        (lambda b: b"\x1d\x04" + b[2:], "not a Mitsuba serialized file"),
        (lambda b: b[:4] + b"\x00" * 8 + b[12:], "corrupt compressed data"),
    ],
)
def test_bad_files_are_one_line_errors(tmp_path, rng, damage, text):
    p = _write(tmp_path / "m.serialized", _meshes(rng))
    p.write_bytes(damage(p.read_bytes()))
    with pytest.raises(SceneError) as ei:
        read_serialized(p, 0)
    assert text in str(ei.value) and "\n" not in str(ei.value) and str(p) in str(ei.value)
    with pytest.raises(SceneError, match="out of range"):
        read_serialized(_write(tmp_path / "ok.serialized", _meshes(rng)), 2)


def test_declared_counts_over_the_limit_are_refused_before_reading(tmp_path):
    # a tiny file declaring 2^40 triangles: refused from the header (nothing inflated)
    body = struct.pack("<I", 0x1000) + b"x\0" + struct.pack("<QQ", 3, 1 << 40)
    p = tmp_path / "big.serialized"
    p.write_bytes(struct.pack("<HH", 0x041C, 4) + zlib.compress(body) + struct.pack("<QI", 0, 1))
    with pytest.raises(SceneError, match="over the limit"):
        read_serialized(p)
