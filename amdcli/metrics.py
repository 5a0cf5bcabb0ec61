"""Trajectory metrics as the field defines them: minADE_k, minFDE_k and the nuScenes miss rate MR_k.

All functions take torch tensors (numpy callers convert with `torch.as_tensor`):
pred [S, K, T, 2] with modes in ranking order (first = ranked first), gt [S, T, 2], mask [S, T] bool
(True where the ground truth exists). `k=None` means all K modes; `k` larger than K is clipped to K.

Masked steps: ADE averages over the valid steps only, FDE is taken at the last VALID step, and the
miss rate's maximum runs over valid steps only. A sample with no valid future step has NaN ADE/FDE
and never misses; evaluation drops such samples before averaging.

MR_k follows nuscenes-devkit (`nuscenes.eval.prediction.metrics.miss_max_distances`): a mode misses
when its maximum point-wise error is at least `threshold_m` (the devkit compares with `>=`; for real
data this equals `>` almost surely), and the sample misses when every one of its first k modes misses.
"""

from __future__ import annotations

import torch


def _top_k(pred: torch.Tensor, k: int | None) -> torch.Tensor:
    if k is not None and k < 1:
        raise ValueError(f"k must be >= 1, got {k}")
    return pred if k is None else pred[:, :k]                     # [S, k, T, 2]


def displacement(pred: torch.Tensor, gt: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Point-wise L2 error of every mode: pred [S,K,T,2], gt [S,T,2], mask [S,T] -> [S,K,T] (0 where masked)."""
    err = torch.linalg.vector_norm(pred - gt[:, None], dim=-1)   # [S, K, T]
    return torch.where(mask[:, None].bool(), err, torch.zeros((), dtype=err.dtype, device=err.device))


def ade(pred: torch.Tensor, gt: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Average displacement error of every mode over the valid steps: -> [S, K] (NaN with no valid step)."""
    mask = mask.bool()
    n = mask.sum(-1, keepdim=True).to(pred.dtype)                 # [S, 1]
    return displacement(pred, gt, mask).sum(-1) / n               # [S, K]; 0/0 = NaN


def at_last_valid(err: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """err [S, K, T] at each sample's last valid step -> [S, K] (NaN where no step is valid)."""
    steps = torch.arange(mask.shape[-1], device=mask.device)      # [T]
    last = torch.where(mask, steps, -1).amax(-1)                  # [S], -1 = none valid
    idx = last.clamp(min=0)[:, None, None].expand(-1, err.shape[1], 1)
    out = err.gather(-1, idx)[..., 0]                             # [S, K]
    return torch.where((last >= 0)[:, None], out, torch.full_like(out, float("nan")))


def fde(pred: torch.Tensor, gt: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Final displacement error of every mode at the last valid step: -> [S, K] (NaN with no valid step)."""
    mask = mask.bool()
    return at_last_valid(displacement(pred, gt, mask), mask)


def mode_errors(pred: torch.Tensor, gt: torch.Tensor, mask: torch.Tensor) -> tuple[torch.Tensor, ...]:
    """(ADE, FDE, max error) of every mode from one displacement pass -> three [S, K] tensors.

    For evaluating many k at once: minADE_k = ade[:, :k].amin(-1), MR_k = (max[:, :k] >= thr).all(-1).
    """
    mask = mask.bool()
    err = displacement(pred, gt, mask)                            # [S, K, T]
    n = mask.sum(-1, keepdim=True).to(err.dtype)                  # [S, 1]
    return err.sum(-1) / n, at_last_valid(err, mask), err.amax(-1)


def min_ade(pred: torch.Tensor, gt: torch.Tensor, mask: torch.Tensor, k: int | None = None) -> torch.Tensor:
    """minADE_k: the lowest ADE among the k first modes -> [S]."""
    return ade(_top_k(pred, k), gt, mask).amin(-1)


def min_fde(pred: torch.Tensor, gt: torch.Tensor, mask: torch.Tensor, k: int | None = None) -> torch.Tensor:
    """minFDE_k: the lowest FDE among the k first modes -> [S]."""
    return fde(_top_k(pred, k), gt, mask).amin(-1)


def miss_rate(pred: torch.Tensor, gt: torch.Tensor, mask: torch.Tensor, k: int | None = None,
              threshold_m: float = 2.0) -> torch.Tensor:
    """MR_k per sample -> [S] bool: True when all k first modes have max error >= threshold_m."""
    worst = displacement(_top_k(pred, k), gt, mask).amax(-1)      # [S, k]
    return (worst >= threshold_m).all(-1)
