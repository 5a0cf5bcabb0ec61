"""L_moco, paper Eq. 6: InfoNCE of the query against its key and the Top-K hard negatives.

    L_moco = -log exp(sim(q, k+)/tau) / (exp(sim(q, k+)/tau) + sum_i exp(sim(q, k_i-)/tau))

The Top-K selection itself (Eq. 5) is `amdcli.contrastive.moco_dt.top_k_hard_negatives`; this
function takes the selected similarities, so it stays a pure function of its inputs.
"""

from __future__ import annotations

import torch
from torch.nn import functional as F


def moco_loss(q: torch.Tensor, k: torch.Tensor, negative_sim: torch.Tensor, temperature: float) -> torch.Tensor:
    """q [B, D], k [B, D] (unit length; sim = dot product), negative_sim [B, K] = sim(q, k_i-) -> scalar mean."""
    l_pos = (q * k).sum(-1, keepdim=True)                                   # [B, 1]
    logits = torch.cat([l_pos, negative_sim], dim=1) / temperature          # [B, 1+K]
    return -F.log_softmax(logits, dim=1)[:, 0].mean()
