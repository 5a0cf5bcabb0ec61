"""L_target: the direct regression term of L_task.

The paper names a "direct training loss L_target" without defining it. We take the winning mode's
average displacement error (the L2 distance to the ground truth, averaged over the valid future
steps): the evaluation metric minADE itself, scale-free. Why a second regression term next to the
Laplace NLL: the NLL weights every error by 1/b, so where the model grows its scales (exactly the
hard, long-tail samples) the gradient on the location fades; L_target keeps a location gradient
of unit size on every sample whatever the predicted uncertainty. `fde_weight` adds that much of the
winner's error at its last valid step (the FDE), for a loss that leans on the endpoint (off by default).
"""

from __future__ import annotations

import torch

from amdcli.metrics import at_last_valid
from amdcli.losses.masked_mean import step_then_sample_mean, valid_sample_mean


def target_loss(loc: torch.Tensor, gt: torch.Tensor, mask: torch.Tensor, winner: torch.Tensor,
                eps: float = 1e-6, fde_weight: float = 0.0) -> torch.Tensor:
    """loc [B, K, T_f, 2], gt [B, T_f, 2], mask [B, T_f] bool, winner [B] -> scalar mean ADE of the winners
    (+ fde_weight x their mean FDE).

    sqrt(d^2 + eps) instead of |d| keeps the gradient finite at a perfect prediction.
    """
    b = torch.arange(loc.shape[0], device=loc.device)
    d = loc[b, winner] - gt                                                  # [B, T_f, 2]
    err = torch.sqrt((d * d).sum(-1) + eps)                                  # [B, T_f]
    loss = step_then_sample_mean(err, mask)
    if fde_weight:
        fde = at_last_valid(err[:, None], mask)[:, 0].nan_to_num(0.0)          # [B], 0 without a valid step
        loss = loss + fde_weight * valid_sample_mean(fde, mask)
    return loss
