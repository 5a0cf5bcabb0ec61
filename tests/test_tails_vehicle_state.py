"""Vehicle-state tags on synthetic manoeuvres: each tag fires on its manoeuvre and not on a cruise."""

from __future__ import annotations

import numpy as np
import pytest

from amdcli.tails.config import PedestrianThresholds, StateThresholds
from amdcli.tails.vehicle_state import kinematics, state_tags

DT = 0.5
T = 17                     # nuScenes: 5 history + 12 future steps


def _integrate(speed: np.ndarray, yaw_rate: np.ndarray, sub: int = 50) -> np.ndarray:
    """Positions every DT from speed(t) [m/s] and yaw rate(t) [rad/s] given at fine time steps."""
    dt = DT / sub
    yaw = np.cumsum(yaw_rate) * dt
    xy = np.cumsum(np.stack([np.cos(yaw), np.sin(yaw)], -1) * speed[:, None] * dt, axis=0)
    return np.vstack([[0.0, 0.0], xy])[::sub][:T]


def _fine_t(sub: int = 50) -> np.ndarray:
    return np.arange((T - 1) * sub + 1) * DT / sub


def _tags(xy: np.ndarray, th=None) -> dict[str, bool]:
    out = state_tags(xy[None], np.ones((1, len(xy)), bool), DT, th or StateThresholds())
    return {k: bool(v[0]) for k, v in out.items()}


def _only(tags: dict[str, bool], *names: str) -> None:
    assert {k for k, v in tags.items() if v} == set(names), tags


def test_cruise_has_no_tag():
    t = _fine_t()
    _only(_tags(_integrate(np.full_like(t, 12.0), np.zeros_like(t))))


def test_rapid_acceleration():
    t = _fine_t()
    speed = 4.0 + 3.5 * np.clip(t - 2.0, 0, 2.0)              # +3.5 m/s^2 for 2 s
    _only(_tags(_integrate(speed, np.zeros_like(t))), "rapid_acceleration")


def test_rapid_deceleration():
    t = _fine_t()
    speed = np.clip(14.0 - 5.0 * np.clip(t - 3.0, 0, None), 3.0, None)   # -5 m/s^2 from 14 to 3 m/s
    _only(_tags(_integrate(speed, np.zeros_like(t))), "rapid_deceleration")


def test_comfortable_braking_is_normal():
    t = _fine_t()
    speed = np.clip(14.0 - 1.5 * t, 3.0, None)                # -1.5 m/s^2: ordinary braking
    _only(_tags(_integrate(speed, np.zeros_like(t))))


def test_sharp_lane_change():
    # 10 m/s, a 3.5 m lateral shift with a cosine profile over 2.5 s: heading back to 0 at the end
    x = 10.0 * DT * np.arange(T)
    tt = DT * np.arange(T)
    y = 1.75 * (1 - np.cos(np.pi * np.clip((tt - 2.0) / 2.5, 0, 1)))
    _only(_tags(np.stack([x, y], -1)), "sharp_lane_change")


def test_slow_lane_drift_is_not_sharp():
    x = 10.0 * DT * np.arange(T)
    y = np.linspace(0, 1.5, T)                                  # 1.5 m over 8 s
    _only(_tags(np.stack([x, y], -1)))


def test_sharp_turn():
    t = _fine_t()
    yaw_rate = np.where((t > 2.0) & (t < 4.0), np.pi / 4, 0.0)  # 90 degrees in 2 s at 7 m/s
    _only(_tags(_integrate(np.full_like(t, 7.0), yaw_rate)), "sharp_turn")


def test_gentle_curve_is_neither_turn_nor_lane_change():
    # 15 m/s on a constant-curvature road, 4.6 deg/s: over a 3 s window the chord leaves the initial heading
    # by about 5 m sideways, but a circular arc has no lateral shift against the mean heading
    t = _fine_t()
    _only(_tags(_integrate(np.full_like(t, 15.0), np.full_like(t, 0.08))))


def test_standing_still_with_jitter_is_normal():
    rng = np.random.default_rng(0)
    xy = rng.normal(0, 0.05, (T, 2))
    _only(_tags(xy))


def test_pedestrian_thresholds_are_separate():
    # a pedestrian walking 1.4 m/s who stops within 0.8 s: a rapid stop for a pedestrian, not for a car
    dt_ped, n = 0.4, 20
    t = np.arange(n) * dt_ped
    speed = np.clip(1.4 - 1.75 * np.clip(t - 3.0, 0, None), 0, None)
    x = np.r_[0, np.cumsum(speed[:-1] * dt_ped)]
    xy = np.stack([x, np.zeros(n)], -1)[None]
    mask = np.ones((1, n), bool)
    assert state_tags(xy, mask, dt_ped, PedestrianThresholds())["rapid_deceleration"][0]
    assert not state_tags(xy, mask, dt_ped, StateThresholds())["rapid_deceleration"][0]


def test_kinematics_heading_unwraps_across_pi():
    ang = np.linspace(np.pi - 0.5, np.pi + 0.5, T)               # heading crosses +-pi
    xy = np.cumsum(np.stack([np.cos(ang), np.sin(ang)], -1) * 5.0, axis=0)[None]
    kin = kinematics(xy, np.ones((1, T), bool), DT, 1.0)
    assert np.all(np.diff(kin.heading[0]) > 0)
    assert kin.heading[0, -1] - kin.heading[0, 0] == pytest.approx(ang[-1] - ang[1], abs=1e-9)


def test_masked_steps_do_not_invent_manoeuvres():
    x = 10.0 * DT * np.arange(T)
    xy = np.stack([x, np.zeros(T)], -1)
    xy[8] = (500.0, 500.0)                                      # garbage at a masked step
    mask = np.ones((1, T), bool)
    mask[0, 8] = False
    out = state_tags(xy[None], mask, DT, StateThresholds())
    assert not any(v[0] for v in out.values())
