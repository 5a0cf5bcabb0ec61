"""Criterion 1 (Table 1): difficulty = the error of a model-independent reference predictor.

The reference is the per-axis constant-velocity Kalman filter (`amdcli.baselines.kalman_cv`); the
score is its FDE at the last valid future step, its ADE is stored beside it. With `--by`, the score is
instead the minFDE of a given model's predictions (FEND's protocol).
"""

from __future__ import annotations

import numpy as np
import torch

from amdcli.baselines import kalman_cv
from amdcli.baselines.constant_velocity import last_valid_index
from amdcli.metrics import min_fde
from amdcli.tails.config import KalmanConfig


def kalman_errors(hist: np.ndarray, hist_mask: np.ndarray, fut: np.ndarray, fut_mask: np.ndarray,
                  cfg: KalmanConfig) -> tuple[np.ndarray, np.ndarray]:
    """hist [S, T_h, 2], hist_mask [S, T_h], fut [S, T_f, 2], fut_mask [S, T_f] -> (ADE [S], FDE [S]).

    NaN where a sample has no valid future step.
    """
    pred = kalman_cv(hist, hist_mask, fut.shape[1], p0=cfg.p0, q=cfg.q, r=cfg.r)    # [S, T_f, 2]
    return displacement_errors(pred, fut, fut_mask)


def displacement_errors(pred: np.ndarray, fut: np.ndarray, fut_mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One trajectory per sample: pred, fut [S, T_f, 2], fut_mask [S, T_f] -> (ADE [S], FDE [S]).

    The definitions of `amdcli.metrics` (ADE over valid steps, FDE at the last valid step, NaN
    without one) in numpy: for one mode this is several times faster than the torch round trip.
    """
    mask = np.asarray(fut_mask, bool)
    d = pred - np.asarray(fut, np.float64)
    err = np.where(mask, np.hypot(d[..., 0], d[..., 1]), 0.0)                      # [S, T_f]
    n = mask.sum(axis=1)
    last = last_valid_index(mask)                                                   # [S], -1 = none
    with np.errstate(invalid="ignore", divide="ignore"):
        ade = np.where(n > 0, err.sum(axis=1) / n, np.nan)
    fde = np.where(last >= 0, err[np.arange(len(err)), np.maximum(last, 0)], np.nan)
    return ade, fde


def predictions_min_fde(local: np.ndarray, fut: np.ndarray, fut_mask: np.ndarray, k: int = 0) -> np.ndarray:
    """local [S, K, T_f, 2] (target frame, modes by probability), fut [S, T_f, 2] -> minFDE [S] over k modes (0 = all)."""
    return min_fde(torch.from_numpy(np.asarray(local, np.float64)), torch.from_numpy(np.asarray(fut, np.float64)),
                   torch.from_numpy(np.asarray(fut_mask, bool)), k=k or None).numpy()
