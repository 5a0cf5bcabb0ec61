"""L_cls: cross-entropy of the mode logits towards the winning mode."""

from __future__ import annotations

import torch
from torch.nn import functional as F


def mode_classification(logits: torch.Tensor, winner: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """logits [B, K], winner [B] long, mask [B, T_f] bool (samples without a valid future step are
    left out) -> scalar mean cross-entropy."""
    ce = F.cross_entropy(logits, winner, reduction="none")                  # [B]
    has = mask.any(-1).to(ce.dtype)
    return (ce * has).sum() / has.sum().clamp(min=1.0)
