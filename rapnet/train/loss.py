"""Luo's loss and the dense forward pass of one training batch.

The loss is the cross-entropy between the softmax over the ``D`` disparities and a soft
target that puts 0.5 / 0.2 / 0.05 at 0 / +-1 / +-2 pixels of the rounded true disparity
(Luo, Schwing & Urtasun 2016); masked pixels (target -1) do not count.
"""

from __future__ import annotations

import torch

from rapnet.errors import ShapeError
from rapnet.nets.correlation import correlate_strip

__all__ = ["SOFT_TARGET", "DenseScorer", "luo_loss", "wta_accuracy"]

#: weight of the target distribution at offsets -2..2 px of the true disparity
SOFT_TARGET = (0.05, 0.2, 0.5, 0.2, 0.05)


class DenseScorer(torch.nn.Module):
    """The training forward pass as one module (so DDP wraps a single forward call).

    Args:
        net: a LuoNet; its tower is shared by both views.
        ndisp: D.
    """

    def __init__(self, net, ndisp: int) -> None:
        super().__init__()
        self.net, self.ndisp = net, int(ndisp)

    def forward(self, left: torch.Tensor, right: torch.Tensor,
                inside: torch.Tensor | None = None) -> torch.Tensor:
        """Dense scores of a batch of crops: (B, h, w, D), -inf where not ``inside``.

        Args:
            left: (B, Cin, h + R - 1, w + R - 1) crops.
            right: (B, Cin, h + R - 1, w + D - 1 + R - 1) strips.
            inside: (B, w, D) bool, or None for all inside.
        """
        return self.scores(self.net.features_valid(left), self.net.features_valid(right), inside)

    def scores(self, fl: torch.Tensor, fr: torch.Tensor, inside: torch.Tensor | None = None) -> torch.Tensor:
        """The scores of the tower's features of the crops (``fl``) and strips (``fr``), as :meth:`forward`."""
        s = correlate_strip(fl, fr, self.ndisp)
        if inside is not None:
            s = s.masked_fill(~inside[:, None, :, :], float("-inf"))
        return s


def luo_loss(scores: torch.Tensor, target: torch.Tensor) -> tuple[torch.Tensor, int]:
    """Soft-target cross-entropy.

    Args:
        scores: (B, h, w, D) scores (-inf = impossible disparity).
        target: (B, h, w) int64 disparity index, -1 = masked.

    Returns:
        (mean loss over supervised pixels (0 if none, still differentiable), number of them).
    """
    if scores.shape[:3] != target.shape:
        raise ShapeError(f"scores {tuple(scores.shape)} and target {tuple(target.shape)} disagree")
    D = scores.shape[-1]
    logp = torch.log_softmax(scores, dim=-1)
    logp = logp.masked_fill(torch.isinf(logp), 0.0)  # impossible disparities get no weight anyway
    sup = target >= 0
    n = int(sup.sum())
    total = scores.new_zeros(())
    for k, wk in zip(range(-2, 3), SOFT_TARGET):
        idx = target + k
        ok = sup & (idx >= 0) & (idx < D)
        picked = torch.gather(logp, -1, idx.clamp(0, D - 1)[..., None])[..., 0]
        total = total - wk * (picked * ok).sum()
    return total / max(n, 1), n


@torch.no_grad()
def wta_accuracy(scores: torch.Tensor, target: torch.Tensor, tol: int = 2) -> float:
    """Fraction of supervised pixels whose best-scoring disparity is within ``tol`` px."""
    sup = target >= 0
    if not sup.any():
        return float("nan")
    best = scores.argmax(-1)
    return float(((best - target).abs() <= tol)[sup].float().mean())
