"""L_dcl, paper Eq. 7-8: decoupled supervised contrastive loss over pseudo-labels (after SY-Xuan/DSCL).

For anchor q_i, with contrast set C = [queries q, keys k, queue] minus q_i itself:
    L_i = -1/(|P_i|+1) * sum_{t in {q_i+} u P_i} w_t * log( exp(<q_i, c_t>/tau) / sum_{m in C} exp(<q_i, c_m>/tau) )
    w_t = alpha (|P_i|+1)               for the own augmented view q_i+ (the key k_i)
    w_t = (1-alpha)(|P_i|+1) / |P_i|    for each other member of C with the same pseudo-label
so the own view carries weight alpha and the same-label samples share 1-alpha, whatever the class size.

Reading of the paper's equation: w_r multiplies the log-probability (as in DSCL's code; inside the
exponent, as typeset, the fraction would not be a probability), and the denominator runs over the
whole contrast set, q_i+ included (DSCL's code; "U_i = all other features"). With no same-label
partner (|P_i| = 0) the paper's formula leaves alpha * (-log p(q_i+)), which we keep (DSCL would
renormalise it to weight 1). Unlabelled anchors or entries (label < 0) are never positives;
unlabelled anchors are left out of the mean.
"""

from __future__ import annotations

import torch


def dcl_weights(positive: torch.Tensor, own: torch.Tensor, alpha: float) -> torch.Tensor:
    """Paper Eq. 8: positive, own [B, C] bool (own: exactly the own view per row) -> w_r [B, C]."""
    p = positive.sum(1, keepdim=True).to(torch.float32)                     # [B, 1] |P_i|
    w_own = alpha * (p + 1.0)
    w_pos = (1.0 - alpha) * (p + 1.0) / p.clamp(min=1.0)
    return torch.where(own, w_own, torch.where(positive, w_pos, torch.zeros_like(w_pos)))


def dcl_loss(q: torch.Tensor, k: torch.Tensor, queue: torch.Tensor, labels: torch.Tensor,
             queue_labels: torch.Tensor, alpha: float, temperature: float) -> torch.Tensor:
    """q [B, D] anchors (with gradient), k [B, D] their augmented views, queue [Q, D], labels [B],
    queue_labels [Q] long (-1 = none) -> scalar mean of L_i over the labelled anchors."""
    bsz = q.shape[0]
    contrast = torch.cat([q, k, queue], dim=0)                              # [C, D], C = 2B + Q
    c_labels = torch.cat([labels, labels, queue_labels], dim=0)             # [C]
    logits = q @ contrast.T / temperature                                   # [B, C]
    rows = torch.arange(bsz, device=q.device)
    is_self = torch.zeros_like(logits, dtype=torch.bool)
    is_self[rows, rows] = True                                              # q_i is not its own contrast
    own = torch.zeros_like(is_self)
    own[rows, rows + bsz] = True                                            # k_i, the own augmented view
    same = (labels[:, None] == c_labels[None]) & (labels[:, None] >= 0)     # [B, C]
    positive = same & ~is_self & ~own                                       # P_i
    log_prob = logits - torch.logsumexp(logits.masked_fill(is_self, float("-inf")), dim=1, keepdim=True)
    w = dcl_weights(positive, own, alpha)                                   # [B, C]
    n_pos = positive.sum(1).to(logits.dtype)                                # [B]
    per_anchor = -(w * log_prob).sum(1) / (n_pos + 1.0)                     # [B]
    labelled = (labels >= 0).to(logits.dtype)
    return (per_anchor * labelled).sum() / labelled.sum().clamp(min=1.0)
