"""Multi-process training without code changes: torchrun detection, gloo on CPU, sharding, rank-0 writing.

`torchrun --nproc-per-node 2 -m amdcli.cli train ...` sets RANK / WORLD_SIZE / LOCAL_RANK / MASTER_ADDR /
MASTER_PORT; `init_from_env()` reads them and starts a process group (gloo on CPU, nccl on CUDA).
Without them every helper here degrades to the single-process case, so the loop has one code path.

Sharding (`shard_indices`): every rank draws the same permutation of the S training samples from the
(seed, epoch) pair and keeps every world-th element, after trimming the permutation to a multiple of the
world size, so all ranks run the same number of steps (DDP needs matching collective calls).

State shared across ranks: gradients (DDP all-reduce); the MoCo queue (MoCoDT.enqueue all-gathers every
rank's keys, so every rank holds the same queue); the feature bank (the loop all-gathers each step's
indices and embeddings); pseudo-labels (k-means on rank 0, broadcast). Per rank: the RNG streams of
dropout and augmentation (seeded with the rank; all saved in the checkpoint, `rank_rng`).
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np
import torch
import torch.distributed as dist

from amdcli.contrastive.moco_dt import concat_all_gather


@dataclass(frozen=True)
class DistInfo:
    """Where this process sits: rank among world_size processes (0 of 1 when not distributed)."""

    rank: int = 0
    world_size: int = 1
    local_rank: int = 0

    @property
    def is_distributed(self) -> bool:
        return self.world_size > 1

    @property
    def is_main(self) -> bool:
        """Only the main process (rank 0) writes files and draws progress bars."""
        return self.rank == 0


def launched_by_torchrun() -> bool:
    return "RANK" in os.environ and "WORLD_SIZE" in os.environ


def init_from_env(device: torch.device) -> DistInfo:
    """Start the process group torchrun asked for (idempotent); a plain launch gives DistInfo(0, 1, 0)."""
    if not launched_by_torchrun() or int(os.environ["WORLD_SIZE"]) <= 1:
        return DistInfo()
    if not dist.is_initialized():
        backend = "nccl" if device.type == "cuda" else "gloo"
        dist.init_process_group(backend=backend)
    return DistInfo(dist.get_rank(), dist.get_world_size(), int(os.environ.get("LOCAL_RANK", 0)))


def shutdown(info: DistInfo) -> None:
    if info.is_distributed and dist.is_initialized():
        dist.barrier()
        dist.destroy_process_group()


def epoch_permutation(n_samples: int, seed: int, epoch: int) -> np.ndarray:
    """The same shuffled order of range(n_samples) on every rank and on every (re)start of a run."""
    g = torch.Generator().manual_seed(int(seed) * 1_000_003 + int(epoch))
    return torch.randperm(n_samples, generator=g).numpy()                 # [S]


def shard_indices(n_samples: int, seed: int, epoch: int, info: DistInfo) -> np.ndarray:
    """This rank's sample indices for `epoch`: an equal-length, disjoint share of the permutation."""
    perm = epoch_permutation(n_samples, seed, epoch)
    usable = (n_samples // info.world_size) * info.world_size
    return perm[:usable][info.rank::info.world_size]                       # [S / world]


def all_gather_cat(t: torch.Tensor, info: DistInfo) -> torch.Tensor:
    """Concatenate a tensor of equal shape from every rank along dim 0, in rank order (identity when alone)."""
    return concat_all_gather(t) if info.is_distributed else t


def broadcast_(t: torch.Tensor, info: DistInfo, src: int = 0) -> torch.Tensor:
    """Overwrite `t` in place with rank `src`'s values (identity when alone)."""
    if info.is_distributed:
        dist.broadcast(t, src)
    return t


def all_reduce_mean(values: torch.Tensor, info: DistInfo) -> torch.Tensor:
    """Mean of a tensor over ranks (for logging epoch means of every rank's losses)."""
    if not info.is_distributed:
        return values
    out = values.clone()
    dist.all_reduce(out)
    return out / info.world_size


def wrap_ddp(model: torch.nn.Module, info: DistInfo, device: torch.device) -> torch.nn.Module:
    """DistributedDataParallel around the model when distributed; the model itself otherwise."""
    if not info.is_distributed:
        return model
    from torch.nn.parallel import DistributedDataParallel

    ids = [device.index] if device.type == "cuda" and device.index is not None else None
    return DistributedDataParallel(model, device_ids=ids)


def barrier(info: DistInfo) -> None:
    if info.is_distributed:
        dist.barrier()
