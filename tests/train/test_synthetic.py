"""The synthetic pair generator: its ground truth is exact."""

from __future__ import annotations

import numpy as np

from rapnet.io import open_dataset
from rapnet.train.synthetic import textured_pair, write_synthetic_dataset


def test_gt_is_exact(rng):
    left, right, gt, nonocc = textured_pair(rng, 20, 30, 2, 6)
    ys, xs = np.nonzero(nonocc)
    assert len(ys) > 0.6 * gt.size
    xr = (xs - gt[ys, xs]).astype(int)
    assert np.array_equal(left[ys, xs], right[ys, xr])
    # some background pixels are occluded by the foreground, and x - d < 0 is never valid
    assert (~nonocc & (gt == 2)).sum() > 0
    assert not nonocc[:, :2].any()


def test_dataset_folder(tmp_path):
    write_synthetic_dataset(tmp_path / "syn", 3, seed=1, max_disp=8)
    samples = open_dataset(tmp_path / "syn")
    assert len(samples) == 3 and samples[0].ndisp == 8
    s = samples[0]
    assert s.gt.shape == s.left.shape[:2] and s.nonocc.dtype == bool
