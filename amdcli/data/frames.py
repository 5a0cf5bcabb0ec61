"""Global <-> target-centred frame.

The target frame of a sample has its origin at the target's last observed position and its +x axis
along the target's heading at that frame: p_local = R(-rotation) @ (p_global - origin).
Computed in float64, the round trip is exact to far below 1e-5 m.
"""

from __future__ import annotations

import numpy as np
import torch


def to_local(xy: np.ndarray, origin: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """xy [..., 2] global; origin [..., 2] and rotation [...] broadcast over the leading axes of xy."""
    c, s = np.cos(rotation)[..., None], np.sin(rotation)[..., None]  # [..., 1]
    d = xy - origin
    return np.stack([c[..., 0] * d[..., 0] + s[..., 0] * d[..., 1],
                     -s[..., 0] * d[..., 0] + c[..., 0] * d[..., 1]], axis=-1)


def to_global(xy: np.ndarray, origin: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """Inverse of `to_local`: p_global = R(rotation) @ p_local + origin."""
    c, s = np.cos(rotation), np.sin(rotation)
    return np.stack([c * xy[..., 0] - s * xy[..., 1], s * xy[..., 0] + c * xy[..., 1]], axis=-1) + origin


def to_global_torch(xy: torch.Tensor, origin: torch.Tensor, rotation: torch.Tensor) -> torch.Tensor:
    """Torch version of `to_global`; origin/rotation must already broadcast against xy[..., 0]."""
    c, s = torch.cos(rotation), torch.sin(rotation)
    return torch.stack([c * xy[..., 0] - s * xy[..., 1], s * xy[..., 0] + c * xy[..., 1]], dim=-1) + origin


def heading_from_track(xy: np.ndarray, mask: np.ndarray, min_step_m: float = 0.05) -> np.ndarray:
    """Heading at the last step, from the last displacement longer than `min_step_m`.

    xy [S, T, 2], mask [S, T] -> [S] radians; 0 where the agent never moved that far (standing still).
    """
    return headings_from_motion(xy, mask, min_step_m)[:, -1]


def headings_from_motion(xy: np.ndarray, mask: np.ndarray, min_step_m: float = 0.05) -> np.ndarray:
    """Per-step heading from displacement, for sources without annotated yaw.

    xy [R, T, 2], mask [R, T] -> [R, T]: step t takes the direction of the move into t (t = 0 takes the
    first move); steps where the agent stands still carry the last known heading; 0 if it never moves.
    """
    disp = xy[:, 1:] - xy[:, :-1]                                      # [R, T-1, 2]
    ok = mask[:, 1:] & mask[:, :-1] & (np.hypot(disp[..., 0], disp[..., 1]) > min_step_m)
    ang = np.arctan2(disp[..., 1], disp[..., 0])                       # [R, T-1]
    r, t1 = ok.shape
    idx = np.maximum.accumulate(np.where(ok, np.arange(t1), -1), axis=1)          # forward fill
    first = np.where(ok.any(axis=1), np.argmax(ok, axis=1), -1)                   # [R]
    idx = np.where(idx < 0, first[:, None], idx)                                  # back fill the start
    filled = np.where(idx >= 0, np.take_along_axis(ang, np.maximum(idx, 0), axis=1), 0.0)
    return np.concatenate([filled[:, :1], filled], axis=1)            # [R, T]
