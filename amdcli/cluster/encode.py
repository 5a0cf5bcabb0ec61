"""Contrastive features of every sample of a set, from a model's encoder (no gradients, eval mode)."""

from __future__ import annotations

import numpy as np
import torch

from amdcli.data.samples import SampleSet


@torch.no_grad()
def encode_all(model: torch.nn.Module, samples: SampleSet, batch_size: int = 512,
               device: torch.device | str = "cpu", indices: np.ndarray | None = None) -> np.ndarray:
    """[S, D] float32 embeddings (`model.encode`) of `samples` (or of `indices` into it), in order.

    The model is switched to eval mode for the pass (no dropout, so no random numbers are drawn)
    and put back in the mode it was in.
    """
    was_training = model.training
    model.eval()
    idx = np.arange(len(samples)) if indices is None else np.asarray(indices)
    out = [model.encode(samples.batch(idx[i:i + batch_size], device)).float().cpu()   # [B, D]
           for i in range(0, len(idx), batch_size)]
    model.train(was_training)
    return torch.cat(out).numpy() if out else np.zeros((0, 0), np.float32)
