import numpy as np
import pytest

from rapnet.calib.corners import Board, detect_corners, orient_like
from rapnet.errors import ConfigError, ShapeError


def test_board_parse_and_points():
    b = Board.parse("9x6", 0.025)
    assert b.pattern_size == (9, 6) and b.n_corners == 54
    pts = b.object_points()
    assert pts.shape == (54, 3) and pts.dtype == np.float32
    np.testing.assert_allclose(pts[1], [0.025, 0, 0])
    np.testing.assert_allclose(pts[9], [0, 0.025, 0])
    np.testing.assert_allclose(pts[-1], [0.2, 0.125, 0], atol=1e-7)
    with pytest.raises(ConfigError, match="like 9x6"):
        Board.parse("nine by six", 0.025)
    with pytest.raises(ConfigError, match="at least 3x3"):
        Board(2, 6, 0.02)
    with pytest.raises(ConfigError, match="positive"):
        Board(9, 6, 0.0)


@pytest.mark.parametrize("method", ["classic", "sb", "auto"])
def test_detection_accuracy(views, board, method):
    """Found corners lie within 0.25 px RMS of the true projections."""
    found = 0
    for img, truth in zip(views.left[:4] + views.right[:4], views.corners_left[:4] + views.corners_right[:4]):
        c = detect_corners(img, board, method)
        if c is None:
            continue
        found += 1
        if np.linalg.norm(c[0] - truth[0]) > np.linalg.norm(c[0] - truth[-1]):
            c = c[::-1]
        assert np.sqrt(np.mean(np.sum((c - truth) ** 2, axis=1))) < 0.25
    assert found >= (8 if method != "classic" else 5)


def test_float_views_accepted(views, board):
    c8 = detect_corners(views.left[0], board)
    cf = detect_corners(views.left[0].astype(np.float32) / 255.0, board)
    np.testing.assert_allclose(c8, cf, atol=1e-3)


def test_no_board():
    assert detect_corners(np.full((60, 80), 128, np.uint8), Board(9, 6, 0.02)) is None
    with pytest.raises(ConfigError, match="corner method"):
        detect_corners(np.zeros((60, 80), np.uint8), Board(9, 6, 0.02), "fast")


def test_orient_like():
    ref = np.array([[0, 0], [1, 0], [2, 0]], np.float32)
    rev = ref[::-1] + 5
    np.testing.assert_array_equal(orient_like(ref, rev), ref + 5)
    np.testing.assert_array_equal(orient_like(ref, ref + 5), ref + 5)
    with pytest.raises(ShapeError):
        orient_like(ref, ref[:2])
