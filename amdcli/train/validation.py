"""Validation during training: minADE / minFDE over all K modes on the validation part, and how well the
mode probabilities rank the modes: the FDE of the most probable mode (minFDE_1), how often the most
probable mode is the best one by ADE (top-1 hit rate; chance is 1/K) and the mean top probability."""

from __future__ import annotations

import numpy as np
import torch

from amdcli.data.samples import SampleSet
from amdcli.metrics import mode_errors


@torch.no_grad()
def validate(model: torch.nn.Module, samples: SampleSet, batch_size: int,
             device: torch.device | str = "cpu") -> dict[str, float]:
    """{"val_min_ade", "val_min_fde", "val_fde1", "val_top1", "val_top_prob"}: means over the samples with a
    valid future (target frame, metres)."""
    was_training = model.training
    model.eval()
    parts = []
    for i in range(0, len(samples), batch_size):
        batch = samples.batch(np.arange(i, min(i + batch_size, len(samples))), device)
        out = model(batch)
        gt, mask = batch.target_fut.cpu(), batch.target_fut_mask.cpu()
        ade, fde, _ = mode_errors(out.loc.cpu(), gt, mask)                    # [B, K] each
        prob = torch.softmax(out.logits.float().cpu(), dim=-1)                  # [B, K]
        top = prob.argmax(-1, keepdim=True)                                     # [B, 1] most probable mode
        parts.append(torch.stack([ade.amin(-1), fde.amin(-1), fde.gather(1, top)[:, 0],
                                  (top[:, 0] == ade.argmin(-1)).to(ade.dtype), prob.amax(-1)], -1))  # [B, 5]
    model.train(was_training)
    values = torch.cat(parts)                                                   # [S, 5]
    values = values[~torch.isnan(values[:, 0])].mean(0)
    return dict(zip(("val_min_ade", "val_min_fde", "val_fde1", "val_top1", "val_top_prob"), map(float, values)))
