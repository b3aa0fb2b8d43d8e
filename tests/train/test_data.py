"""Dense crops: the same features and scores as the full-image cost, exact targets."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from rapnet.errors import DatasetError, ShapeError
from rapnet.nets import LuoNet, correlate
from rapnet.nets.luo import prepare_image
from rapnet.train.config import AugmentConfig
from rapnet.train.data import CropSampler, Scene, find_scenes, load_scene, split_scenes
from rapnet.train.loss import DenseScorer
from rapnet.train.synthetic import textured_pair, write_synthetic_dataset

NO_AUG = AugmentConfig(enabled=False)


def _scene(rng, h=24, w=40, d_bg=2, d_fg=6):
    left, right, gt, nonocc = textured_pair(rng, h, w, d_bg, d_fg)
    return Scene(left / 255.0, right / 255.0, gt, nonocc, "syn"), left, right


def test_crop_scores_equal_full_image(rng):
    torch.manual_seed(0)
    net = LuoNet("luo9n").eval()
    scene, left, right = _scene(rng)
    D = 8
    sampler = CropSampler([[scene]], None, 9, 10, 12, D, NO_AUG)
    cl, cr, t, inside = sampler.crop(scene, np.random.default_rng(5))
    with torch.no_grad():
        s = DenseScorer(net, D)(torch.from_numpy(cl)[None, None].float(),
                                torch.from_numpy(cr)[None, None].float(),
                                torch.from_numpy(inside)[None])[0]
        fl = net(prepare_image(left.astype(np.float32) / 255.0))
        fr = net(prepare_image(right.astype(np.float32) / 255.0))
        full = correlate(fl, fr, 0, D)[0]
    # locate the crop: the generator's first two draws after augmentation are y0, x0
    r2 = np.random.default_rng(5)
    y0 = int(r2.integers(0, 24 - 10 + 1))
    x0 = int(r2.integers(0, 40 - 12 + 1))
    want = full[y0:y0 + 10, x0:x0 + 12]
    assert torch.equal(torch.isinf(s), torch.isinf(want))
    fin = torch.isfinite(want)
    assert torch.allclose(s[fin], want[fin], atol=1e-3)
    gt = scene.gt[y0:y0 + 10, x0:x0 + 12]
    ok = scene.valid[y0:y0 + 10, x0:x0 + 12]
    assert np.array_equal(t[ok & (np.arange(12)[None] + x0 - gt >= 0)], gt[ok & (np.arange(12)[None] + x0 - gt >= 0)].astype(int))
    assert (t[~ok] == -1).all()


def test_crop_larger_than_image_is_clear(rng):
    scene, _, _ = _scene(rng, 16, 20)
    with pytest.raises(ShapeError, match="crop 20x12 .* larger than scene"):
        CropSampler([[scene]], None, 9, 20, 12, 8, NO_AUG)


def test_targets_beyond_range_are_masked(rng):
    scene, _, _ = _scene(rng, 16, 30, 2, 9)
    sampler = CropSampler([[scene]], None, 9, 16, 30, 8, NO_AUG)
    _, _, t, _ = sampler.crop(scene, np.random.default_rng(0))
    assert (t[scene.gt == 9] == -1).all() and (t[scene.valid & (scene.gt == 2)] == 2).all()


def test_batch_shapes_and_augmentation(rng):
    scene, _, _ = _scene(rng)
    sampler = CropSampler([[scene], [scene]], [1.0, 3.0], 9, 8, 10, 6, AugmentConfig())
    b = sampler.sample(np.random.default_rng(0), 3)
    assert b.left.shape == (3, 1, 16, 18) and b.right.shape == (3, 1, 16, 23)
    assert b.target.shape == (3, 8, 10) and b.inside.shape == (3, 10, 6)
    b2 = sampler.sample(np.random.default_rng(0), 3)
    assert torch.equal(b.left, b2.left)  # same generator state, same batch


def test_folder_without_gt(tmp_path):
    write_synthetic_dataset(tmp_path / "d", 2)
    (tmp_path / "d" / "scene0000" / "gt.pfm").unlink()
    with pytest.raises(DatasetError, match="no ground truth"):
        load_scene(tmp_path / "d" / "scene0000")
    (tmp_path / "empty").mkdir()
    with pytest.raises(DatasetError, match="no scenes"):
        find_scenes(tmp_path / "empty")
    assert len(find_scenes(tmp_path / "d")) == 2


def test_split_is_deterministic():
    paths = [f"s{i}" for i in range(20)]
    tr, va = split_scenes(paths, 0.1)
    assert va == ["s9", "s19"] and len(tr) == 18 and not set(tr) & set(va)


def test_vshift_moves_the_right_view_by_subpixel_rows(rng):
    """A right view shifted by dy is read at rows y + dy: an integer dy is a row shift, a half
    pixel the mean of two rows; the left view and the targets do not move."""
    scene, _, _ = _scene(rng, 30, 40)
    flat = AugmentConfig(gain=0, bias=0, gamma=0, noise=0, blur_prob=0, vflip_prob=0)
    img = np.asarray(scene.right, np.float32)
    sampler = CropSampler([[scene]], None, 9, 8, 10, 6, flat)
    ys, xs = np.arange(5, 15), np.arange(10, 20)
    norm = lambda w: (w - img[::3, ::3].mean()) / img[::3, ::3].std()  # noqa: E731
    one = sampler._view(img, ys, xs, np.random.default_rng(0), 1.0)
    assert np.allclose(one, norm(img[6:16, 10:20]), atol=1e-5)
    half = sampler._view(img, ys, xs, np.random.default_rng(0), 0.5)
    assert np.allclose(half, norm((img[5:15, 10:20] + img[6:16, 10:20]) / 2), atol=1e-5)
    a = CropSampler([[scene]], None, 9, 8, 10, 6, flat).crop(scene, np.random.default_rng(3))
    b = CropSampler([[scene]], None, 9, 8, 10, 6, AugmentConfig(gain=0, bias=0, gamma=0, noise=0,
                    blur_prob=0, vflip_prob=0, vshift=2.0)).crop(scene, np.random.default_rng(3))
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[2], b[2]) and not np.allclose(a[1], b[1])


def test_occlusion_pastes_one_flat_box_into_the_right_view_only(rng):
    scene, _, _ = _scene(rng, 30, 40)
    kw = dict(gain=0, bias=0, gamma=0, noise=0, blur_prob=0, vflip_prob=0)
    a = CropSampler([[scene]], None, 9, 8, 10, 6, AugmentConfig(**kw)).crop(scene, np.random.default_rng(3))
    b = CropSampler([[scene]], None, 9, 8, 10, 6, AugmentConfig(occlude_prob=1.0, **kw)).crop(
        scene, np.random.default_rng(3))
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[2], b[2])
    changed = ~np.isclose(a[1], b[1])
    rows, cols = np.nonzero(changed)
    assert changed.any()
    box = b[1][rows.min():rows.max() + 1, cols.min():cols.max() + 1]
    assert np.allclose(box, box.flat[0])  # one flat box, one value


def test_shortcut_removers_are_checked():
    with pytest.raises(Exception, match="vshift"):
        AugmentConfig(vshift=9)
    with pytest.raises(Exception, match="occlude_prob"):
        AugmentConfig(occlude_prob=1.5)
