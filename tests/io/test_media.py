import cv2
import numpy as np
import pytest

from rapnet.errors import ShapeError
from rapnet.io.media import tile_frames, write_strip, write_video


def _frames(n):
    return [np.full((48, 64, 3), 30 * k, np.uint8) for k in range(n)]


def test_tiles_keep_order_and_aspect():
    grid = tile_frames(_frames(5), cols=2, width=32)
    assert grid.shape == (3 * 24, 2 * 32, 3)
    assert grid[0, 0, 0] == 0 and grid[0, 40, 0] == 30 and grid[30, 0, 0] == 60 and grid[50, 0, 0] == 120
    assert grid[50, 40].tolist() == [0, 0, 0]      # the sixth cell is empty


def test_strip_and_video_files(tmp_path):
    p = write_strip(_frames(3), tmp_path / "strip.png")
    assert cv2.imread(str(p)).shape[1] == 3 * 320
    v = write_video(_frames(4), tmp_path / "ep.mp4")
    cap = cv2.VideoCapture(str(v))
    assert cap.get(cv2.CAP_PROP_FRAME_COUNT) == 4


def test_bad_frames():
    with pytest.raises(ShapeError, match="no frames"):
        tile_frames([])
    with pytest.raises(ShapeError, match="uint8"):
        tile_frames([np.zeros((4, 4), np.float32)])
