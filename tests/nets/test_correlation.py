"""Correlation against a direct loop, masking, and the cost volume of the learned cost."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from rapnet.errors import ShapeError, ValueRangeError
from rapnet.nets import LuoCost, LuoNet, correlate, correlate_strip, scores_to_cost
from rapnet.train.synthetic import textured_pair


def _loop(fl, fr, d_min, d_max):
    b, c, h, w = fl.shape
    out = torch.full((b, h, w, d_max - d_min), float("-inf"))
    for i, d in enumerate(range(d_min, d_max)):
        for x in range(w):
            if 0 <= x - d < w:
                out[:, :, x, i] = (fl[:, :, :, x] * fr[:, :, :, x - d]).sum(1)
    return out


@pytest.mark.parametrize("d_min,d_max,block", [(0, 6, 4), (2, 9, 64), (-2, 3, 3)])
def test_correlate_matches_loop(d_min, d_max, block):
    torch.manual_seed(1)
    fl, fr = torch.randn(2, 5, 3, 11), torch.randn(2, 5, 3, 11)
    got = correlate(fl, fr, d_min, d_max, block)
    want = _loop(fl, fr, d_min, d_max)
    assert torch.equal(torch.isinf(got), torch.isinf(want))
    fin = torch.isfinite(want)
    assert torch.allclose(got[fin], want[fin], atol=1e-5)


def test_correlate_is_differentiable():
    fl = torch.randn(1, 3, 2, 6, requires_grad=True)
    strip = torch.randn(1, 3, 2, 6 + 4 - 1, requires_grad=True)
    correlate_strip(fl, strip, 4, block=4).sum().backward()
    assert fl.grad is not None and strip.grad is not None and torch.isfinite(fl.grad).all()


def test_bad_shapes():
    with pytest.raises(ShapeError, match="right strip must be"):
        correlate_strip(torch.zeros(1, 2, 3, 4), torch.zeros(1, 2, 3, 4), 3)
    with pytest.raises(ValueRangeError, match="d_min < d_max"):
        correlate(torch.zeros(1, 2, 3, 4), torch.zeros(1, 2, 3, 4), 3, 3)
    with pytest.raises(ValueRangeError, match="unknown cost output"):
        scores_to_cost(torch.zeros(2, 3), "softmax")


def test_scores_to_cost():
    s = torch.tensor([[0.0, 1.0, float("-inf")], [float("-inf")] * 3])
    c = scores_to_cost(s, "neg_log_softmax")
    p = torch.softmax(torch.tensor([0.0, 1.0]), 0)
    assert torch.allclose(c[0, :2], -p.log()) and torch.isinf(c[0, 2])
    assert torch.isinf(c[1]).all()  # no possible disparity: +inf, not NaN
    assert torch.equal(scores_to_cost(s, "neg_score")[0, :2], torch.tensor([0.0, -1.0]))
    assert torch.allclose(scores_to_cost(s, "one_minus_prob")[0, :2], 1 - p)


def test_cost_volume_conventions():
    rng = np.random.default_rng(0)
    left, right, gt, nonocc = textured_pair(rng, 16, 24, 2, 5)
    cv = LuoCost(LuoNet("luo9n"))(left, right, 1, 7)
    assert cv.cost.shape == (16, 24, 6) and cv.cost.dtype == np.float32 and cv.d_min == 1
    x = np.arange(24)[:, None]
    d = np.arange(1, 7)[None, :]
    outside = np.broadcast_to(x - d < 0, (16, 24, 6))
    assert np.isinf(cv.cost[outside]).all() and np.isfinite(cv.cost[~outside]).all()


def test_registered_as_luo(tmp_path):
    from rapnet.cost import compute_cost, cost_parameters
    from rapnet.nets import save_weights

    assert {"weights", "preset", "output", "scale"} <= set(cost_parameters("luo"))
    torch.manual_seed(0)
    net = LuoNet("luo9n").eval()
    p = save_weights(tmp_path / "w.safetensors", net)
    rng = np.random.default_rng(2)
    left, right, _, _ = textured_pair(rng, 12, 20, 1, 4)
    cv = compute_cost("luo", left, right, 0, 5, weights=str(p), device="cpu", scale=2.0)
    want = LuoCost(net)(left, right, 0, 5)
    assert np.allclose(cv.cost, want.cost * 2.0, atol=1e-5)


def test_box_aggregate_ignores_inf():
    from rapnet.nets.cost import box_aggregate

    c = torch.arange(12, dtype=torch.float32).reshape(1, 4, 3)  # (H=1, W=4, D=3)
    c[0, 0, 1:] = float("inf")
    out = box_aggregate(c, 3)
    assert torch.isinf(out[0, 0, 1:]).all()
    # pixel 1, disparity 1: mean of pixels 0..2 without the +inf one -> (4 + 7) / 2
    assert float(out[0, 1, 1]) == 5.5
    assert float(out[0, 1, 0]) == (0 + 3 + 6) / 3 and float(out[0, 3, 2]) == (8 + 11) / 2
