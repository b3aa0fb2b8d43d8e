"""The torch Dataset over rendered folders."""

import numpy as np
import pytest
import torch

from rapnet.errors import DatasetError, ShapeError
from rapnet.render import bundled_scene_path
from rapnet.render.dataset import RenderedStereoDataset


def test_bundled_scene_items():
    ds = RenderedStereoDataset(bundled_scene_path())
    assert len(ds) == 1
    it = ds[0]
    assert it["left"].shape == (3, 480, 640) and it["left"].dtype == torch.float32
    assert 0 <= float(it["left"].min()) and float(it["left"].max()) <= 1
    assert it["disp"].shape == (480, 640) and it["nonocc"].dtype == torch.bool
    d = it["disp"].numpy()
    assert np.isfinite(d[it["nonocc"].numpy()]).all()


def test_crops_are_aligned_and_repeatable():
    full = RenderedStereoDataset(bundled_scene_path())[0]
    ds = RenderedStereoDataset(bundled_scene_path(), crop=(64, 96), seed=3)
    a, b = ds[0], ds[0]
    assert a["left"].shape == (3, 64, 96) and a["disp"].shape == (64, 96)
    assert torch.equal(a["left"], b["left"])
    # find the crop in the full image: the same window of left and disparity
    L = full["left"].numpy()
    first = (L == a["left"].numpy()[:, :1, :1]).all(axis=0)[: 480 - 63, : 640 - 95]
    hits = [(y, x) for y, x in zip(*np.nonzero(first)) if np.array_equal(L[:, y:y + 64, x:x + 96], a["left"].numpy())]
    assert hits
    y, x = hits[0]
    np.testing.assert_array_equal(full["disp"].numpy()[y:y + 64, x:x + 96], a["disp"].numpy())
    ds.set_epoch(1)
    assert not torch.equal(ds[0]["left"], a["left"])


def test_gray_and_errors(tmp_path):
    g = RenderedStereoDataset(bundled_scene_path(), gray=True)[0]
    assert g["left"].shape == (1, 480, 640)
    with pytest.raises(DatasetError, match="no samples"):
        RenderedStereoDataset(tmp_path)
    with pytest.raises(ShapeError, match="does not fit"):
        RenderedStereoDataset(bundled_scene_path(), crop=(500, 100))[0]


def test_skip_unaccepted(tmp_path):
    import json
    import shutil

    for name, accepted in (("a", True), ("b", False)):
        shutil.copytree(bundled_scene_path() / "000000", tmp_path / name)
        meta = json.loads((tmp_path / name / "meta.json").read_text())
        meta["accepted"] = accepted
        (tmp_path / name / "meta.json").write_text(json.dumps(meta))
    assert len(RenderedStereoDataset(tmp_path)) == 2
    ds = RenderedStereoDataset(tmp_path, skip_unaccepted=True)
    assert [p.name for p in ds.samples] == ["a"]
