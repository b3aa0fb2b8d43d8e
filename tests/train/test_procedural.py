"""Procedural layered pairs: the disparity is exact where the pixel is visible in both views."""

from __future__ import annotations

import numpy as np
from scipy.ndimage import map_coordinates

from rapnet.io import open_dataset
from rapnet.train.procedural import procedural_pair, write_procedural_dataset


def test_visible_pixels_match_their_right_pixel():
    rng = np.random.default_rng(0)
    left, right, gt, ok = procedural_pair(rng, 60, 80, 16)
    assert left.shape == right.shape == gt.shape == ok.shape == (60, 80)
    assert ok.mean() > 0.5 and np.isfinite(gt[ok]).all()
    assert (gt[ok] >= 0).all() and (gt[ok] < 16).all()
    ys, xs = np.nonzero(ok)
    xr = xs - gt[ys, xs]
    assert (xr >= -0.5).all()
    err = np.abs(left[ys, xs].astype(float) - map_coordinates(right.astype(float), [ys, xr], order=1))
    # exact geometry; only the right view's linear resampling of the texture differs
    assert np.median(err) <= 2.0
    # a wrong disparity (off by 3 px) matches far worse
    bad = np.abs(left[ys, xs].astype(float) - map_coordinates(right.astype(float), [ys, xr - 3], order=1))
    assert np.median(bad) > 3 * max(np.median(err), 0.5)


def test_written_dataset_reads_back(tmp_path):
    write_procedural_dataset(tmp_path / "p", 2, seed=3, height=40, width=50, max_disp=8)
    s = open_dataset(tmp_path / "p")
    assert len(s) == 2 and s[0].ndisp == 8 and s[0].gt.shape == (40, 50)


def test_library_textures_keep_the_geometry_exact():
    left, right, gt, ok = procedural_pair(np.random.default_rng(5), 60, 80, 16, library=1.0)
    ys, xs = np.nonzero(ok)
    assert ok.mean() > 0.5 and left.std() > 5
    err = np.abs(left[ys, xs].astype(float) - map_coordinates(right.astype(float), [ys, xs - gt[ys, xs]], order=1))
    bad = np.abs(left[ys, xs].astype(float) - map_coordinates(right.astype(float), [ys, xs - gt[ys, xs] - 3], order=1))
    assert np.median(err) < np.median(bad)


def test_written_dataset_resumes_without_redrawing(tmp_path):
    root = write_procedural_dataset(tmp_path / "p", 2, seed=3, height=40, width=50, max_disp=8)
    first = (root / "proc00001" / "left.png").read_bytes()
    (root / "proc00001" / "meta.json").unlink()  # as if interrupted before the scene was complete
    stamp = (root / "proc00000" / "left.png").stat().st_mtime_ns
    write_procedural_dataset(tmp_path / "p", 3, seed=3, height=40, width=50, max_disp=8)
    assert (root / "proc00000" / "left.png").stat().st_mtime_ns == stamp
    assert (root / "proc00001" / "left.png").read_bytes() == first
    assert len(open_dataset(root)) == 3


def test_faint_textures_are_a_few_grey_levels_deep_and_keep_the_geometry_exact(monkeypatch):
    """Faint layers (noise or weave a few grey levels deep, or a grating over such noise): the
    fine structure that is not a grating's is at most a few grey levels, the geometry stays exact,
    and faint=0 never enters the faint branch (nor draws for it: the pairs of earlier versions)."""
    import cv2

    import rapnet.train.procedural as P
    from rapnet.train.procedural import _faint_texture

    for i in range(6):
        for kind in ("noise", "weave"):
            t = _faint_texture(np.random.default_rng([7, i]), 64, 96, kind) * 255.0
            assert (t - cv2.blur(t, (15, 15)))[8:-8, 8:-8].std() < 6.0   # a few grey levels deep
        t = _faint_texture(np.random.default_rng([7, i]), 64, 96, "grating") * 255.0
        assert np.median(np.ptp(t[:, :16], axis=1)) > 15.0               # bars of 20-75 levels
    def no_faint(*a, **k):
        raise AssertionError("faint=0 drew a faint texture")

    with monkeypatch.context() as m:
        m.setattr(P, "_faint_texture", no_faint)
        a = procedural_pair(np.random.default_rng(5), 60, 80, 16, faint=0.0)
        # with faint > 0 one uniform more is drawn per layer, so the stream (and the pair) differs
        b = procedural_pair(np.random.default_rng(5), 60, 80, 16, faint=1e-12)
    assert not np.array_equal(a[0], b[0])
    left, right, gt, ok = procedural_pair(np.random.default_rng(5), 60, 80, 16, faint=1.0)
    assert not np.array_equal(left, a[0])
    ys, xs = np.nonzero(ok)
    err = np.abs(left[ys, xs].astype(float) - map_coordinates(right.astype(float), [ys, xs - gt[ys, xs]], order=1))
    assert ok.mean() > 0.5 and np.median(err) <= 2.0
