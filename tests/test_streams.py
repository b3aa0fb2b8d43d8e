import cv2
import numpy as np
import pytest

from rapnet.calib.rectify import CvRectifier, KorniaRectifier, RectificationMaps
from rapnet.errors import CalibrationError, FormatError, NotConnectedError, ShapeError
from rapnet.streams import CapturePairSource, FolderPairSource, SideBySidePairSource, StageTimes, StereoStream
from rapnet.types import StereoCalibration


def _frames(n, h=48, w=64, seed=0):
    rng = np.random.default_rng(seed)
    return [rng.integers(0, 255, (h, w, 3)).astype(np.uint8) for _ in range(n)]


def _write_video(path, frames):
    h, w = frames[0].shape[:2]
    vw = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"FFV1"), 10, (w, h), True)
    assert vw.isOpened()
    for f in frames:
        vw.write(f)
    vw.release()


@pytest.fixture
def folders(tmp_path):
    left, right = _frames(3, seed=1), _frames(3, seed=2)
    for side, imgs in (("L", left), ("R", right)):
        (tmp_path / side).mkdir()
        for i, img in enumerate(imgs):
            cv2.imwrite(str(tmp_path / side / f"{i:03d}.png"), img)
    return tmp_path, left, right


def test_folder_pairs_in_order(folders):
    root, left, right = folders
    src = FolderPairSource(root / "L", root / "R")
    assert len(src) == 3
    pairs = list(src)
    assert len(pairs) == 3
    np.testing.assert_array_equal(pairs[2][0], left[2])
    np.testing.assert_array_equal(pairs[1][1], right[1])
    assert src.times.count("read") == 3
    grey = list(FolderPairSource(str(root / "L" / "*.png"), str(root / "R" / "*.png"), gray=True))
    assert grey[0][0].shape == (48, 64)


def test_folder_errors(folders):
    root, _, _ = folders
    (root / "R" / "002.png").unlink()
    with pytest.raises(ShapeError, match="3 left images .* but 2 right"):
        FolderPairSource(root / "L", root / "R")
    (root / "E").mkdir()
    with pytest.raises(FormatError, match="no images"):
        FolderPairSource(root / "E", root / "R")


def test_video_files(tmp_path):
    left, right = _frames(4, seed=3), _frames(4, seed=4)
    _write_video(tmp_path / "l.avi", left)
    _write_video(tmp_path / "r.avi", right)
    with CapturePairSource(tmp_path / "l.avi", tmp_path / "r.avi") as src:
        pairs = list(src)
    assert len(pairs) == 4  # FFV1 is lossless
    np.testing.assert_array_equal(pairs[3][0], left[3])
    np.testing.assert_array_equal(pairs[3][1], right[3])
    assert src.times.count("grab skew") == 4


def test_side_by_side(tmp_path):
    left, right = _frames(2, seed=5), _frames(2, seed=6)
    _write_video(tmp_path / "sbs.avi", [np.hstack([a, b]) for a, b in zip(left, right)])
    pairs = list(SideBySidePairSource(tmp_path / "sbs.avi"))
    assert len(pairs) == 2 and pairs[0][0].shape == (48, 64, 3)
    np.testing.assert_array_equal(pairs[1][0], left[1])
    np.testing.assert_array_equal(pairs[1][1], right[1])


def test_missing_devices(tmp_path):
    with pytest.raises(NotConnectedError, match="not found"):
        CapturePairSource(tmp_path / "no.avi", tmp_path / "no2.avi")
    with pytest.raises(NotConnectedError, match="not found"):
        SideBySidePairSource(tmp_path / "no.avi")


def test_stream_rectifies_on_the_fly(folders):
    root, left, right = folders
    rig = StereoCalibration.ideal(64, 48, 60.0, 0.05)
    rig = StereoCalibration(rig.K1, [-0.05, 0, 0, 0, 0], rig.K2, [0.03, 0, 0, 0, 0], rig.R, rig.T, (64, 48))
    maps = RectificationMaps.from_calibration(rig)
    with StereoStream(FolderPairSource(root / "L", root / "R"), CvRectifier(maps)) as stream:
        pairs = stream.take(2)
    assert len(pairs) == 2 and pairs[0].rectified
    assert pairs[0].calibration.baseline_m == pytest.approx(0.05)
    ref = CvRectifier(maps).rectify_images(left[1], right[1])
    np.testing.assert_array_equal(pairs[1].left, ref[0])
    assert set(stream.times.mean_ms()) == {"read", "rectify", "total"}
    assert "pairs/s" in stream.times.format()
    # The kornia path through the same stream gives float32 frames that match.
    kpairs = StereoStream(FolderPairSource(root / "L", root / "R"), KorniaRectifier(maps)).take(5)
    assert len(kpairs) == 3 and kpairs[0].left.dtype == np.float32
    np.testing.assert_allclose(kpairs[1].left, ref[0].astype(np.float32), atol=1.0)


def test_stream_wrong_resolution(folders):
    root, _, _ = folders
    maps = RectificationMaps.from_calibration(StereoCalibration.ideal(128, 96, 60.0, 0.05))
    with pytest.raises(CalibrationError, match="calibration is for 128x96 images"):
        StereoStream(FolderPairSource(root / "L", root / "R"), CvRectifier(maps)).take(1)


def test_stage_times():
    t = StageTimes()
    t.add("read", 0.002)
    t.add("read", 0.004)
    t.add("total", 0.01)
    assert t.mean_ms()["read"] == pytest.approx(3.0) and t.last_ms()["read"] == pytest.approx(4.0)
    assert "100.0 pairs/s" in t.format()


def test_streams_command(folders, tmp_path, capsys):
    from rapnet.calib.photometric import PhotometricCorrection, save_photometric
    from rapnet.io.calibration import save_calibration
    from rapnet.streams import main

    root, left, right = folders
    save_calibration(tmp_path / "rig.yaml", StereoCalibration.ideal(64, 48, 60.0, 0.05))
    save_photometric(tmp_path / "p.json", PhotometricCorrection((1.0,), (10.0,)))
    rc = main(["--folders", str(root / "L"), str(root / "R"), "--rig", str(tmp_path / "rig.yaml"),
               "--photometric", str(tmp_path / "p.json"), "--save", str(tmp_path / "out"), "--frames", "2"])
    assert rc == 0
    assert "2 pairs: read" in capsys.readouterr().out
    saved = cv2.imread(str(tmp_path / "out" / "000001_right.png"))
    # An ideal rig rectifies to itself; the correction adds 10 grey levels.
    inner = (slice(2, -2), slice(2, -2))
    assert np.abs(saved[inner].astype(int) - np.clip(right[1][inner].astype(int) + 10, 0, 255)).max() <= 1
    save_calibration(tmp_path / "big.yaml", StereoCalibration.ideal(128, 96, 60.0, 0.05))
    assert main(["--folders", str(root / "L"), str(root / "R"), "--rig", str(tmp_path / "big.yaml")]) == 1
    assert "calibration is for 128x96" in capsys.readouterr().err


def test_rapnet_stream_subcommand(folders, tmp_path, capsys):
    from rapnet.cli import main as rapnet_main

    root, _, right = folders
    rc = rapnet_main(["stream", "--folders", str(root / "L"), str(root / "R"),
                      "--save", str(tmp_path / "out"), "--frames", "3"])
    assert rc == 0
    assert "3 pairs: read" in capsys.readouterr().out
    np.testing.assert_array_equal(cv2.imread(str(tmp_path / "out" / "000002_right.png")), right[2])
