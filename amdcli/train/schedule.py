"""Learning-rate schedule: linear warm-up, then cosine decay to min_lr_ratio of the peak (per step)."""

from __future__ import annotations

import math

import torch


def warmup_cosine(total_steps: int, warmup_steps: int, min_lr_ratio: float):
    """The multiplier of the peak lr at optimiser step s (0-based), for LambdaLR."""
    warmup = min(warmup_steps, max(total_steps - 1, 0))

    def factor(step: int) -> float:
        if step < warmup:
            return (step + 1) / (warmup + 1)
        span = max(total_steps - warmup, 1)
        t = min((step - warmup) / span, 1.0)
        return min_lr_ratio + (1.0 - min_lr_ratio) * 0.5 * (1.0 + math.cos(math.pi * t))

    return factor


def make_scheduler(optimizer: torch.optim.Optimizer, total_steps: int, warmup_steps: int,
                   min_lr_ratio: float) -> torch.optim.lr_scheduler.LambdaLR:
    """LambdaLR over a plain function: its state_dict holds only numbers (weights_only-safe)."""
    return torch.optim.lr_scheduler.LambdaLR(optimizer, warmup_cosine(total_steps, warmup_steps, min_lr_ratio))
