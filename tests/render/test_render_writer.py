"""The dataset writer: layout, determinism by seed, resume, and the named errors."""

import hashlib
import json
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import pytest

from rapnet.errors import CalibrationError, ConfigError, DatasetError, RenderError
from rapnet.io import open_dataset, save_calibration
from rapnet.render.config import BinConfig, load_scene_config
from rapnet.render.rig import RenderRig, load_rig
from rapnet.render.writer import render_dataset
from rapnet.types import StereoCalibration

RIG = RenderRig(160, 120, 80.0 / np.tan(np.radians(35.0)), 0.06)


def _digest(folder):
    h = {}
    for root, _, files in sorted(os.walk(folder)):
        for f in sorted(files):
            p = os.path.join(root, f)
            h[os.path.relpath(p, folder)] = hashlib.sha256(open(p, "rb").read()).hexdigest()
    return h


def test_layout_is_read_by_open_dataset(tmp_path):
    stats = render_dataset(RIG, "flying", load_scene_config("flying"), tmp_path / "d", 2, seed=3, progress=False)
    assert stats["done"] == 2
    samples = open_dataset(tmp_path / "d")
    assert [s.name for s in samples] == ["000000", "000001"]
    s = samples[0]
    assert s.left.shape == (120, 160, 3) and s.gt.shape == (120, 160) and s.nonocc.dtype == bool
    meta = json.loads((tmp_path / "d" / "000000" / "meta.json").read_text())
    assert s.ndisp == meta["ndisp"] and meta["ndisp"] % 16 == 0 and meta["ndisp"] > np.nanmax(s.gt)
    for f in ("gt_right.pfm", "depth.pfm", "masks.png", "objects.json"):
        assert (tmp_path / "d" / "000000" / f).is_file()
    objects = json.loads((tmp_path / "d" / "000000" / "objects.json").read_text())
    assert {"class", "t_cam_m", "R_cam", "size_m", "pixels"} <= set(objects[0])
    assert not (tmp_path / "d" / ".partial").exists()


@pytest.mark.slow
def test_same_seed_same_files_and_resume(tmp_path):
    cfg = load_scene_config("bin")
    render_dataset(RIG, "bin", cfg, tmp_path / "a", 3, seed=11, progress=False)
    # an interrupted run: only sample 1 exists, plus a stale partial folder
    render_dataset(RIG, "bin", cfg, tmp_path / "b", 1, seed=11, start=1, progress=False)
    (tmp_path / "b" / ".partial" / "000002.999").mkdir(parents=True)
    (tmp_path / "b" / ".partial" / "000002.999" / "left.png").write_bytes(b"half")
    stats = render_dataset(RIG, "bin", cfg, tmp_path / "b", 3, seed=11, progress=False, workers=2)
    assert stats["skipped"] == 1 and stats["done"] == 2
    assert _digest(tmp_path / "a") == _digest(tmp_path / "b")
    c = render_dataset(RIG, "bin", cfg, tmp_path / "c", 1, seed=12, progress=False)
    assert c["done"] == 1
    assert _digest(tmp_path / "a")["000000/left.png"] != _digest(tmp_path / "c")["000000/left.png"]


def test_other_rig_or_run_in_output_folder_is_an_error(tmp_path):
    cfg = load_scene_config("flying")
    render_dataset(RIG, "flying", cfg, tmp_path, 1, seed=0, progress=False)
    other = RenderRig(160, 120, RIG.focal_px, 0.1)
    with pytest.raises(DatasetError, match="another rig"):
        render_dataset(other, "flying", cfg, tmp_path, 1, seed=0, progress=False)
    with pytest.raises(DatasetError, match="seed"):
        render_dataset(RIG, "flying", cfg, tmp_path, 1, seed=5, progress=False)


def test_count_zero_is_an_error(tmp_path):
    with pytest.raises(ConfigError, match="count"):
        render_dataset(RIG, "flying", load_scene_config("flying"), tmp_path, 0, progress=False)


def test_tray_out_of_view_is_an_error(tmp_path):
    cfg = BinConfig(camera_height_m=(0.05, 0.06), view_tries=3)
    with pytest.raises(RenderError, match="tray out of view"):
        render_dataset(RIG, "bin", cfg, tmp_path, 1, progress=False)


def _write(tmp_path, calib):
    p = tmp_path / "rig.yaml"
    save_calibration(p, calib)
    return p


def test_bad_rig_files(tmp_path):
    good = StereoCalibration.ideal(160, 120, 70.0, 0.06)
    assert load_rig(_write(tmp_path, good)).baseline_m == pytest.approx(0.06)
    off = StereoCalibration.ideal(160, 120, 70.0, 0.06)
    off.K1[0, 2] += 3.0
    with pytest.raises(CalibrationError, match="principal point"):
        load_rig(_write(tmp_path, off))
    aniso = StereoCalibration.ideal(160, 120, 70.0, 0.06)
    aniso.K1[1, 1] *= 1.1
    aniso.K2[1, 1] *= 1.1
    with pytest.raises(CalibrationError, match="fy"):
        load_rig(_write(tmp_path, aniso))
    dist = StereoCalibration.ideal(160, 120, 70.0, 0.06)
    dist.D1[0] = 0.1
    with pytest.raises(CalibrationError, match="D1"):
        load_rig(_write(tmp_path, dist))
    (tmp_path / "broken.yaml").write_text("%YAML:1.0\nimage_width: 160\nimage_height: 120\n")
    with pytest.raises(CalibrationError, match="missing"):
        load_rig(tmp_path / "broken.yaml")
    with pytest.raises(CalibrationError, match="aspect"):
        RIG.resized(160, 160)


def test_bundled_rigs_and_scene():
    from rapnet.render import bundled_scene_path, default_rig_path

    rig = load_rig(default_rig_path())
    assert (rig.width, rig.height) == (640, 480) and rig.hfov_deg == pytest.approx(70.0)
    assert load_rig(default_rig_path((1280, 720))).focal_px == pytest.approx(2 * rig.focal_px)
    scene = bundled_scene_path()
    assert load_rig(scene / "rig.yaml") == rig
    (s,) = open_dataset(scene)
    assert s.left.shape == (480, 640, 3) and s.meta["family"] == "bin"
    size = sum(p.stat().st_size for p in scene.rglob("*") if p.is_file())
    assert size < 2 * 1024 * 1024


def test_raw_and_lean_extras(tmp_path):
    from rapnet.io import load_calibration

    cfg = load_scene_config("rooms")
    render_dataset(RIG, "rooms", cfg, tmp_path / "raw", 1, seed=1, progress=False, extras=("raw",))
    d = tmp_path / "raw" / "000000"
    assert {"raw_left.png", "raw_right.png", "raw_depth.pfm", "raw_calib.yaml"} <= {p.name for p in d.iterdir()}
    assert not (d / "depth.pfm").exists() and not (d / "gt_right.pfm").exists()
    calib = load_calibration(d / "raw_calib.yaml")
    assert calib.image_size == (160, 120) and np.linalg.norm(calib.T) == pytest.approx(0.06)
    with pytest.raises(ConfigError, match="extras"):
        render_dataset(RIG, "rooms", cfg, tmp_path / "x", 1, progress=False, extras=("colour",))


def test_bundled_scene_is_reproduced_by_its_command(tmp_path):
    """The bundled scene is what `rapnet render` makes from its recorded seed and config.

    Holds for the MuJoCo version recorded in the scene's meta.json (4.0.x, the one in
    constraints.txt): MuJoCo 4.1 settles the same drop slightly differently (about 0.7 % of
    the ground-truth pixels move), so on other versions this test is skipped and
    test_same_seed_same_files_and_resume (same seed, same files, on any version) stands in.
    """
    import mujoco

    from rapnet.io import read_pfm, read_image
    from rapnet.render import bundled_scene_path
    from rapnet.render.rig import default_rig_path

    scene = bundled_scene_path()
    recorded = json.loads((scene / "000000" / "meta.json").read_text())["mujoco"]
    if mujoco.__version__.split(".")[:2] != recorded.split(".")[:2]:
        pytest.skip(f"bit-exact for MuJoCo {recorded} (the bundled scene's); installed {mujoco.__version__}")
    run = json.loads((scene / "render.json").read_text())
    cfg = load_scene_config("bin", scene.parent.parent / "configs" / "scenes" / "bin_clean.yaml")
    render_dataset(load_rig(default_rig_path()), "bin", cfg, tmp_path, 1, seed=run["seed"], progress=False, extras=())
    a, b = read_pfm(scene / "000000" / "gt.pfm"), read_pfm(tmp_path / "000000" / "gt.pfm")
    same = (np.isinf(a) & np.isinf(b)) | (np.abs(a - b) < 1e-3)
    assert same.mean() > 0.999
    la, lb = read_image(scene / "000000" / "left.png"), read_image(tmp_path / "000000" / "left.png")
    assert (np.abs(la.astype(int) - lb) <= 2).mean() > 0.999
    oa = json.loads((scene / "000000" / "objects.json").read_text())
    ob = json.loads((tmp_path / "000000" / "objects.json").read_text())
    assert [o["class"] for o in oa] == [o["class"] for o in ob]
    assert np.allclose([o["t_cam_m"] for o in oa], [o["t_cam_m"] for o in ob], atol=1e-5)


@pytest.mark.slow
def test_killed_run_resumes_to_the_same_dataset(tmp_path):
    import signal
    import subprocess
    import sys
    import time

    cmd = [sys.executable, "-m", "rapnet", "render", "--family", "flying", "--count", "12", "--seed", "2",
           "--size", "160x120", "--no-progress", "--lean"]
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    subprocess.run(cmd + ["--out", str(tmp_path / "whole")], check=True, env=env, capture_output=True, timeout=300)
    proc = subprocess.Popen(cmd + ["--out", str(tmp_path / "cut")], env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while time.time() < deadline and len(list((tmp_path / "cut").glob("0*"))) < 2:
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    done_before = len(list((tmp_path / "cut").glob("0*")))
    assert 2 <= done_before < 12
    res = subprocess.run(cmd + ["--out", str(tmp_path / "cut")], check=True, env=env, capture_output=True,
                         text=True, timeout=300)
    assert f"{done_before} already there" in res.stdout
    assert _digest(tmp_path / "whole") == _digest(tmp_path / "cut")

