"""Winner-takes-all: the mode closest to the ground truth, the one the regression terms train,
and the soft mode targets of HiVT (a softmax over the modes' negative errors)."""

from __future__ import annotations

import torch

from amdcli.metrics import ade, fde


def mode_errors(loc: torch.Tensor, gt: torch.Tensor, mask: torch.Tensor, metric: str = "ade") -> torch.Tensor:
    """loc [B, K, T_f, 2], gt [B, T_f, 2], mask [B, T_f] bool -> [B, K] error of every mode, metres.

    metric "ade": mean L2 error over the valid steps; "fde": L2 error at the last valid step (the
    evaluation's own `ade` / `fde`, amdcli/metrics.py).
    A sample without any valid future step gets 0 for every mode (the losses give it zero weight).
    """
    if metric not in ("ade", "fde"):
        raise ValueError(f"winner metric must be 'ade' or 'fde', got {metric!r}")
    err = (ade if metric == "ade" else fde)(loc, gt, mask)                  # [B, K], NaN without a valid step
    return torch.where(mask.any(-1, keepdim=True), err, torch.zeros_like(err))


def winner_mode(loc: torch.Tensor, gt: torch.Tensor, mask: torch.Tensor, metric: str = "ade") -> torch.Tensor:
    """-> [B] long index of the mode with the smallest error (mode 0 for a sample without future)."""
    return mode_errors(loc, gt, mask, metric).argmin(dim=1)


def soft_mode_targets(errors: torch.Tensor, temperature_m: float) -> torch.Tensor:
    """errors [B, K] metres -> [B, K] target probabilities softmax(-error / temperature)."""
    return torch.softmax(-errors / temperature_m, dim=1)
