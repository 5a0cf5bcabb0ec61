"""Criterion 3 (Table 3): vehicle-state tags from the target's kinematics over history + future.

The track (history then future, positions p_0..p_{T-1}, any frame) gives per segment t (p_t -> p_{t+1})
a speed and, where the agent moves faster than `min_speed_mps`, a heading; the heading is forward-filled
over slow segments and unwrapped. With w the number of steps of a window:
- rapid acceleration / deceleration: the tangential (longitudinal) acceleration averaged over the
  window, (speed_{t+w} - speed_t) / (w dt), above `rapid_accel_mps2` / below -`rapid_decel_mps2`;
- sharp turn: the heading change between the first and last segment of a window above `sharp_turn_deg`;
- sharp lane change: the lateral displacement over a window exceeds `lane_change_lateral_m` while the
  heading just after the window differs from the heading just before it by less than
  `lane_change_max_heading_deg` (the agent drives on in its old direction). The lateral axis is normal
  to the mean of those two headings: with no heading change it is the initial heading's normal, and a
  circular arc (a curved road) has no lateral displacement.
A sample can carry several tags; `normal` carries none. Windows longer than the track are shortened to it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from amdcli.tails.config import StateThresholds

TAGS = ("rapid_acceleration", "rapid_deceleration", "sharp_lane_change", "sharp_turn")


@dataclass
class Kinematics:
    """Per-segment kinematics of S tracks of T points (T - 1 segments)."""

    speed: np.ndarray       # [S, T-1] m/s
    heading: np.ndarray     # [S, T-1] rad, unwrapped, forward-filled over slow segments
    valid: np.ndarray       # [S, T-1] bool, both end points observed
    moving: np.ndarray      # [S, T-1] bool, valid and faster than min_speed (heading defined)


def kinematics(xy: np.ndarray, mask: np.ndarray, dt_s: float, min_speed_mps: float) -> Kinematics:
    """xy [S, T, 2], mask [S, T] -> Kinematics."""
    disp = xy[:, 1:] - xy[:, :-1]                                        # [S, T-1, 2]
    valid = mask[:, 1:] & mask[:, :-1]
    speed = np.where(valid, np.hypot(disp[..., 0], disp[..., 1]) / dt_s, 0.0)
    moving = valid & (speed >= min_speed_mps)
    raw = np.arctan2(disp[..., 1], disp[..., 0])                         # [S, T-1]
    steps = np.arange(raw.shape[1])
    idx = np.maximum.accumulate(np.where(moving, steps, -1), axis=1)    # last moving segment <= t
    filled = np.take_along_axis(raw, np.maximum(idx, 0), axis=1)
    turn = np.angle(np.exp(1j * np.diff(filled, axis=1)))                # wrapped step changes [S, T-2]
    heading = filled[:, :1] + np.concatenate([np.zeros_like(filled[:, :1]), np.cumsum(turn, axis=1)], axis=1)
    return Kinematics(speed, heading, valid, moving)


def _steps(window_s: float, dt_s: float, n_segments: int) -> int:
    return int(np.clip(round(window_s / dt_s), 1, max(n_segments - 1, 1)))   # speed[:, w:] needs w < T-1


def windowed_acceleration(kin: Kinematics, w: int, dt_s: float) -> np.ndarray:
    """Tangential acceleration averaged over w steps -> [S, T-1-w] m/s^2 (NaN where a speed is missing)."""
    ok = kin.valid[:, w:] & kin.valid[:, :-w]
    return np.where(ok, (kin.speed[:, w:] - kin.speed[:, :-w]) / (w * dt_s), np.nan)


def windowed_heading_change(kin: Kinematics, w: int) -> np.ndarray:
    """Heading change from segment t to segment t + w - 1 (a window of w steps) -> [S, T-w] rad (NaN: undefined)."""
    span = w - 1
    if span == 0:
        return np.zeros_like(kin.heading)
    ok = kin.moving[:, span:] & kin.moving[:, :-span]
    return np.where(ok, kin.heading[:, span:] - kin.heading[:, :-span], np.nan)


def windowed_lateral_shift(xy: np.ndarray, kin: Kinematics, w: int) -> tuple[np.ndarray, np.ndarray]:
    """Lateral displacement from p_t to p_{t+w} and the heading change across the window.

    The reference headings are those of the segments just outside the window (t-1 and t+w), so a
    manoeuvre inside the window does not tilt them; the lateral axis is normal to their mean, which is
    the chord direction of a circular arc. -> ([S, T-2-w], [S, T-2-w]) for t = 1..T-2-w, NaN where undefined.
    """
    n_seg = kin.heading.shape[1]                                         # T - 1
    if n_seg - w - 1 < 1:
        empty = np.full((len(xy), 0), np.nan)
        return empty, empty
    before = slice(0, n_seg - w - 1)                                     # segments t - 1
    after = slice(w + 1, n_seg)                                          # segments t + w
    ok = kin.moving[:, before] & kin.moving[:, after]
    change = kin.heading[:, after] - kin.heading[:, before]              # [S, T-2-w]
    mean_heading = kin.heading[:, before] + 0.5 * change
    d = xy[:, w + 1: n_seg] - xy[:, 1: n_seg - w]                        # p_{t+w} - p_t, t = 1..T-2-w
    lateral = -np.sin(mean_heading) * d[..., 0] + np.cos(mean_heading) * d[..., 1]
    return np.where(ok, lateral, np.nan), np.where(ok, change, np.nan)


def state_tags(xy: np.ndarray, mask: np.ndarray, dt_s: float, th: StateThresholds) -> dict[str, np.ndarray]:
    """xy [S, T, 2] (history then future), mask [S, T] -> {tag: [S] bool} for TAGS."""
    xy = np.asarray(xy, np.float64)
    kin = kinematics(xy, mask, dt_s, th.min_speed_mps)
    n_seg = kin.speed.shape[1]
    acc = windowed_acceleration(kin, _steps(th.accel_window_s, dt_s, n_seg), dt_s)
    turn = windowed_heading_change(kin, _steps(th.turn_window_s, dt_s, n_seg))
    lateral, change = windowed_lateral_shift(xy, kin, _steps(th.lane_change_window_s, dt_s, n_seg))
    with np.errstate(invalid="ignore"):
        lane_change = (np.abs(lateral) > th.lane_change_lateral_m) & \
            (np.abs(change) < np.deg2rad(th.lane_change_max_heading_deg))
        return {
            "rapid_acceleration": (acc > th.rapid_accel_mps2).any(axis=1),
            "rapid_deceleration": (acc < -th.rapid_decel_mps2).any(axis=1),
            "sharp_lane_change": lane_change.any(axis=1),
            "sharp_turn": (np.abs(turn) > np.deg2rad(th.sharp_turn_deg)).any(axis=1),
        }
