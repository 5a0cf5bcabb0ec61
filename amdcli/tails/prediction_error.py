"""Criterion 1 (Table 1): difficulty = the error of a model-independent reference predictor.

The reference is the per-axis constant-velocity Kalman filter (`amdcli.baselines.kalman_cv`); the
score is its FDE at the last valid future step, its ADE is stored beside it. With `--by`, the score is
instead the minFDE of a given model's predictions (FEND's protocol).
"""

from __future__ import annotations

import numpy as np
import torch

from amdcli.baselines import kalman_cv
from amdcli.evaluate.metrics import ade, fde, min_fde
from amdcli.tails.config import KalmanConfig


def kalman_errors(hist: np.ndarray, hist_mask: np.ndarray, fut: np.ndarray, fut_mask: np.ndarray,
                  cfg: KalmanConfig) -> tuple[np.ndarray, np.ndarray]:
    """hist [S, T_h, 2], hist_mask [S, T_h], fut [S, T_f, 2], fut_mask [S, T_f] -> (ADE [S], FDE [S]).

    NaN where a sample has no valid future step.
    """
    pred = kalman_cv(hist, hist_mask, fut.shape[1], p0=cfg.p0, q=cfg.q, r=cfg.r)    # [S, T_f, 2]
    p = torch.from_numpy(pred)[:, None]                                             # [S, 1, T_f, 2]
    gt = torch.from_numpy(np.asarray(fut, np.float64))
    m = torch.from_numpy(np.asarray(fut_mask, bool))
    return ade(p, gt, m)[:, 0].numpy(), fde(p, gt, m)[:, 0].numpy()


def predictions_min_fde(local: np.ndarray, fut: np.ndarray, fut_mask: np.ndarray, k: int = 0) -> np.ndarray:
    """local [S, K, T_f, 2] (target frame, modes by probability), fut [S, T_f, 2] -> minFDE [S] over k modes (0 = all)."""
    return min_fde(torch.from_numpy(np.asarray(local, np.float64)), torch.from_numpy(np.asarray(fut, np.float64)),
                   torch.from_numpy(np.asarray(fut_mask, bool)), k=k or None).numpy()
