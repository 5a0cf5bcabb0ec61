"""Several trained AMD models as one predictor: their modes pooled into one mixture of M x K modes.

Each member predicts its K modes; the ensemble returns all M x K of them, each member's probabilities
scaled by 1/M (logits log p - log M, so one softmax over the M x K gives the pooled mixture). The predictor
merges them back into K modes by weighted k-means (amdcli/predict/mode_aggregation.py), started from the
first member's modes, as Wayformer merges an ensemble's modes; docs/experiments.md "Ensembles" gives its figures.
"""

from __future__ import annotations

import math

import torch
from torch import nn

from amdcli.model.amd import ModelOutput


class ModelEnsemble(nn.Module):
    """Members with the same K, history and future length, in eval mode: forward -> a ModelOutput of M x K modes."""

    def __init__(self, members: list[nn.Module]):
        super().__init__()
        if len(members) < 2:
            raise ValueError("an ensemble needs at least two members")
        shapes = {(m.cfg.num_modes, m.history_steps, m.future_steps) for m in members}
        if len(shapes) > 1:
            raise ValueError(f"ensemble members differ in (modes, history steps, future steps): {sorted(shapes)}")
        self.members = nn.ModuleList(members)
        self.cfg = members[0].cfg
        self.history_steps, self.future_steps = members[0].history_steps, members[0].future_steps

    @property
    def num_modes(self) -> int:
        """K, the modes each member (and the merged prediction) has."""
        return self.cfg.num_modes

    def forward(self, batch) -> ModelOutput:
        outs = [m(batch) for m in self.members]
        log_m = math.log(len(outs))
        logits = torch.cat([torch.log_softmax(o.logits, -1) - log_m for o in outs], 1)   # [B, M K]
        return ModelOutput(loc=torch.cat([o.loc for o in outs], 1),                     # [B, M K, T_f, 2]
                           scale=torch.cat([o.scale for o in outs], 1),                 # [B, M K, T_f, 2]
                           logits=logits, embedding=outs[0].embedding)                  # [B, D] the first's
