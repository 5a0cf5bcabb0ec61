"""Motion descriptors for the pseudo-labels of IC/DCL (`contrastive.label_source`, docs/model.md "Pseudo-labels").

The paper's IC clusters "distinct trajectory patterns". Clusters of the model's own embedding come out near
balanced and carry no tail information (docs/experiments.md), so there is nothing for DCL's decoupling to act
on. This module describes each training window by what the model must predict beyond the obvious: its future
minus the constant-velocity extrapolation of its history, in the target frame. Rare manoeuvres (hard braking,
sharp turns) are far from the crowd in that space and form small clusters, as FEND clusters future-enhanced
features offline for the same reason. The future is a training-time label here, like the ground truth of
L_reg; it never enters prediction.

The descriptor is made mirror-invariant (y negated where the final lateral residual is negative), so a window
and its mirror image (`augment.random_mirror`) carry one label: "turning", whichever side.
"""

from __future__ import annotations

import numpy as np

LABEL_SOURCES = ("embedding", "motion", "motion+embedding")


def cv_velocity(hist: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """hist [S, T_h, 2], mask [S, T_h] -> velocity per step [S, 2] from the last two valid steps (0 with fewer)."""
    t = hist.shape[1]
    idx = np.broadcast_to(np.arange(t), mask.shape)
    last = np.where(mask, idx, -1).max(1)                                    # [S]
    prev = np.where(mask & (idx < last[:, None]), idx, -1).max(1)            # [S]
    rows = np.arange(len(hist))
    ok = (last >= 0) & (prev >= 0)
    gap = np.maximum(last - prev, 1)[:, None]
    vel = (hist[rows, np.maximum(last, 0)] - hist[rows, np.maximum(prev, 0)]) / gap
    return np.where(ok[:, None], vel, 0.0)


def motion_descriptors(hist: np.ndarray, hist_mask: np.ndarray, fut: np.ndarray, fut_mask: np.ndarray,
                       stride: int = 2) -> np.ndarray:
    """-> [S, 2 * ceil(T_f / stride)]: the future minus the constant-velocity extrapolation from the frame origin
    (the last observed position), every `stride`-th step ending at the last, mirror-canonical. Missing future
    steps hold the last valid residual (0 before any)."""
    s, t_f = fut_mask.shape
    vel = cv_velocity(hist, hist_mask)                                        # [S, 2]
    cv = vel[:, None, :] * np.arange(1, t_f + 1)[None, :, None]               # [S, T_f, 2]
    res = np.where(fut_mask[..., None], fut - cv, np.nan)
    # forward-fill missing steps with the previous valid residual, vectorised over time
    idx = np.where(fut_mask, np.arange(t_f)[None], -1)
    idx = np.maximum.accumulate(idx, axis=1)                                  # [S, T_f] last valid step so far
    filled = np.take_along_axis(np.nan_to_num(res), np.maximum(idx, 0)[..., None], axis=1)
    filled = np.where((idx >= 0)[..., None], filled, 0.0)
    steps = np.arange(t_f - 1, -1, -stride)[::-1]                             # ..., T_f - 1 - stride, T_f - 1
    out = filled[:, steps]                                                    # [S, T', 2]
    sign = np.where(out[:, -1, 1] < 0, -1.0, 1.0)                             # [S] mirror-canonical
    out[..., 1] *= sign[:, None]
    return out.reshape(s, -1).astype(np.float32)


def clustering_features(motion: np.ndarray | None, embedding: np.ndarray | None, source: str) -> np.ndarray:
    """What k-means runs on for `source`: the motion descriptors, the embedding, or both side by side, the motion
    part scaled to unit root-mean-square row norm like the L2-normalised embedding, so each weighs about alike."""
    if source not in LABEL_SOURCES:
        raise ValueError(f"label source must be one of {', '.join(LABEL_SOURCES)}, got {source!r}")
    if source == "embedding":
        return np.asarray(embedding, np.float32)
    scale = np.sqrt(np.mean(np.sum(motion.astype(np.float64) ** 2, axis=1))) or 1.0
    m = (motion / scale).astype(np.float32)
    if source == "motion" or embedding is None:
        return m
    return np.concatenate([m, np.asarray(embedding, np.float32)], axis=1)
