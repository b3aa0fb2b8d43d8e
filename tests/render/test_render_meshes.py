"""Procedural meshes are closed and wound outwards (positive volume by the divergence theorem)."""

import numpy as np
import pytest

from rapnet.render.meshes import blob_mesh, outward_faces, torus_mesh


def _volume(v, f):
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def _closed(f):
    edges = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    return bool((counts == 2).all())


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_torus_volume_and_closure(seed):
    v, f, info = torus_mesh(np.random.default_rng(seed), 0.1, n_u=96, n_v=48)
    ratio = info["tube_ratio"]
    R, r = 0.1 / (1 + ratio), 0.1 * ratio / (1 + ratio)
    assert _closed(f)
    assert _volume(v, f) == pytest.approx(2 * np.pi**2 * R * r * r, rel=0.01)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_blob_is_closed_and_outward(seed):
    v, f, _ = blob_mesh(np.random.default_rng(seed), 0.05)
    assert _closed(f)
    assert _volume(v, f) > 0
    assert np.linalg.norm(v, axis=1).max() <= 0.05 * 1.0001
    flipped = outward_faces(v, f[:, ::-1], np.zeros((len(f), 3)))
    np.testing.assert_array_equal(np.sort(flipped, axis=1), np.sort(f, axis=1))
    assert _volume(v, flipped) == pytest.approx(_volume(v, f))
