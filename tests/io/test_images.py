import numpy as np
import pytest

from rapnet.errors import FormatError
from rapnet.io import (
    colorize_disparity,
    read_disparity,
    read_disparity_png,
    read_image,
    write_disparity,
    write_disparity_png,
    write_image,
)


def test_disparity_png_round_trip_and_holes(tmp_path, rng):
    d = rng.uniform(0.5, 200, size=(6, 9)).astype(np.float32)
    d[0, 0] = np.nan
    d[1, 1] = 0.0
    write_disparity_png(tmp_path / "d.png", d)
    raw = read_image(tmp_path / "d.png")
    assert raw.dtype == np.uint16 and raw[0, 0] == 0 and raw[1, 1] == 0
    back = read_disparity_png(tmp_path / "d.png")
    assert np.isnan(back[0, 0]) and np.isnan(back[1, 1])
    ok = np.isfinite(back)
    np.testing.assert_allclose(back[ok], d[ok], atol=1 / 512)


def test_disparity_png_rejects_out_of_range(tmp_path):
    with pytest.raises(FormatError, match="16-bit"):
        write_disparity_png(tmp_path / "d.png", np.full((2, 2), 300.0, np.float32))


def test_pfm_disparity_inf_becomes_nan(tmp_path):
    d = np.array([[1.5, np.inf]], np.float32)
    write_disparity(tmp_path / "d.pfm", d)
    back = read_disparity(tmp_path / "d.pfm")
    assert back[0, 0] == 1.5 and np.isnan(back[0, 1])


def test_unknown_suffix_and_8bit_png(tmp_path):
    with pytest.raises(FormatError, match="pfm or"):
        write_disparity(tmp_path / "d.jpg", np.zeros((2, 2), np.float32))
    write_image(tmp_path / "u8.png", np.zeros((3, 3), np.uint8))
    with pytest.raises(FormatError, match="16-bit"):
        read_disparity_png(tmp_path / "u8.png")


def test_colorize_marks_invalid_black():
    d = np.array([[1.0, 2.0], [np.nan, 4.0]], np.float32)
    c = colorize_disparity(d)
    assert c.shape == (2, 2, 3) and c.dtype == np.uint8
    assert (c[1, 0] == 0).all() and c[0, 0].any()


def test_unreadable_image(tmp_path):
    (tmp_path / "bad.png").write_bytes(b"\x89PNG\r\n\x1a\n garbage")
    with pytest.raises(FormatError, match="cannot decode"):
        read_image(tmp_path / "bad.png")
    with pytest.raises(FormatError, match="not found"):
        read_image(tmp_path / "none.png")


def test_atomic_write_leaves_no_temporary(tmp_path):
    write_image(tmp_path / "a.png", np.zeros((2, 2), np.uint8))
    assert [p.name for p in tmp_path.iterdir()] == ["a.png"]


def test_atomic_write_respects_umask(tmp_path):
    import os

    old = os.umask(0o022)
    try:
        write_image(tmp_path / "m.png", np.zeros((2, 2), np.uint8))
    finally:
        os.umask(old)
    assert (tmp_path / "m.png").stat().st_mode & 0o777 == 0o644
