"""Criterion 2 (Table 2): risk = the lowest time-to-collision (TTC) of the target with any neighbour.

Every agent is a disc moving at constant velocity. For a pair with relative position d = p_j - p_i,
relative velocity w = v_j - v_i and summed radius R, the TTC is the smallest tau >= 0 with
|d + w tau| = R:  a = w.w, b = 2 d.w, c = d.d - R^2,  tau = (-b - sqrt(b^2 - 4ac)) / (2a).
Overlapping discs (c <= 0) give 0; diverging or parallel pairs (b >= 0, or no real root) give inf.
Velocities are the displacement between the last two valid steps up to the evaluated step. The TTC is
evaluated at the current frame and (by default) at every history step; the sample's risk is the
minimum over neighbours and steps. Works in any frame (a rigid motion changes no TTC).
"""

from __future__ import annotations

import numpy as np

from amdcli.data.schema import AGENT_TYPES
from amdcli.tails.config import RiskConfig

CYCLISTS = ("bicycle", "motorcycle")
LARGE = ("truck", "bus", "construction")


def radius_from_size(length: np.ndarray, width: np.ndarray, rule: str) -> np.ndarray:
    """Disc radius of a length x width footprint under `rule` (see RiskConfig)."""
    if rule == "half_width":
        return width / 2
    if rule == "half_diagonal":
        return np.hypot(length, width) / 2
    return (length + width) / 4


def default_radius_by_type(cfg: RiskConfig) -> np.ndarray:
    """[len(AGENT_TYPES)] radius for agents of unknown size, indexed like AGENT_TYPES."""
    def rule(length: float, width: float) -> float:
        return float(radius_from_size(np.float64(length), np.float64(width), cfg.radius_rule))
    car, cyclist, large = (rule(cfg.car_length_m, cfg.car_width_m), rule(cfg.cyclist_length_m, cfg.cyclist_width_m),
                           rule(cfg.large_length_m, cfg.large_width_m))
    return np.array([cfg.pedestrian_radius_m if t == "pedestrian" else cyclist if t in CYCLISTS
                     else large if t in LARGE else car for t in AGENT_TYPES])


def disc_radius(size: np.ndarray, agent_type: np.ndarray, cfg: RiskConfig) -> np.ndarray:
    """size [..., 2] (length, width; NaN = unknown), agent_type [...] index into AGENT_TYPES -> radius [...]."""
    length, width = size[..., 0].astype(np.float64), size[..., 1].astype(np.float64)
    known = np.isfinite(length) & np.isfinite(width) & (length > 0) & (width > 0)
    from_size = radius_from_size(np.where(known, length, 1.0), np.where(known, width, 1.0), cfg.radius_rule)
    return np.where(known, from_size, default_radius_by_type(cfg)[agent_type])


def ttc_discs(d: np.ndarray, w: np.ndarray, radius: np.ndarray) -> np.ndarray:
    """d [..., 2] relative position (m), w [..., 2] relative velocity (m/s), radius [...] summed -> TTC [...] s."""
    a = (w * w).sum(-1)
    b = 2 * (d * w).sum(-1)
    c = (d * d).sum(-1) - radius ** 2
    disc = b * b - 4 * a * c
    approaching = (b < 0) & (disc >= 0) & (a > 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        tau = (-b - np.sqrt(np.where(approaching, disc, 0.0))) / (2 * np.where(approaching, a, 1.0))
    return np.where(c <= 0, 0.0, np.where(approaching, np.maximum(tau, 0.0), np.inf))


def step_velocity(xy: np.ndarray, mask: np.ndarray, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Velocity at each step from that step and the previous valid one.

    xy [..., T, 2], mask [..., T] -> (velocity [..., T, 2] m/s, ok [..., T] bool: valid here and before).
    """
    t = mask.shape[-1]
    steps = np.arange(t)
    last_valid = np.maximum.accumulate(np.where(mask, steps, -1), axis=-1)           # [..., T] last valid <= t
    prev = np.concatenate([np.full(mask.shape[:-1] + (1,), -1), last_valid[..., :-1]], axis=-1)  # last valid < t
    ok = mask & (prev >= 0)
    prev_xy = np.take_along_axis(xy, np.maximum(prev, 0)[..., None], axis=-2)      # [..., T, 2]
    gap = np.where(ok, steps - prev, 1)[..., None] * dt_s                          # [..., T, 1] seconds
    return np.where(ok[..., None], (xy - prev_xy) / gap, 0.0), ok


def min_ttc_and_gap(target_hist: np.ndarray, target_mask: np.ndarray, target_radius: np.ndarray,
                    nbr_hist: np.ndarray, nbr_hist_mask: np.ndarray, nbr_radius: np.ndarray, dt_s: float,
                    along_history: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Minimum TTC of each target against its neighbours, and the smallest gap between the discs.

    target_hist [S, T_h, 2], target_mask [S, T_h], target_radius [S], nbr_hist [S, N, T_h, 2],
    nbr_hist_mask [S, N, T_h] (False for padded neighbours), nbr_radius [S, N]; one common frame.
    -> (TTC [S] seconds, inf: no conflict or no neighbour; gap [S] metres = min |d| - R over the same
    pairs and steps, negative where the discs overlap; it ranks the overlapping samples by depth).
    Only the P real (target, neighbour) pairs are computed: padding is most of [S, N] on real data.
    """
    s = len(target_hist)
    si, ni = np.nonzero(nbr_hist_mask.any(axis=-1))                                  # [P] pairs, sorted by si
    out_ttc, out_gap = np.full(s, np.inf), np.full(s, np.inf)
    if len(si) == 0:
        return out_ttc, out_gap
    t_xy, t_ok = np.asarray(target_hist, np.float64)[si], np.asarray(target_mask, bool)[si]   # [P, T_h, 2]
    n_xy, n_ok = np.asarray(nbr_hist, np.float64)[si, ni], np.asarray(nbr_hist_mask, bool)[si, ni]
    tv, tok = step_velocity(t_xy, t_ok, dt_s)                                        # [P, T_h, 2], [P, T_h]
    nv, nok = step_velocity(n_xy, n_ok, dt_s)
    if not along_history:
        t_xy, n_xy, tv, nv, tok, nok = t_xy[:, -1:], n_xy[:, -1:], tv[:, -1:], nv[:, -1:], tok[:, -1:], nok[:, -1:]
    d, w = n_xy - t_xy, nv - tv                                                      # [P, T, 2]
    radius = (np.asarray(target_radius, np.float64)[si] + np.asarray(nbr_radius, np.float64)[si, ni])[:, None]
    ok = nok & tok                                                                   # [P, T]
    ttc = np.where(ok, ttc_discs(d, w, radius), np.inf).min(axis=1)                  # [P]
    gap = np.where(ok, np.hypot(d[..., 0], d[..., 1]) - radius, np.inf).min(axis=1)  # [P]
    starts = np.flatnonzero(np.r_[True, si[1:] != si[:-1]])                          # first pair of each sample
    out_ttc[si[starts]] = np.minimum.reduceat(ttc, starts)
    out_gap[si[starts]] = np.minimum.reduceat(gap, starts)
    return out_ttc, out_gap


def min_ttc(*args, **kwargs) -> np.ndarray:
    """The TTC half of `min_ttc_and_gap` -> [S] seconds."""
    return min_ttc_and_gap(*args, **kwargs)[0]
