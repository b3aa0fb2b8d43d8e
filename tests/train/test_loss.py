"""Luo's soft-target loss: exact values on hand-made scores."""

from __future__ import annotations

import math

import torch

from rapnet.train.loss import SOFT_TARGET, luo_loss, wta_accuracy


def test_loss_uniform_scores():
    D = 7
    scores = torch.zeros(1, 1, 2, D)
    target = torch.tensor([[[3, -1]]])
    loss, n = luo_loss(scores, target)
    assert n == 1
    assert math.isclose(float(loss), sum(SOFT_TARGET) * math.log(D), rel_tol=1e-6)


def test_loss_at_border_and_masked_disparities():
    # target 0: only offsets 0, +1, +2 exist; disparity 3 is impossible (-inf)
    scores = torch.tensor([[[[2.0, 1.0, 0.0, float("-inf")]]]])
    loss, n = luo_loss(scores, torch.tensor([[[0]]]))
    logp = torch.log_softmax(torch.tensor([2.0, 1.0, 0.0]), 0)
    want = -(0.5 * logp[0] + 0.2 * logp[1] + 0.05 * logp[2])
    assert n == 1 and torch.allclose(loss, want)


def test_loss_gradient_and_no_pixels():
    scores = torch.randn(2, 3, 4, 9, requires_grad=True)
    loss, n = luo_loss(scores, torch.full((2, 3, 4), -1))
    assert n == 0 and float(loss.detach()) == 0.0
    loss.backward()
    assert torch.equal(scores.grad, torch.zeros_like(scores))


def test_wta_accuracy():
    s = torch.zeros(1, 1, 3, 6)
    s[0, 0, 0, 1] = s[0, 0, 1, 5] = s[0, 0, 2, 0] = 1
    assert math.isclose(wta_accuracy(s, torch.tensor([[[2, 2, -1]]])), 0.5)
