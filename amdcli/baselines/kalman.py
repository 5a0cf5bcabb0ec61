"""Per-axis constant-velocity Kalman filter: the model-independent difficulty reference of the
long-tail literature (FEND, TrACT: P0 = 1, Q = 1e-5, R = 1e-4, initial velocity = mean step displacement).

State per axis x = [p, v] (v in metres per step), F = [[1, 1], [0, 1]], H = [1, 0], P0 = p0 * I,
Q = q * I, R = r. The filter starts at the first valid position, runs through the observed steps
(masked steps are predict-only), then extrapolates `future_steps` steps from the current frame.
Both axes share the same covariance (same model, same observations), so one 2x2 covariance serves both.
"""

from __future__ import annotations

import numpy as np

from amdcli.baselines.constant_velocity import last_valid_index


def initial_state(hist: np.ndarray, mask: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """First valid position [S, 2], mean step displacement [S, 2] and first valid index [S].

    The mean step displacement = (last valid - first valid) / (their step gap); 0 with one valid step.
    """
    s = np.arange(len(hist))
    t_h = mask.shape[1]
    first = np.where(mask.any(axis=1), np.argmax(mask, axis=1), t_h - 1)     # [S]
    last = np.maximum(last_valid_index(mask), first)                          # [S]
    p0 = np.where(mask.any(axis=1)[:, None], hist[s, first], 0.0)            # [S, 2]
    gap = np.maximum(last - first, 1)[:, None]
    v0 = np.where((last > first)[:, None], (hist[s, last] - p0) / gap, 0.0)  # [S, 2]
    return p0, v0, first


def kalman_cv(hist: np.ndarray, mask: np.ndarray, future_steps: int, p0: float = 1.0, q: float = 1e-5,
              r: float = 1e-4) -> np.ndarray:
    """hist [S, T_h, 2] (any frame), mask [S, T_h] bool -> [S, T_f, 2] filtered CV extrapolation."""
    hist = np.asarray(hist, np.float64)
    mask = np.asarray(mask, bool)
    S, t_h = mask.shape
    pos, vel, first = initial_state(hist, mask)                              # [S, 2], [S, 2], [S]
    P = np.broadcast_to(np.eye(2) * p0, (S, 2, 2)).copy()                    # [S, 2, 2] shared by both axes
    F = np.array([[1.0, 1.0], [0.0, 1.0]])
    Qm = np.eye(2) * q
    for t in range(t_h):                                                     # few steps; vectorised over S
        started = (t > first)[:, None]                                       # [S, 1] past the initial step
        pred_pos, pred_vel = pos + vel, vel                                  # x <- F x
        pred_P = F @ P @ F.T + Qm                                            # [S, 2, 2]
        pos = np.where(started, pred_pos, pos)
        vel = np.where(started, pred_vel, vel)
        P = np.where(started[..., None], pred_P, P)
        obs = (mask[:, t] & (t >= first))[:, None]                           # [S, 1] update on valid steps
        innov_var = P[:, 0, 0] + r                                           # [S]
        gain = P[:, :, 0] / innov_var[:, None]                               # [S, 2] (K_p, K_v)
        resid = hist[:, t] - pos                                             # [S, 2]
        pos = np.where(obs, pos + gain[:, :1] * resid, pos)
        vel = np.where(obs, vel + gain[:, 1:] * resid, vel)
        upd_P = P - gain[:, :, None] * P[:, None, 0, :]                      # (I - K H) P
        P = np.where(obs[..., None], upd_P, P)
    k = np.arange(1, future_steps + 1)[None, :, None]                        # [1, T_f, 1]
    return pos[:, None] + k * vel[:, None]                                   # [S, T_f, 2]
