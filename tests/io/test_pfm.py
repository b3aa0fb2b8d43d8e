import numpy as np
import pytest

from rapnet.errors import FormatError, ShapeError
from rapnet.io import encode_pfm, read_pfm, write_pfm


@pytest.mark.parametrize("little", [True, False])
@pytest.mark.parametrize("shape", [(5, 7), (4, 3, 3)])
def test_round_trip_both_byte_orders(tmp_path, rng, little, shape):
    a = rng.normal(size=shape).astype(np.float32)
    a.flat[0] = np.inf
    write_pfm(tmp_path / "a.pfm", a, little_endian=little)
    b = read_pfm(tmp_path / "a.pfm")
    assert b.shape == shape and b.dtype == np.float32
    np.testing.assert_array_equal(a, b)


def test_rows_are_stored_bottom_to_top(tmp_path):
    a = np.array([[1.0, 2.0], [3.0, 4.0]], np.float32)
    raw = encode_pfm(a, little_endian=True)
    body = np.frombuffer(raw[-16:], "<f4")
    np.testing.assert_array_equal(body, [3.0, 4.0, 1.0, 2.0])


def test_big_endian_scale_sign(tmp_path):
    raw = encode_pfm(np.ones((1, 1), np.float32), little_endian=False)
    assert b"\n1.0\n" in raw and raw.endswith(np.array([1.0], ">f4").tobytes())


def test_truncated_file_raises(tmp_path):
    raw = encode_pfm(np.zeros((10, 10), np.float32))
    (tmp_path / "t.pfm").write_bytes(raw[:-12])
    with pytest.raises(FormatError, match="truncated"):
        read_pfm(tmp_path / "t.pfm")


def test_not_a_pfm_raises(tmp_path):
    (tmp_path / "x.pfm").write_bytes(b"P6\n2 2\n255\n" + bytes(12))
    with pytest.raises(FormatError, match="not a PFM"):
        read_pfm(tmp_path / "x.pfm")
    with pytest.raises(FormatError, match="cannot read"):
        read_pfm(tmp_path / "missing.pfm")


def test_bad_shape_raises():
    with pytest.raises(ShapeError, match=r"\(H, W\) or \(H, W, 3\)"):
        encode_pfm(np.zeros((2, 2, 2)))


def test_reads_shared_ground_truth(shared_stereo):
    gt = read_pfm(shared_stereo / "middlebury2001" / "tsukuba" / "gt.pfm")
    assert gt.shape == (288, 384)
    finite = gt[np.isfinite(gt)]
    assert 0 < finite.min() and finite.max() <= 16
