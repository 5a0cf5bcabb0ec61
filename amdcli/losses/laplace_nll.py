"""L_reg: winner-takes-all Laplace negative log-likelihood (HiVT's regression loss)."""

from __future__ import annotations

import torch


def laplace_nll(loc: torch.Tensor, scale: torch.Tensor, gt: torch.Tensor, mask: torch.Tensor,
                winner: torch.Tensor) -> torch.Tensor:
    """Mean NLL of the ground truth under the winning mode's per-step Laplace (x and y independent).

    loc, scale [B, K, T_f, 2], gt [B, T_f, 2], mask [B, T_f] bool, winner [B] long -> scalar.
    -log p = log(2 b) + |y - mu| / b per axis, summed over the axes, averaged over each sample's
    valid steps, then over the samples that have one.
    """
    b = torch.arange(loc.shape[0], device=loc.device)
    mu, s = loc[b, winner], scale[b, winner]                                 # [B, T_f, 2]
    nll = (torch.log(2.0 * s) + (gt - mu).abs() / s).sum(-1)                 # [B, T_f]
    m = mask.to(nll.dtype)
    steps = m.sum(-1)                                                        # [B]
    per_sample = (nll * m).sum(-1) / steps.clamp(min=1.0)                    # [B]
    has = (steps > 0).to(nll.dtype)
    return (per_sample * has).sum() / has.sum().clamp(min=1.0)
