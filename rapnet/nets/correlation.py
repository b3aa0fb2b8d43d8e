"""Correlation of left and right feature maps over a disparity range.

The score of disparity ``d`` at left pixel ``(x, y)`` is ``<fl[:, y, x], fr[:, y, x - d]>``.
It is computed as matrix products over blocks of columns of each row, plus a gather of
the ``D`` diagonals each block needs (per-row products beat a Python loop over
disparities; docs/performance.md), and it is differentiable, so training uses it too.

A *strip* is the right feature map cut so that strip column ``x + D - 1 - i`` holds the
right feature matched by left column ``x`` at disparity index ``i`` (``d = d_min + i``):
for full images :func:`right_strip` builds it by zero padding; a training crop cuts it
from the image directly.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

from rapnet.errors import ShapeError, ValueRangeError

__all__ = ["correlate_strip", "right_strip", "correlate", "valid_mask", "scores_to_cost"]


def correlate_strip(fl: torch.Tensor, strip: torch.Tensor, ndisp: int, block: int = 64) -> torch.Tensor:
    """Scores of ``ndisp`` disparities against a right strip.

    Args:
        fl: (B, C, H, W) left features.
        strip: (B, C, H, W + ndisp - 1) right features (see module docstring).
        ndisp: number of disparities D.
        block: columns per matrix product (memory ~ B*H*block*(block+D-1) floats).

    Returns:
        (B, H, W, D) scores; ``[..., x, i]`` pairs left x with strip column x + D - 1 - i.
    """
    if fl.dim() != 4 or strip.dim() != 4:
        raise ShapeError(f"expected 4-D features, got {tuple(fl.shape)} and {tuple(strip.shape)}")
    b, c, h, w = fl.shape
    if ndisp < 1:
        raise ValueRangeError(f"ndisp must be >= 1, got {ndisp}")
    if tuple(strip.shape) != (b, c, h, w + ndisp - 1):
        raise ShapeError(
            f"right strip must be {(b, c, h, w + ndisp - 1)} for left {tuple(fl.shape)} and "
            f"D={ndisp}, got {tuple(strip.shape)}"
        )
    left = fl.permute(0, 2, 3, 1)  # (B, H, W, C)
    right = strip.permute(0, 2, 1, 3)  # (B, H, C, W + D - 1)
    outs = []
    for x0 in range(0, w, block):
        x1 = min(w, x0 + block)
        bw = x1 - x0
        s = torch.matmul(left[:, :, x0:x1], right[..., x0:x1 + ndisp - 1])  # (B, H, bw, bw+D-1)
        a = torch.arange(bw, device=fl.device)[:, None]
        i = torch.arange(ndisp, device=fl.device)[None, :]
        idx = (a + ndisp - 1 - i).expand(b, h, bw, ndisp)
        outs.append(torch.gather(s, 3, idx))
    return torch.cat(outs, dim=2) if len(outs) > 1 else outs[0]


def right_strip(fr: torch.Tensor, d_min: int, d_max: int) -> torch.Tensor:
    """Strip of a full right feature map for disparities ``[d_min, d_max)``.

    (B, C, H, W) -> (B, C, H, W + D - 1), zeros where ``x - d`` leaves the image.
    """
    if d_max <= d_min:
        raise ValueRangeError(f"need d_min < d_max (range [d_min, d_max)), got {d_min}, {d_max}")
    return F.pad(fr, (d_max - 1, -d_min))


def valid_mask(width: int, d_min: int, d_max: int, device=None) -> torch.Tensor:
    """(W, D) bool: True where ``0 <= x - d < width`` for d = d_min + i."""
    x = torch.arange(width, device=device)[:, None]
    d = torch.arange(d_min, d_max, device=device)[None, :]
    return (x - d >= 0) & (x - d < width)


def correlate(fl: torch.Tensor, fr: torch.Tensor, d_min: int, d_max: int, block: int = 64) -> torch.Tensor:
    """Scores (B, H, W, D) of full left/right feature maps over ``[d_min, d_max)``;
    ``-inf`` where the right pixel leaves the image."""
    if fl.shape != fr.shape:
        raise ShapeError(f"left and right features differ: {tuple(fl.shape)} vs {tuple(fr.shape)}")
    s = correlate_strip(fl, right_strip(fr, d_min, d_max), d_max - d_min, block)
    ok = valid_mask(fl.shape[3], d_min, d_max, fl.device)
    return s.masked_fill(~ok, float("-inf"))


def scores_to_cost(scores: torch.Tensor, output: str = "neg_log_softmax") -> torch.Tensor:
    """Scores (higher = better, -inf = impossible) -> cost (lower = better, +inf impossible).

    Args:
        scores: (..., D).
        output: ``"neg_log_softmax"`` (the training loss's view: -log p(d)),
            ``"neg_score"`` (minus the raw dot product), or ``"one_minus_prob"`` (1 - p(d)).
    """
    impossible = torch.isneginf(scores)
    if output == "neg_score":
        cost = -scores
    elif output == "neg_log_softmax":
        cost = -torch.log_softmax(scores, dim=-1)
    elif output == "one_minus_prob":
        cost = 1.0 - torch.softmax(scores, dim=-1)
    else:
        raise ValueRangeError(
            f"unknown cost output {output!r}; expected neg_log_softmax, neg_score or one_minus_prob"
        )
    # a pixel with no possible disparity gives NaN in the softmax: +inf everywhere
    return cost.masked_fill(impossible, float("inf"))
