"""Validation during training: minADE / minFDE over all K modes on the validation part."""

from __future__ import annotations

import numpy as np
import torch

from amdcli.data.samples import SampleSet
from amdcli.evaluate.metrics import min_ade, min_fde


@torch.no_grad()
def validate(model: torch.nn.Module, samples: SampleSet, batch_size: int,
             device: torch.device | str = "cpu") -> dict[str, float]:
    """{"val_min_ade", "val_min_fde"}: means over samples with a valid future (target frame, metres)."""
    was_training = model.training
    model.eval()
    ade, fde = [], []
    for i in range(0, len(samples), batch_size):
        batch = samples.batch(np.arange(i, min(i + batch_size, len(samples))), device)
        loc = model(batch).loc.cpu()                                           # [B, K, T_f, 2]; min over all K,
        gt, mask = batch.target_fut.cpu(), batch.target_fut_mask.cpu()          # so the mode order is irrelevant
        ade.append(min_ade(loc, gt, mask))
        fde.append(min_fde(loc, gt, mask))
    model.train(was_training)
    ade_t, fde_t = torch.cat(ade), torch.cat(fde)                             # [S]
    ok = ~torch.isnan(ade_t)
    return {"val_min_ade": float(ade_t[ok].mean()), "val_min_fde": float(fde_t[ok].mean())}
