"""The Top k% rule of the long-tail literature (Makansi et al. 2021, FEND 2023).

Within one part, sort the samples by score ascending, ties broken by sample_id (so the result does
not depend on row order); the last floor(N * k / 100) are the Top k%. NaN scores (no valid future,
nothing to measure) sort first and so are never in a tail.
"""

from __future__ import annotations

import numpy as np

TOP_K_PERCENT = (1, 2, 3, 4, 5)      # prediction error, Table 1
RISK_K_PERCENT = (1, 2, 3)           # lowest TTC, Table 2


def rank_ascending(score: np.ndarray, sample_id: np.ndarray, secondary: np.ndarray | None = None) -> np.ndarray:
    """Position of every sample in the ascending order -> [S] int (0 = lowest score).

    Ties of `score` are broken by `secondary` (ascending) where given, then by sample_id.
    """
    score = np.where(np.isnan(score), -np.inf, np.asarray(score, np.float64))
    _, id_rank = np.unique(np.asarray(sample_id).astype(str), return_inverse=True)   # [S]
    keys = (id_rank, score) if secondary is None else (id_rank, np.nan_to_num(secondary, nan=-np.inf), score)
    order = np.lexsort(keys)                                             # by score, [secondary,] sample_id
    rank = np.empty(len(order), np.int64)
    rank[order] = np.arange(len(order))
    return rank


def top_k_flags(score: np.ndarray, sample_id: np.ndarray, ks: tuple[int, ...] = TOP_K_PERCENT,
                eligible: np.ndarray | None = None, secondary: np.ndarray | None = None) -> dict[int, np.ndarray]:
    """{k: [S] bool} with exactly floor(N * k / 100) True per k (the highest scores).

    `eligible` [S] bool: where given, only eligible samples may be flagged (e.g. the risk tail leaves
    out samples with no conflict at all), so a flag set can hold fewer than floor(N * k / 100).
    `secondary` breaks ties of the score before sample_id does (see rank_ascending).
    """
    n = len(score)
    rank = rank_ascending(score, sample_id, secondary)
    out = {}
    for k in ks:
        flag = rank >= n - (n * k) // 100
        out[k] = flag if eligible is None else flag & eligible
    return out
