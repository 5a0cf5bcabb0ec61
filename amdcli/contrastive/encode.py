"""Contrastive features of every sample of a set, from a model's encoder (no gradients, eval mode)."""

from __future__ import annotations

from typing import Callable

import numpy as np
import torch

from amdcli.data.samples import SampleSet


@torch.no_grad()
def encode_all(model: torch.nn.Module, samples: SampleSet, batch_size: int = 512,
               device: torch.device | str = "cpu", indices: np.ndarray | None = None,
               on_batch: Callable[[int], None] | None = None) -> np.ndarray:
    """[S, D] float32 embeddings (`model.encode`) of `samples` (or of `indices` into it), in order.

    The model is switched to eval mode for the pass (no dropout, so no random numbers are drawn)
    and put back in the mode it was in. `on_batch(n)` runs after each batch of n samples (progress bars).
    """
    was_training = model.training
    model.eval()
    idx = np.arange(len(samples)) if indices is None else np.asarray(indices)
    out = []
    for i in range(0, len(idx), batch_size):
        out.append(model.encode(samples.batch(idx[i:i + batch_size], device)).float().cpu())   # [B, D]
        if on_batch is not None:
            on_batch(len(out[-1]))
    model.train(was_training)
    return torch.cat(out).numpy() if out else np.zeros((0, 0), np.float32)
