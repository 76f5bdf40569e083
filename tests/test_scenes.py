"""Scene spec: built-in scenes, primitives, mesh files, overrides, hashing, bad input."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from harness import SceneError
from harness.scenes import Checkerboard, Diffuse, builtin_names, load_scene, parse_scene

DATA = Path(__file__).parent / "data"

MINIMAL = {
    "camera": {"origin": [0, 0, 3], "target": [0, 0, 0], "fov": 40},
    "shapes": [{"type": "rectangle", "material": {"type": "diffuse", "albedo": 0.5}, "emitter": {"radiance": 1.0}}],
}


def _write(tmp_path, data, name="scene.yaml") -> Path:
    p = tmp_path / name
    p.write_text(yaml.safe_dump(data))
    return p


def _copy(d):
    return yaml.safe_load(yaml.safe_dump(d))


BUILTINS = [
    "checker-plane",
    "cornell-box",
    "dof",
    "env-glossy",
    "glass",
    "material-preview",
    "soft-shadow",
    "veach-mis",
]


def test_builtin_names():
    assert builtin_names() == BUILTINS


@pytest.mark.parametrize("name", BUILTINS)
def test_builtin_scenes_load(name):
    s = load_scene(name)
    assert s.name == name and s.source == f"builtin:{name}"
    assert s.emitters or s.environment is not None, "every built-in scene has an emitter"
    for sh in s.shapes:
        assert sh.vertices.dtype == np.float32 and sh.vertices.shape[1] == 3
        assert sh.faces.dtype == np.int32 and sh.faces.shape[1] == 3
        assert sh.uv is None or (sh.uv.dtype == np.float32 and sh.uv.shape == (len(sh.vertices), 2))
        assert np.isfinite(sh.face_normals).all()


def test_rectangle_primitive_matches_mitsuba_convention():
    # Mitsuba's rectangle: [-1,1]^2 at z=0, normal +z, uv = (p + 1) / 2; area 4
    s = parse_scene(MINIMAL, "t.yaml", Path("."))
    sh = s.shapes[0]
    np.testing.assert_array_equal(sh.face_normals, [[0, 0, 1], [0, 0, 1]])
    assert sh.area == 4.0
    np.testing.assert_array_equal(sh.uv, (sh.vertices[:, :2] + 1) / 2)


def test_cube_primitive_is_closed_with_outward_normals():
    d = _copy(MINIMAL)
    d["shapes"][0]["type"] = "cube"
    sh = parse_scene(d, "t.yaml", Path(".")).shapes[0]
    assert len(sh.faces) == 12 and sh.area == pytest.approx(24.0)
    centers = sh.vertices[sh.faces].mean(axis=1)
    # outward: the face normal points away from the cube's center (the origin)
    assert (np.einsum("ij,ij->i", centers, sh.face_normals) > 0).all()
    # closed: the vector area of a closed surface is zero
    v = sh.vertices[sh.faces].astype(np.float64)
    assert np.abs(np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]).sum(axis=0)).max() < 1e-12


def test_transform_order_and_negative_determinant():
    d = _copy(MINIMAL)
    # scale first, then rotate +90 deg about x (normal +z -> -y), then translate
    d["shapes"][0]["to_world"] = [
        {"scale": [2, 1, 1]},
        {"rotate": {"axis": [1, 0, 0], "angle": 90}},
        {"translate": [0, 5, 0]},
    ]
    sh = parse_scene(d, "t.yaml", Path(".")).shapes[0]
    np.testing.assert_allclose(sh.face_normals, [[0, -1, 0]] * 2, atol=1e-7)
    np.testing.assert_allclose(sh.vertices.min(axis=0), [-2, 5, -1], atol=1e-6)
    # a mirror keeps the transformed normal (Mitsuba's rectangle uses the inverse
    # transpose on its normal): z -> -z flips the normal, x -> -x does not
    d["shapes"][0]["to_world"] = [{"scale": [-1, 1, 1]}]
    np.testing.assert_allclose(parse_scene(d, "t", Path(".")).shapes[0].face_normals, [[0, 0, 1]] * 2)
    d["shapes"][0]["to_world"] = [{"scale": [1, 1, -1]}]
    np.testing.assert_allclose(parse_scene(d, "t", Path(".")).shapes[0].face_normals, [[0, 0, -1]] * 2)
    d["shapes"][0]["to_world"] = None
    d["shapes"][0]["flip_normals"] = True
    np.testing.assert_allclose(parse_scene(d, "t", Path(".")).shapes[0].face_normals, [[0, 0, -1]] * 2)


def test_mesh_files_obj_and_ply():
    s = load_scene(DATA / "mesh_scene.yaml")
    tet, quad = s.shapes
    # OBJ: 4 vertices moved by translate(0,0,-1); uv read from vt
    assert tet.vertices.shape == (4, 3) and tet.faces.shape == (4, 3)
    np.testing.assert_allclose(tet.vertices[:, 2].min(), -1.0)
    assert tet.uv is not None and tet.uv.shape == (4, 2)
    assert isinstance(tet.material, Checkerboard) and tet.material.uv_scale == (2.0, 2.0)
    # outward normals of the OBJ's counter-clockwise winding: the slanted face is (1,1,1)/sqrt3
    np.testing.assert_allclose(tet.face_normals[3], np.full(3, 3**-0.5), rtol=1e-6)
    # PLY: flip_normals turns +z into -z; emitter radiance read per channel
    np.testing.assert_allclose(quad.face_normals, [[0, 0, -1]] * 2, atol=1e-7)
    np.testing.assert_array_equal(quad.emitter, [1, 2, 3])
    assert quad.uv is None and isinstance(quad.material, Diffuse)


def test_degenerate_triangles_dropped_at_float32(tmp_path):
    # the second triangle has area 1e-12 in float64 but 2 + 1e-12 rounds to 2 in float32:
    # both renderers get float32 vertices, where it is a zero-area sliver (NaN normal)
    (tmp_path / "m.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nv 2 2.000000000001 0\nf 1 2 3\nf 1 4 5\n")
    data = _copy(MINIMAL)
    data["shapes"].append({"type": "mesh", "file": "m.obj", "material": {"type": "diffuse", "albedo": 0.5}})
    shape = load_scene(_write(tmp_path, data)).shapes[1]
    assert shape.faces.shape == (1, 3)
    assert np.isfinite(shape.face_normals).all()


def test_overrides():
    s = load_scene("cornell-box", resolution=(64, 48), max_depth=3, rr_depth=2)
    assert (s.camera.width, s.camera.height) == (64, 48)
    assert (s.integrator.max_depth, s.integrator.rr_depth) == (3, 2)
    assert load_scene("cornell-box", resolution=32).camera.width == 32


def test_content_hash():
    a = load_scene("cornell-box")
    assert a.content_hash() == load_scene("cornell-box").content_hash()
    assert a.content_hash() != load_scene("cornell-box", resolution=128).content_hash()
    assert a.content_hash() != load_scene("cornell-box", max_depth=3).content_hash()
    b = load_scene("cornell-box")
    b.shapes[0].vertices[0, 0] += 1e-3
    assert a.content_hash() != b.content_hash()
    d = a.to_dict(arrays=False)
    assert d["camera"]["fov"] == pytest.approx(39.3077) and len(d["shapes"]) == 8
    # the full dict (with mesh arrays) is JSON-serializable and carries the exact arrays
    import json

    full = json.loads(json.dumps(a.to_dict()))
    np.testing.assert_array_equal(np.asarray(full["shapes"][0]["vertices"], np.float32), a.shapes[0].vertices)


def test_fov_axis():
    # Mitsuba: fov along y converts to x via tan(x/2) = tan(y/2) * aspect
    s = load_scene("cornell-box", resolution=(200, 100))
    assert s.camera.fov_axis == "smaller"  # the smaller side is y here
    assert s.camera.x_fov() == pytest.approx(np.degrees(2 * np.arctan(np.tan(np.radians(39.3077 / 2)) * 2)))
    assert load_scene("cornell-box", resolution=(100, 200)).camera.x_fov() == pytest.approx(39.3077)


def test_checkerboard_semantics():
    # Mitsuba 3.9 checkerboard.cpp: color0 where frac(u)>.5 and frac(v)>.5 agree
    c = Checkerboard((1, 0, 0), (0, 1, 0), (2.0, 2.0))
    uv = np.array([[0.1, 0.1], [0.3, 0.1], [0.3, 0.3], [0.6, 0.1]], np.float32)
    np.testing.assert_array_equal(c.eval(uv), [[1, 0, 0], [0, 1, 0], [1, 0, 0], [1, 0, 0]])


# -- bad input: one-line SceneError naming file and key --------------------------------
@pytest.mark.parametrize(
    "mutate, key, text",
    [
        (lambda d: d["shapes"][0].update(type="mesh", file="missing.obj"), "shapes[0].file", "not found"),
        (
            lambda d: d["shapes"][0].update(material={"type": "glass"}),
            "shapes[0].material.type",
            "unknown material type",
        ),
        (lambda d: d["camera"].update(resolution=[0, 10]), "camera.resolution[0]", ">= 1"),
        (lambda d: d["camera"].update(resolution=[-4, 10]), "camera.resolution[0]", ">= 1"),
        (lambda d: d["shapes"][0].pop("emitter"), "shapes", "no emitter"),
        (lambda d: d["shapes"][0].update(emitter={"radiance": 0}), "shapes", "no emitter"),
        (lambda d: d["shapes"][0].update(material="nope"), "shapes[0].material", "unknown material"),
        (lambda d: d["shapes"][0].update(type="torus"), "shapes[0].type", "unknown shape type"),
        # bad input: NaN / negative parameters, alpha <= 0, IOR <= 0, textures
        (
            lambda d: d["shapes"][0].update(material={"type": "roughconductor", "alpha": 0}),
            "shapes[0].material.alpha",
            "must be positive",
        ),
        (
            lambda d: d["shapes"][0].update(material={"type": "roughconductor", "alpha": -0.1}),
            "shapes[0].material.alpha",
            "must be positive",
        ),
        (
            lambda d: d["shapes"][0].update(material={"type": "roughconductor", "alpha": float("nan")}),
            "shapes[0].material.alpha",
            "finite",
        ),
        (
            lambda d: d["shapes"][0].update(material={"type": "conductor", "eta": [0.2, -1, 0.3]}),
            "shapes[0].material.eta[1]",
            "non-negative",
        ),
        (
            lambda d: d["shapes"][0].update(material={"type": "dielectric", "int_ior": 0}),
            "shapes[0].material.int_ior",
            "must be positive",
        ),
        (
            lambda d: d["shapes"][0].update(material={"type": "dielectric", "ext_ior": -1.0}),
            "shapes[0].material.ext_ior",
            "must be positive",
        ),
        (
            lambda d: d["shapes"][0].update(material={"type": "bitmap", "file": "nope.png"}),
            "shapes[0].material.file",
            "file not found",
        ),
        (
            lambda d: d["shapes"][0].update(material={"type": "bitmap", "file": "tex.bmp"}),
            "shapes[0].material.file",
            "file not found",
        ),
        (lambda d: d.update(emitters=[{"type": "envmap", "file": "sky.exr"}]), "emitters[0].file", "file not found"),
        (
            lambda d: d.update(emitters=[{"type": "point", "position": [0, 1, 0], "intensity": -1}]),
            "emitters[0].intensity[0]",
            "non-negative",
        ),
        (lambda d: d.update(emitters=[{"type": "photon_beam"}]), "emitters[0].type", "unknown emitter type"),
        (lambda d: d["camera"].update(type="thinlens"), "camera.aperture_radius", "missing"),
        (
            lambda d: d["camera"].update(type="thinlens", aperture_radius=0.1, focus_distance=float("nan")),
            "camera.focus_distance",
            "finite",
        ),
        (lambda d: d["camera"].update(aperture_radius=0.1), "camera.aperture_radius", "only a thinlens"),
        (lambda d: d["camera"].update(fov_axis="z"), "camera.fov_axis", "unknown fov axis"),
        (lambda d: d["camera"].update(fov=180), "camera.fov", "(0, 180)"),
        (lambda d: d["camera"].pop("origin"), "camera.origin", "missing"),
        (lambda d: d.update(integrator={"max_depth": 0}), "integrator.max_depth", "got 0"),
        (lambda d: d.update(integrator={"rr_depth": 0}), "integrator.rr_depth", ">= 1"),
        (lambda d: d.update(integrator={"maxdepth": 3}), "integrator.maxdepth", "unknown key"),
        (
            lambda d: d["shapes"][0].update(material={"type": "diffuse", "albedo": 1.5}),
            "shapes[0].material.albedo[0]",
            "[0.0, 1.0]",
        ),
        (
            lambda d: d["shapes"][0].update(to_world=[{"shear": 1}]),
            "shapes[0].to_world[0].shear",
            "unknown transform step",
        ),
    ],
)
def test_bad_scene_files(tmp_path, mutate, key, text):
    d = _copy(MINIMAL)
    mutate(d)
    p = _write(tmp_path, d)
    with pytest.raises(SceneError) as ei:
        load_scene(p)
    msg = str(ei.value)
    assert "\n" not in msg
    assert msg.startswith(f"{p}: {key}: "), msg
    assert text in msg


def test_unknown_scene_name_and_bad_yaml(tmp_path):
    with pytest.raises(SceneError, match="cornell-box"):
        load_scene("no-such-scene")
    p = tmp_path / "broken.yaml"
    p.write_text("camera: [1, 2\nshapes: x\n")
    with pytest.raises(SceneError, match=r"broken.yaml:\d+: invalid YAML"):
        load_scene(p)


def test_bad_override():
    with pytest.raises(SceneError, match="resolution"):
        load_scene("cornell-box", resolution=(0, 4))


def test_cli_bad_scene_exits_2(tmp_path):
    d = _copy(MINIMAL)
    d["shapes"][0].pop("emitter")
    p = _write(tmp_path, d)
    r = subprocess.run(
        [sys.executable, "-m", "harness.cli", "render", "--scene", str(p), "-o", str(tmp_path / "x.exr")],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "shapes" in lines[0] and str(p) in lines[0]
    assert not (tmp_path / "x.exr").exists()


# -- agreement with Mitsuba's own cornell_box() -------------------------------------
@pytest.mark.mitsuba
def test_cornell_box_matches_mitsuba():
    mi = pytest.importorskip("mitsuba")
    mi.set_variant("scalar_rgb")
    ref = mi.cornell_box()
    s = load_scene("cornell-box")
    by_name = {sh.name: sh for sh in s.shapes}
    assert set(by_name) == {k for k, v in ref.items() if isinstance(v, dict) and "to_world" in v} - {"sensor"}
    # float32 vertices from our float64 transforms vs Mitsuba's float32 matrices: ~1e-7
    for name, sh in by_name.items():
        m = np.array(ref[name]["to_world"].matrix, dtype=np.float64)
        prim = {"rectangle": np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], float), "cube": None}[
            ref[name]["type"]
        ]
        if prim is None:
            prim = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
            ours = np.unique(np.round(sh.vertices, 5), axis=0)
            theirs = np.unique(np.round(prim @ m[:3, :3].T + m[:3, 3], 5), axis=0)
            np.testing.assert_allclose(ours, theirs, atol=2e-5)
        else:
            np.testing.assert_allclose(sh.vertices, prim @ m[:3, :3].T + m[:3, 3], atol=1e-6)
            # normal from the winding = Mitsuba's inverse-transpose normal
            n = np.linalg.inv(m[:3, :3]).T @ [0, 0, 1]
            np.testing.assert_allclose(sh.face_normals[0], n / np.linalg.norm(n), atol=1e-6)
        bsdf = ref[name]["bsdf"]["id"]
        np.testing.assert_allclose(sh.material.albedo, ref[bsdf]["reflectance"]["value"], rtol=1e-6)
    np.testing.assert_allclose(by_name["light"].emitter, ref["light"]["emitter"]["radiance"]["value"], rtol=1e-6)
    sensor = ref["sensor"]
    assert s.camera.fov == pytest.approx(sensor["fov"]) and s.camera.fov_axis == sensor["fov_axis"]
    assert (s.camera.width, s.camera.height) == (sensor["film"]["width"], sensor["film"]["height"])
    assert s.integrator.max_depth == ref["integrator"]["max_depth"]
    # look_at frame (left, up, forward) + origin = Mitsuba's sensor to_world
    m = np.array(sensor["to_world"].matrix)
    np.testing.assert_allclose(s.camera.frame(), m[:3, :3], atol=1e-7)
    np.testing.assert_allclose(s.camera.origin, m[:3, 3])


@pytest.mark.mitsuba
def test_checkerboard_matches_mitsuba(rng):
    mi = pytest.importorskip("mitsuba")
    mi.set_variant("scalar_rgb")
    tex = mi.load_dict(
        {
            "type": "checkerboard",
            "color0": {"type": "rgb", "value": [0.9, 0.1, 0.2]},
            "color1": {"type": "rgb", "value": [0.05, 0.6, 0.3]},
            "to_uv": mi.ScalarTransform4f().scale([3.0, 5.0, 1.0]),
        }
    )
    ours = Checkerboard((0.9, 0.1, 0.2), (0.05, 0.6, 0.3), (3.0, 5.0))
    uv = rng.random((200, 2)).astype(np.float32)
    si = mi.SurfaceInteraction3f()
    theirs = []
    for u, v in uv:
        si.uv = mi.Point2f(float(u), float(v))
        theirs.append(np.array(tex.eval(si)))
    np.testing.assert_allclose(ours.eval(uv), np.array(theirs), rtol=1e-6)


def test_bad_textures(tmp_path, monkeypatch):
    # unreadable, huge, out-of-range and negative textures: one line naming the file
    from harness.images import write_exr
    from harness.scenes import loader

    (tmp_path / "broken.png").write_bytes(b"\x89PNG\r\n\x1a\nnot really")
    from PIL import Image as PILImage

    PILImage.fromarray(np.zeros((4, 8, 3), np.uint8)).save(tmp_path / "ok.png")
    write_exr(tmp_path / "bright.exr", np.full((2, 2, 3), 2.0, np.float32))
    write_exr(tmp_path / "neg.exr", np.full((2, 2, 3), -1.0, np.float32))
    cases = [("broken.png", "cannot read texture"), ("bright.exr", "values above 1"), ("neg.exr", "negative values")]
    for name, text in cases:
        d = _copy(MINIMAL)
        d["shapes"][0]["material"] = {"type": "bitmap", "file": name}
        with pytest.raises(SceneError) as ei:
            load_scene(_write(tmp_path, d))
        assert "\n" not in str(ei.value) and name in str(ei.value) and text in str(ei.value)
    monkeypatch.setattr(loader, "MAX_TEXELS", 31)
    d = _copy(MINIMAL)
    d["shapes"][0]["material"] = {"type": "bitmap", "file": "ok.png"}
    with pytest.raises(SceneError, match="too large"):
        load_scene(_write(tmp_path, d))


def test_builtin_features_and_shipped_assets(tmp_path):
    # the new built-ins use what their comments say, and the shipped assets are exactly
    # what harness.scenes.assets generates
    from PIL import Image as PILImage

    from harness.images import read_exr
    from harness.scenes import assets

    kinds = lambda s: {sh.material.type for sh in s.shapes}
    veach = load_scene("veach-mis")
    alphas = sorted(sh.material.alpha for sh in veach.shapes if sh.material.type == "roughconductor")
    radii = sorted(float(np.ptp(sh.vertices[:, 0])) / 2 for sh in veach.shapes if sh.emitter is not None)
    assert len(alphas) == 4 and alphas == sorted(set(alphas)) and len(radii) == 4 and radii[0] < radii[-1] / 10
    dof = load_scene("dof")
    assert dof.camera.has_lens and "bitmap" in kinds(dof)
    env = load_scene("env-glossy")
    assert env.environment.type == "envmap" and {"roughconductor", "diffuse"} <= kinds(env)
    assert "dielectric" in kinds(load_scene("glass"))
    got = assets.write_assets(tmp_path)
    assert np.array_equal(np.asarray(PILImage.open(got[0])), np.asarray(PILImage.open(assets.ASSET_DIR / "wood.png")))
    assert np.array_equal(read_exr(got[1])[0], read_exr(assets.ASSET_DIR / "sky.exr")[0])


def test_tessellated_disk_and_sphere_errors_as_documented():
    # loader.disk_mesh / sphere_mesh docstrings (and the table in docs/SCENES.md) state these errors
    from harness.scenes.loader import disk_mesh, sphere_mesh

    def area(v, f):
        return 0.5 * np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1).sum()

    v, f, _ = disk_mesh()
    assert 0 < 1 - area(v, f) / np.pi < 0.0005
    v, f, _ = sphere_mesh()
    assert 0 < 1 - area(v, f) / (4 * np.pi) < 0.001
    n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    dev = np.degrees(np.arccos(np.clip(np.einsum("ij,ikj->ik", n, v[f]), -1, 1)))
    assert dev.max() < 2.7 and (np.einsum("ij,ij->i", n, v[f].mean(1)) > 0).all()  # outward
