"""MoCo-DT (paper Sec. "Momentum Contrastive Learning"): dynamic momentum and Top-K hard negatives.

After facebookresearch/moco `moco/builder.py`: the key encoder is a momentum copy of the query model,
the queue of keys and its pointer are registered buffers (they are saved with the state dict), and
the momentum update and the enqueue are separate `@torch.no_grad()` methods. What MoCo-DT adds:
- the momentum m follows training progress t/T in three stages, m_e / m_m / m_l (`momentum_at`);
- only the Top-K negatives of the queue most similar to the query enter L_moco (`top_k_hard_negatives`).
The queue also keeps the training-set index of every key, so DCL can look up each queued key's
*current* pseudo-label (`queue_labels`) and stays right after every re-clustering, and so the negatives
can leave out keys of the query's own track: Social-GAN windows overlap (stride one frame), so the
queue holds near-copies of a query from the same agent, which Top-K mining would pick first as its
"hardest negatives". The training loop sets `moco.sample_groups = target_track_groups(train_set)` to exclude them;
without it only the query's own older key is excluded.
"""

from __future__ import annotations

import copy

import torch
from torch import nn
from torch.nn import functional as F

from amdcli.model.config import ContrastiveConfig


def unwrap(model: nn.Module) -> nn.Module:
    """The module inside a DistributedDataParallel wrapper (or the model itself)."""
    return getattr(model, "module", model)


@torch.no_grad()
def concat_all_gather(tensor: torch.Tensor) -> torch.Tensor:
    """Concatenate `tensor` from every process along dim 0 (itself when not distributed); no gradient."""
    if not (torch.distributed.is_available() and torch.distributed.is_initialized()):
        return tensor
    parts = [torch.empty_like(tensor) for _ in range(torch.distributed.get_world_size())]
    torch.distributed.all_gather(parts, tensor.contiguous())
    return torch.cat(parts, dim=0)


def momentum_schedule(progress: float, m_early: float, m_mid: float, m_late: float,
                      boundaries: tuple[float, float] | list[float]) -> float:
    """m_e while t/T < b1, m_m while b1 <= t/T < b2, m_l from b2 on (a boundary opens the later stage)."""
    b1, b2 = boundaries
    if progress < b1:
        return m_early
    return m_mid if progress < b2 else m_late


def top_k_hard_negatives(q: torch.Tensor, queue: torch.Tensor, k: int,
                         exclude: torch.Tensor | None = None) -> torch.Tensor:
    """Paper Eq. 5: sim(q, k-) for the K queue keys most similar to each query.

    q [B, D], queue [Q, D] (unit length), exclude [B, Q] bool (e.g. the query's own older key,
    which is no negative) -> [B, min(K, Q)] similarities, differentiable w.r.t. q. k <= 0: all of Q.
    """
    sim = q @ queue.T                                                        # [B, Q]
    if exclude is not None:
        sim = sim.masked_fill(exclude, float("-inf"))
    if k <= 0 or k >= sim.shape[1]:
        return sim
    return sim.topk(k, dim=1, sorted=False).values                           # [B, K]


def target_track_groups(samples) -> torch.Tensor:
    """[S] long for a SampleSet: one id per target track (scene, target agent id), shared by all the
    overlapping windows of one agent."""
    return torch.from_numpy(samples.track_groups())


class MoCoDT(nn.Module):
    """Key encoder (momentum copy of the query AMDModel) and the queue of keys [Q, D]."""

    def __init__(self, query_model: nn.Module, cfg: ContrastiveConfig):
        super().__init__()
        query_model = unwrap(query_model)
        self.cfg = cfg
        self.key_encoder = copy.deepcopy(query_model)
        for p in self.key_encoder.parameters():
            p.requires_grad_(False)
        self.key_encoder.eval()
        dim = query_model.cfg.embedding_dim
        self.register_buffer("queue", F.normalize(torch.randn(cfg.queue_size, dim), dim=1))   # [Q, D]
        self.register_buffer("queue_index", torch.full((cfg.queue_size,), -1, dtype=torch.long))  # [Q], -1 = empty
        self.register_buffer("queue_ptr", torch.zeros(1, dtype=torch.long))
        self.sample_groups: torch.Tensor | None = None   # [S] long track id per training sample (not saved)

    def train(self, mode: bool = True) -> "MoCoDT":
        """The key encoder always runs in eval mode (no dropout: keys are targets, not samples)."""
        super().train(mode)
        self.key_encoder.eval()
        return self

    def momentum_at(self, progress: float) -> float:
        """The momentum coefficient at training progress t/T in [0, 1]."""
        c = self.cfg
        return momentum_schedule(progress, c.m_early, c.m_mid, c.m_late, c.stage_boundaries)

    @torch.no_grad()
    def update_key_encoder(self, query_model: nn.Module, m: float) -> None:
        """theta_k <- m theta_k + (1 - m) theta_q."""
        q_params = list(unwrap(query_model).parameters())
        k_params = list(self.key_encoder.parameters())
        torch._foreach_mul_(k_params, m)
        torch._foreach_add_(k_params, [p.detach() for p in q_params], alpha=1.0 - m)

    @torch.no_grad()
    def keys(self, batch, target_hist: torch.Tensor | None = None,
             target_hist_mask: torch.Tensor | None = None) -> torch.Tensor:
        """Key embeddings of a (possibly augmented) view: -> [B, D], unit length, no gradient."""
        return self.key_encoder.encode(batch, target_hist, target_hist_mask)

    @torch.no_grad()
    def enqueue(self, keys: torch.Tensor, index: torch.Tensor | None = None) -> None:
        """Replace the oldest keys by `keys` [B, D] (gathered from every process under DDP), remembering
        each key's training-set `index` [B] (-1 where unknown)."""
        if index is None:
            index = torch.full((keys.shape[0],), -1, dtype=torch.long, device=keys.device)
        keys, index = concat_all_gather(keys), concat_all_gather(index.to(torch.long))
        q = self.queue.shape[0]
        keys, index = keys[-q:], index[-q:]
        pos = (int(self.queue_ptr) + torch.arange(keys.shape[0], device=keys.device)) % q   # [B]
        self.queue[pos] = keys.to(self.queue.dtype)
        self.queue_index[pos] = index
        self.queue_ptr[0] = (int(self.queue_ptr) + keys.shape[0]) % q

    def negative_exclusion(self, index: torch.Tensor) -> torch.Tensor:
        """[B, Q] bool: queue keys that are no negatives for the queries at training-set `index` [B]:
        their own older keys, and (with `sample_groups` set) every key of the same target track."""
        same = self.queue_index[None] == index[:, None]                          # [B, Q]
        if self.sample_groups is None:
            return same
        groups = self.sample_groups.to(index.device)
        filled = self.queue_index >= 0
        q_group = torch.where(filled, groups[self.queue_index.clamp(min=0, max=len(groups) - 1)],
                              torch.full_like(self.queue_index, -1))             # [Q]
        return same | ((q_group[None] == groups[index][:, None]) & filled[None])

    def queue_labels(self, pseudo_labels: torch.Tensor) -> torch.Tensor:
        """The current pseudo-label [Q] of every queued key (-1 for empty slots), from labels [S]."""
        idx = self.queue_index
        if pseudo_labels.numel() == 0:
            return torch.full_like(idx, -1)
        ok = (idx >= 0) & (idx < pseudo_labels.shape[0])
        return torch.where(ok, pseudo_labels[idx.clamp(min=0, max=pseudo_labels.shape[0] - 1)],
                           torch.full_like(idx, -1))
