"""L_reg: winner-takes-all Laplace negative log-likelihood (HiVT's regression loss)."""

from __future__ import annotations

import torch

from amdcli.losses.masked_mean import step_then_sample_mean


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
    return step_then_sample_mean(nll, mask)
