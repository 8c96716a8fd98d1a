"""Image layer: sRGB transfer function, tone maps, atomic PNG / EXR / NPY files, grids."""

import os

import numpy as np
import pytest

from shadelab.errors import ShadelabError
from shadelab.image import (
    aces,
    clamp,
    labelled_grid,
    load_image,
    reinhard,
    save_channels,
    save_image,
    srgb_decode,
    srgb_encode,
    tonemap,
)


def test_srgb_closed_form_values():
    assert srgb_encode(0.0) == 0.0
    assert srgb_encode(1.0) == pytest.approx(1.0, abs=1e-12)
    assert srgb_encode(0.0031308) == pytest.approx(0.0031308 * 12.92, rel=1e-12)
    assert srgb_encode(0.001) == pytest.approx(0.01292, rel=1e-12)
    # 18 % grey encodes to ~0.4613; 0.5 encoded decodes to ~0.2140
    assert srgb_encode(0.18) == pytest.approx(1.055 * 0.18 ** (1 / 2.4) - 0.055, rel=1e-12)
    assert srgb_encode(0.18) == pytest.approx(0.46135, abs=1e-5)
    assert srgb_decode(0.5) == pytest.approx(0.21404, abs=1e-5)
    assert srgb_decode(0.04) == pytest.approx(0.04 / 12.92, rel=1e-12)


def test_srgb_round_trip_and_continuity():
    x = np.linspace(0.0, 1.0, 10001)
    np.testing.assert_allclose(srgb_decode(srgb_encode(x)), x, atol=1e-12)
    # the two pieces meet at the knee (within the standard's rounding of 0.04045)
    lo, hi = srgb_encode(0.0031308 - 1e-9), srgb_encode(0.0031308 + 1e-9)
    assert abs(hi - lo) < 1e-6
    assert np.all(np.diff(srgb_encode(x)) > 0)


def test_srgb_encode_matches_the_colour_library():
    colour = pytest.importorskip("colour")
    x = np.linspace(0.0, 1.0, 1001)
    np.testing.assert_allclose(srgb_encode(x), colour.cctf_encoding(x, function="sRGB"), atol=1e-12)
    assert srgb_encode(0.5) == pytest.approx(0.735357, abs=1e-6)


@pytest.mark.parametrize("op", [clamp, reinhard, aces])
def test_tonemaps_monotonic_bounded_zero(op):
    x = np.concatenate([np.linspace(0, 2, 2001), np.geomspace(2, 1e6, 200)])
    y = op(x)
    assert op(0.0) == pytest.approx(0.0, abs=1e-12)
    assert np.all(np.diff(y) >= -1e-15)
    assert y.min() >= 0.0 and y.max() <= 1.0
    assert op(-3.0) == 0.0


def test_tonemap_values():
    assert reinhard(1.0) == 0.5
    assert reinhard(3.0) == 0.75
    np.testing.assert_array_equal(clamp(np.array([0.25, 1.5])), [0.25, 1.0])
    assert clamp(0.25, exposure=2.0) == 0.5
    assert aces(1.0) == pytest.approx(2.54 / 3.16, rel=1e-12)  # (2.51 + 0.03) / (2.43 + 0.59 + 0.14)
    assert aces(1e6) == 1.0
    with pytest.raises(ShadelabError, match="tonemap = 'filmic'"):
        tonemap(1.0, "filmic")


def _test_image(h=7, w=9, seed=1):
    rng = np.random.default_rng(seed)
    return rng.uniform(0.0, 1.0, (h, w, 3)).astype(np.float32)


def test_exr_round_trip_exact(tmp_path):
    img = _test_image() * 40.0  # HDR values survive unchanged
    save_image(tmp_path / "a.exr", img)
    back = load_image(tmp_path / "a.exr")
    assert back.dtype == np.float32 and back.shape == img.shape
    np.testing.assert_array_equal(back, img)


def test_npy_round_trip_exact(tmp_path):
    img = _test_image() * 5.0
    save_image(tmp_path / "a.npy", img)
    np.testing.assert_array_equal(load_image(tmp_path / "a.npy"), img)


def test_png8_round_trip_within_one_step(tmp_path):
    img = _test_image(16, 20)
    save_image(tmp_path / "a.png", img)
    back = load_image(tmp_path / "a.png")
    assert back.shape == img.shape
    # after decoding, within half an 8-bit step of the encoded value
    err = np.abs(srgb_encode(back) - srgb_encode(img))
    assert err.max() <= 0.5 / 255 + 1e-9
    # in linear terms: half a step times the steepest slope of the decode curve (2.4 / 1.055 at 1)
    np.testing.assert_allclose(back, img, atol=0.5 / 255 * 2.4 / 1.055 + 1e-6)


def test_png16_round_trip(tmp_path):
    img = _test_image(5, 6)
    save_image(tmp_path / "a.png", img, bit_depth=16)
    back = load_image(tmp_path / "a.png")
    assert np.abs(srgb_encode(back) - srgb_encode(img)).max() <= 0.5 / 65535 + 1e-9
    from PIL import Image

    with Image.open(tmp_path / "a.png") as im:  # a valid PNG for other readers too
        assert im.size == (6, 5)


def test_png16_decoder_reads_filtered_rows(tmp_path):
    """Pillow writes 16-bit grey PNGs with adaptive row filters (Sub, Up, Average, Paeth)."""
    from PIL import Image

    from shadelab.image import png16

    yy, xx = np.mgrid[0:40, 0:50]
    grey = ((xx * 1237 + yy * 911 + (xx * yy) % 97 * 300) % 65536).astype(np.uint16)
    Image.fromarray(grey).save(tmp_path / "g16.png")
    data = (tmp_path / "g16.png").read_bytes()
    assert png16.png_bit_depth(data) == 16
    np.testing.assert_array_equal(png16.decode_png16(data)[:, :, 0], grey)
    back = load_image(tmp_path / "g16.png")
    np.testing.assert_allclose(back[:, :, 1], srgb_decode(grey / 65535.0), rtol=1e-6, atol=1e-7)


def _filter_rows_reference(rows: np.ndarray, bpp: int) -> bytes:
    """PNG-filter row y with filter type y % 5 (plain Python, the spec's formulas)."""
    out = bytearray()
    h, stride = rows.shape
    r = rows.astype(int)
    for y in range(h):
        kind = y % 5
        out.append(kind)
        for x in range(stride):
            a = r[y, x - bpp] if x >= bpp else 0
            b = r[y - 1, x] if y > 0 else 0
            c = r[y - 1, x - bpp] if x >= bpp and y > 0 else 0
            p = a + b - c
            paeth = (
                a
                if abs(p - a) <= abs(p - b) and abs(p - a) <= abs(p - c)
                else (b if abs(p - b) <= abs(p - c) else c)
            )
            predictor = [0, a, b, (a + b) // 2, paeth][kind]
            out.append((r[y, x] - predictor) % 256)
    return bytes(out)


def test_png16_decoder_all_five_filters():
    import struct
    import zlib

    from shadelab.image import png16

    rng = np.random.default_rng(3)
    rgb = rng.integers(0, 65536, (10, 7, 3)).astype(np.uint16)
    rows = rgb.astype(">u2").view(np.uint8).reshape(10, 7 * 6)
    ihdr = struct.pack(">IIBBBBB", 7, 10, 16, 2, 0, 0, 0)
    data = png16.SIGNATURE + png16._chunk(b"IHDR", ihdr)
    data += png16._chunk(b"IDAT", zlib.compress(_filter_rows_reference(rows, 6))) + png16._chunk(b"IEND", b"")
    np.testing.assert_array_equal(png16.decode_png16(data), rgb)


def test_png_tonemap_and_grey(tmp_path):
    hdr = np.full((2, 2, 3), 3.0, np.float32)
    save_image(tmp_path / "r.png", hdr, tonemap="reinhard")
    np.testing.assert_allclose(load_image(tmp_path / "r.png"), 0.75, atol=1 / 255)
    save_image(tmp_path / "g.png", np.full((3, 4), 0.5))
    assert load_image(tmp_path / "g.png").shape == (3, 4, 3)


def test_save_channels_layers(tmp_path):
    import OpenEXR

    img, depth = _test_image(), np.arange(63, dtype=np.float32).reshape(7, 9)
    save_channels(tmp_path / "aov.exr", {"RGB": img, "depth": depth, "normal": img * 2 - 1})
    np.testing.assert_array_equal(load_image(tmp_path / "aov.exr"), img)
    with OpenEXR.File(str(tmp_path / "aov.exr")) as f:
        np.testing.assert_array_equal(f.channels()["depth"].pixels, depth)
    with pytest.raises(ShadelabError, match="sizes must match"):
        save_channels(tmp_path / "bad.exr", {"RGB": img, "depth": depth[:3]})
    assert not (tmp_path / "bad.exr").exists()


def test_bad_paths_name_the_path(tmp_path):
    img = _test_image()
    with pytest.raises(ShadelabError, match="unknown image extension '.bmp'"):
        save_image(tmp_path / "a.bmp", img)
    missing = tmp_path / "nope" / "a.png"
    with pytest.raises(ShadelabError, match=r"nope.*does not exist"):
        save_image(missing, img)
    (tmp_path / "file").write_text("x")
    with pytest.raises(ShadelabError, match="does not exist"):
        save_image(tmp_path / "file" / "a.png", img)
    (tmp_path / "dir.png").mkdir()
    with pytest.raises(ShadelabError, match="it is a folder"):
        save_image(tmp_path / "dir.png", img)
    with pytest.raises(ShadelabError, match="expected \\(H, W, 3\\)"):
        save_image(tmp_path / "a.png", np.zeros((4, 4, 2)))
    with pytest.raises(ShadelabError, match="no such file"):
        load_image(tmp_path / "missing.png")
    (tmp_path / "junk.png").write_bytes(b"not a png")
    with pytest.raises(ShadelabError, match="junk.png"):
        load_image(tmp_path / "junk.png")


@pytest.mark.skipif(os.geteuid() == 0, reason="root ignores folder permissions")
def test_unwritable_folder(tmp_path):
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        with pytest.raises(ShadelabError, match="locked"):
            save_image(locked / "a.png", _test_image())
    finally:
        locked.chmod(0o700)
    assert os.listdir(locked) == []


@pytest.mark.parametrize("ext", [".png", ".exr", ".npy"])
def test_failed_write_leaves_no_file(tmp_path, monkeypatch, ext):
    import shadelab.atomic as atomic

    def explode(*args, **kwargs):
        with open(args[0], "wb") as f:  # a partial file first, then the failure
            f.write(b"partial")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(atomic, "_write_all", explode)  # every format's encoded bytes go through it
    with pytest.raises(ShadelabError, match="No space left"):
        save_image(tmp_path / f"out{ext}", _test_image())
    assert os.listdir(tmp_path) == []


def test_failed_write_keeps_old_file(tmp_path, monkeypatch):
    import shadelab.atomic as atomic

    target = tmp_path / "out.npy"
    save_image(target, _test_image())
    before = target.read_bytes()

    def explode(path, data):
        raise OSError(5, "Input/output error")

    monkeypatch.setattr(atomic, "_write_all", explode)
    with pytest.raises(ShadelabError):
        save_image(target, _test_image(seed=2))
    assert target.read_bytes() == before
    assert os.listdir(tmp_path) == ["out.npy"]


def test_nan_pixels_written_black_with_warning(tmp_path):
    img = _test_image()
    img[0, 0] = np.nan
    with pytest.warns(UserWarning, match="1 non-finite"):
        save_image(tmp_path / "n.png", img)
    assert load_image(tmp_path / "n.png")[0, 0].tolist() == [0.0, 0.0, 0.0]


def test_labelled_grid_layout():
    red = np.zeros((20, 30, 3), np.float32)
    red[..., 0] = 1.0
    blue = np.zeros((10, 30, 3), np.uint8)
    blue[..., 2] = 255
    grid = labelled_grid([[red, blue], [blue, red]], ["row one", "row two"], ["a", "b"])
    assert grid.dtype == np.uint8 and grid.ndim == 3 and grid.shape[2] == 3
    assert grid.shape[0] > 2 * 20 and grid.shape[1] > 2 * 30
    # both images are present, and label text (dark pixels) is drawn
    assert ((grid[..., 0] == 255) & (grid[..., 1] == 0) & (grid[..., 2] == 0)).sum() == 2 * 20 * 30
    assert ((grid[..., 2] == 255) & (grid[..., 0] == 0) & (grid[..., 1] == 0)).sum() == 2 * 10 * 30
    assert (grid.sum(axis=2) < 200).sum() > 20
    with pytest.raises(ShadelabError, match="1 row labels for 2 rows"):
        labelled_grid([[red], [red]], ["x"], None)


def test_written_files_get_the_usual_permissions(tmp_path):
    """mkstemp creates 0600 files; outputs must be readable like any other file (0666 minus umask)."""
    mask = os.umask(0o022)
    try:
        path = tmp_path / "perm.png"
        save_image(path, np.full((4, 4, 3), 0.5, np.float32))
        assert path.stat().st_mode & 0o777 == 0o644
    finally:
        os.umask(mask)


def test_srgb_8bit_codes_match_the_formula_at_every_step():
    """The table encoder gives round(255 srgb_encode(x)) exactly: at random values, on both sides of
    each of the 255 steps, at the bucket edges and for out-of-range and NaN input."""
    from shadelab.image.srgb import STEPS_8BIT, srgb_encode, srgb_encode_8bit

    rng = np.random.default_rng(3)
    x = np.concatenate(
        [
            rng.random(200_000),
            rng.random(100_000) * 0.01,
            np.nextafter(STEPS_8BIT, 0.0),
            STEPS_8BIT,
            np.nextafter(STEPS_8BIT, 2.0),
            np.arange((1 << 16) + 1) / (1 << 16),
            [-1.0, 0.0, 1.0, 2.0, np.inf, -np.inf],
        ]
    )
    expected = np.round(srgb_encode(x) * 255.0).astype(np.uint8)
    assert np.array_equal(srgb_encode_8bit(x), expected)
    assert srgb_encode_8bit(np.array([np.nan])).tolist() == [0]
    assert srgb_encode_8bit(np.float32(0.5)).shape == ()


def test_srgb_8bit_codes_of_float32_input_match_the_float64_formula():
    """float32 input is encoded in float32; the codes are those of the same values in float64, on
    both float32 neighbours of every step and at every bucket edge."""
    from shadelab.image.srgb import STEPS_8BIT, srgb_encode, srgb_encode_8bit

    steps = STEPS_8BIT.astype(np.float32)
    x = np.concatenate(
        [
            np.random.default_rng(4).random(200_000, dtype=np.float32),
            np.nextafter(steps, np.float32(0.0)),
            steps,
            np.nextafter(steps, np.float32(2.0)),
            (np.arange((1 << 16) + 1) / (1 << 16)).astype(np.float32),
            np.float32([-1.0, 0.0, 1.0, 2.0, np.inf, -np.inf]),
        ]
    )
    expected = np.round(srgb_encode(x.astype(np.float64)) * 255.0).astype(np.uint8)
    assert x.dtype == np.float32
    assert np.array_equal(srgb_encode_8bit(x), expected)
    assert srgb_encode_8bit(np.float32([np.nan])).tolist() == [0]


def test_png_compress_level_changes_the_size_not_the_pixels(tmp_path):
    from shadelab.image import encode_image

    img = _test_image(64, 80)
    fast, small = encode_image(img, ".png", compress_level=1), encode_image(img, ".png", compress_level=9)
    assert fast != small
    for level, data in ((1, fast), (9, small)):
        (tmp_path / f"{level}.png").write_bytes(data)
    assert np.array_equal(load_image(tmp_path / "1.png"), load_image(tmp_path / "9.png"))
    deep = encode_image(img, ".png", bit_depth=16, compress_level=0)
    assert len(deep) > 6 * img.shape[0] * img.shape[1]  # stored, not deflated
    with pytest.raises(ShadelabError, match=r"compress_level = 10: expected an integer from 0 to 9"):
        encode_image(img, ".png", compress_level=10)


def test_encode_image_bytes_are_the_file(tmp_path):
    from shadelab.image import encode_image

    img = _test_image()
    for ext in (".png", ".exr", ".npy"):
        save_image(tmp_path / f"a{ext}", img)
        assert (tmp_path / f"a{ext}").read_bytes() == encode_image(img, ext)
    assert np.array_equal(load_image(tmp_path / "a.exr"), img.astype(np.float32))
    with pytest.raises(ShadelabError, match=r"unknown image extension '\.tif'"):
        encode_image(img, ".tif")
