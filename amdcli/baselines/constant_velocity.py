"""Constant-velocity extrapolation from the last valid step displacement."""

from __future__ import annotations

import numpy as np


def last_valid_index(mask: np.ndarray) -> np.ndarray:
    """mask [S, T] bool -> [S] index of the last True step (-1 where none)."""
    t = mask.shape[1]
    return np.where(mask.any(axis=1), t - 1 - np.argmax(mask[:, ::-1], axis=1), -1)


def last_velocity(hist: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Per-step velocity between the last two valid steps (divided by their step gap).

    hist [S, T_h, 2], mask [S, T_h] -> [S, 2] metres per step; 0 where fewer than two valid steps.
    """
    s = np.arange(len(hist))
    last = last_valid_index(mask)                                            # [S]
    before = np.where(np.arange(mask.shape[1]) < last[:, None], mask, False)  # [S, T_h] valid steps before last
    prev = last_valid_index(before)                                          # [S]
    ok = (last >= 0) & (prev >= 0)
    gap = np.where(ok, last - prev, 1)[:, None]                              # [S, 1] steps between them
    v = (hist[s, np.maximum(last, 0)] - hist[s, np.maximum(prev, 0)]) / gap  # [S, 2]
    return np.where(ok[:, None], v, 0.0)


def constant_velocity(hist: np.ndarray, mask: np.ndarray, future_steps: int) -> np.ndarray:
    """hist [S, T_h, 2] (any frame), mask [S, T_h] bool -> [S, T_f, 2].

    Future step k (1-based) = last valid position + k * velocity, the velocity being the displacement
    between the last two valid history steps per step of time (a masked step in between is bridged).
    The extrapolation starts from the current frame (the last history step), so a last valid step
    earlier than the current frame is first carried forward to it.
    """
    hist = np.asarray(hist, np.float64)
    mask = np.asarray(mask, bool)
    s = np.arange(len(hist))
    last = last_valid_index(mask)                                            # [S]
    v = last_velocity(hist, mask)                                            # [S, 2]
    p = np.where((last >= 0)[:, None], hist[s, np.maximum(last, 0)], 0.0)    # [S, 2]
    ahead = (mask.shape[1] - 1 - np.maximum(last, 0))[:, None]               # [S, 1] steps to the current frame
    k = np.arange(1, future_steps + 1)[None, :, None]                        # [1, T_f, 1]
    return p[:, None] + (ahead[:, None] + k) * v[:, None]                    # [S, T_f, 2]
