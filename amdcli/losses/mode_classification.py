"""L_cls: cross-entropy of the mode logits towards the winning mode (hard) or soft mode targets."""

from __future__ import annotations

import torch
from torch.nn import functional as F

from amdcli.losses.masked_mean import valid_sample_mean


def mode_classification(logits: torch.Tensor, target: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """logits [B, K]; target [B] long (the winning mode) or [B, K] probabilities (soft targets);
    mask [B, T_f] bool (samples without a valid future step are left out) -> scalar mean cross-entropy."""
    if target.dim() == 1:
        ce = F.cross_entropy(logits, target, reduction="none")              # [B]
    else:
        ce = -(target * F.log_softmax(logits, dim=1)).sum(1)                # [B]
    return valid_sample_mean(ce, mask)
