"""The reductions every task loss shares: a mean over each sample's valid future steps, then over the
samples that have one (a sample without any valid future step carries zero weight)."""

from __future__ import annotations

import torch


def valid_sample_mean(per_sample: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """per_sample [B], mask [B, T_f] bool -> scalar mean over the samples with a valid future step."""
    has = mask.any(-1).to(per_sample.dtype)                                  # [B]
    return (per_sample * has).sum() / has.sum().clamp(min=1.0)


def step_then_sample_mean(per_step: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """per_step [B, T_f], mask [B, T_f] bool -> scalar: mean over each sample's valid steps, then
    `valid_sample_mean`."""
    m = mask.to(per_step.dtype)
    per_sample = (per_step * m).sum(-1) / m.sum(-1).clamp(min=1.0)           # [B]
    return valid_sample_mean(per_sample, mask)
