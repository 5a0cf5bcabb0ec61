"""Winner-takes-all: the mode closest to the ground truth, the one the regression terms train,
and the soft mode targets of HiVT (a softmax over the modes' negative errors)."""

from __future__ import annotations

import torch


def mode_errors(loc: torch.Tensor, gt: torch.Tensor, mask: torch.Tensor, metric: str = "ade") -> torch.Tensor:
    """loc [B, K, T_f, 2], gt [B, T_f, 2], mask [B, T_f] bool -> [B, K] error of every mode, metres.

    metric "ade": mean L2 error over the valid steps; "fde": L2 error at the last valid step.
    A sample without any valid future step gets 0 for every mode (the losses give it zero weight).
    """
    err = torch.linalg.vector_norm(loc - gt[:, None], dim=-1)               # [B, K, T_f]
    m = mask[:, None].to(err.dtype)                                         # [B, 1, T_f]
    if metric == "ade":
        return (err * m).sum(-1) / m.sum(-1).clamp(min=1.0)                 # [B, K]
    if metric == "fde":
        t = mask.shape[1]
        last = (t - 1 - torch.flip(mask, dims=[1]).to(torch.int64).argmax(dim=1))  # [B] last valid step
        return err.gather(2, last[:, None, None].expand(-1, err.shape[1], 1))[..., 0] * m.amax(-1)  # [B, K]
    raise ValueError(f"winner metric must be 'ade' or 'fde', got {metric!r}")


def winner_mode(loc: torch.Tensor, gt: torch.Tensor, mask: torch.Tensor, metric: str = "ade") -> torch.Tensor:
    """-> [B] long index of the mode with the smallest error (mode 0 for a sample without future)."""
    return mode_errors(loc, gt, mask, metric).argmin(dim=1)


def soft_mode_targets(errors: torch.Tensor, temperature_m: float) -> torch.Tensor:
    """errors [B, K] metres -> [B, K] target probabilities softmax(-error / temperature)."""
    return torch.softmax(-errors / temperature_m, dim=1)
