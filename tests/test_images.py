"""harness.images: EXR round trip with metadata, sRGB previews, luminance."""

from __future__ import annotations

import numpy as np
import pytest

from harness.images import Image, luminance, read_exr, srgb_encode, write_exr, write_png


def test_exr_round_trip_is_bit_exact_with_metadata(tmp_path, rng):
    # float32 EXR channels store the values exactly; include HDR, tiny and zero values
    pixels = (rng.random((5, 7, 3)) * 10 ** rng.uniform(-6, 4, (5, 7, 3))).astype(np.float32)
    pixels[0, 0] = 0.0
    meta = {
        "scene": "cornell-box",
        "renderer": "embree",
        "sampler": "halton",
        "sampler_params": {"randomization": "owen"},
        "spp": 64,
        "seed": 3,
        "versions": {"numpy": np.__version__},
    }
    path = write_exr(tmp_path / "sub" / "a.exr", pixels, meta)
    back, meta_back = read_exr(path)
    assert back.dtype == np.float32 and back.shape == (5, 7, 3)
    assert np.array_equal(back, pixels)
    assert meta_back == meta
    # atomic write: no temporary file left next to it
    assert sorted(p.name for p in path.parent.iterdir()) == ["a.exr"]


def test_exr_without_metadata_and_bad_shape(tmp_path):
    write_exr(tmp_path / "b.exr", np.ones((2, 3, 3), np.float32))
    assert read_exr(tmp_path / "b.exr")[1] == {}
    with pytest.raises(ValueError, match="shape"):
        write_exr(tmp_path / "c.exr", np.ones((2, 3), np.float32))


def test_srgb_encode_known_values():
    # IEC 61966-2-1: 12.92 x below 0.0031308, 1.055 x^(1/2.4) - 0.055 above
    x = np.array([0.0, 0.002, 0.0031308, 0.18, 0.5, 1.0, 4.0])
    expected = np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.minimum(x, 1) ** (1 / 2.4) - 0.055)
    np.testing.assert_allclose(srgb_encode(x), expected, atol=1e-6)
    # exposure in stops: +1 doubles the linear value before encoding
    np.testing.assert_allclose(srgb_encode(np.array([0.09]), exposure=1), srgb_encode(np.array([0.18])))


def test_png_preview(tmp_path):
    from PIL import Image as PILImage

    rgb = np.zeros((2, 2, 3), np.float32)
    rgb[0, 0] = 0.5  # sRGB(0.5) = 0.7354 -> 188
    rgb[1, 1] = 7.0  # clipped to white
    write_png(tmp_path / "p.png", rgb)
    img = np.asarray(PILImage.open(tmp_path / "p.png"))
    assert img.dtype == np.uint8 and img.shape == (2, 2, 3)
    assert tuple(img[0, 0]) == (188, 188, 188)
    assert tuple(img[1, 1]) == (255, 255, 255) and tuple(img[0, 1]) == (0, 0, 0)


def test_luminance_rec709_weights():
    # Y row of the sRGB -> XYZ matrix (D65): 0.2126, 0.7152, 0.0722
    np.testing.assert_allclose(luminance(np.eye(3)), [0.2126, 0.7152, 0.0722], atol=1e-4)
    np.testing.assert_allclose(luminance(np.ones((4, 3))), 1.0, atol=1e-4)


def test_image_record():
    img = Image(np.zeros((3, 4, 3), np.float32), {"spp": 1}, nan_count=2, render_seconds=0.5)
    assert img.shape == (3, 4, 3) and img.nan_count == 2
