"""Constant-velocity and Kalman baselines against hand-computed tracks and a per-sample reference filter."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from amdcli.baselines import constant_velocity, kalman_cv


def _straight(n_samples: int = 3, t_h: int = 8, speed: float = 1.3, heading: float = 0.4) -> np.ndarray:
    steps = np.arange(t_h)[None, :, None] * speed * np.array([np.cos(heading), np.sin(heading)])
    return steps + np.arange(n_samples)[:, None, None] * 5.0        # [S, T_h, 2]


def _reference_kalman(track: np.ndarray, mask: np.ndarray, t_f: int, p0=1.0, q=1e-5, r=1e-4) -> np.ndarray:
    """Textbook filter, one sample and one axis at a time, with explicit matrices."""
    F, H = np.array([[1.0, 1.0], [0.0, 1.0]]), np.array([[1.0, 0.0]])
    valid = np.flatnonzero(mask)
    first, last = valid[0], valid[-1]
    out = np.zeros((t_f, 2))
    for axis in range(2):
        z = track[:, axis]
        v0 = (z[last] - z[first]) / (last - first) if last > first else 0.0
        x, P = np.array([z[first], v0]), np.eye(2) * p0
        for t in range(first, len(z)):
            if t > first:
                x, P = F @ x, F @ P @ F.T + np.eye(2) * q
            if mask[t]:
                S = H @ P @ H.T + r
                K = P @ H.T / S
                x = x + (K * (z[t] - H @ x)).ravel()
                P = (np.eye(2) - K @ H) @ P
        for k in range(t_f):
            x = F @ x
            out[k, axis] = x[0]
    return out


def _straight_ahead(hist, steps):
    """The exact continuation of a straight constant-speed history: last point + k * step displacement."""
    return hist[:, -1:] + np.arange(1, steps + 1)[None, :, None] * (hist[:, 1] - hist[:, 0])[:, None]


def test_constant_velocity_straight_track_is_exact():
    hist = _straight()
    mask = np.ones(hist.shape[:2], bool)
    pred = constant_velocity(hist, mask, 12)
    expected = _straight_ahead(hist, 12)
    np.testing.assert_allclose(pred, expected, atol=1e-12)


def test_constant_velocity_bridges_masked_steps():
    # 1-D positions 0, 1, _, 3, _  (valid at 0, 1, 3; current frame 4 masked): velocity (3 - 1) / 2 = 1
    hist = np.zeros((1, 5, 2))
    hist[0, :, 0] = [0, 1, 99, 3, 99]
    mask = np.array([[True, True, False, True, False]])
    pred = constant_velocity(hist, mask, 3)
    np.testing.assert_allclose(pred[0, :, 0], [5.0, 6.0, 7.0])       # carried to frame 4 (= 4), then +1 per step
    np.testing.assert_allclose(pred[0, :, 1], 0.0)


def test_constant_velocity_single_valid_step_stands_still():
    hist = np.full((1, 4, 2), 7.0)
    mask = np.array([[False, False, False, True]])
    np.testing.assert_allclose(constant_velocity(hist, mask, 2), 7.0)


def test_kalman_straight_constant_speed_track_has_zero_error():
    hist = _straight()
    mask = np.ones(hist.shape[:2], bool)
    pred = kalman_cv(hist, mask, 12)
    expected = _straight_ahead(hist, 12)
    np.testing.assert_allclose(pred, expected, atol=1e-9)


def test_kalman_turn_after_straight_history_has_known_fde():
    # straight along +x at 1 m/step, then a 90 degree turn at the current frame: prediction (7 + k, 0),
    # truth (7, k) -> final error at k = 12 is sqrt(12^2 + 12^2)
    hist = np.stack([np.arange(8.0), np.zeros(8)], -1)[None]
    pred = kalman_cv(hist, np.ones((1, 8), bool), 12)
    truth = np.stack([np.full(12, 7.0), np.arange(1, 13.0)], -1)
    fde = np.linalg.norm(pred[0, -1] - truth[-1])
    assert np.isclose(fde, np.hypot(12.0, 12.0), atol=1e-9)


def test_kalman_curved_track_matches_reference_and_errs():
    # a circular arc (radius 10 m, 0.1 rad per step): the CV filter cannot follow the curvature
    ang = 0.1 * np.arange(20)
    arc = np.stack([10 * np.sin(ang), 10 * (1 - np.cos(ang))], -1)
    hist, fut = arc[None, :8], arc[8:]
    mask = np.ones((1, 8), bool)
    pred = kalman_cv(hist, mask, 12)
    np.testing.assert_allclose(pred[0], _reference_kalman(hist[0], mask[0], 12), atol=1e-9)
    fde = np.linalg.norm(pred[0, -1] - fut[-1])
    assert 9.0 < fde < 10.5        # 9.64 m: the arc turns a further 1.2 rad over the future


def test_kalman_masked_steps_are_predict_only():
    rng = np.random.default_rng(3)
    hist = np.cumsum(rng.normal(0, 1, (5, 8, 2)), axis=1)
    mask = rng.random((5, 8)) > 0.3
    mask[:, -1] = True
    mask[:, 0] = True
    pred = kalman_cv(hist, mask, 6)
    for i in range(5):
        np.testing.assert_allclose(pred[i], _reference_kalman(hist[i], mask[i], 6), atol=1e-8)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(2, 10))
def test_kalman_matches_reference_on_random_tracks(seed, t_h):
    rng = np.random.default_rng(seed)
    hist = np.cumsum(rng.normal(0, 2, (4, t_h, 2)), axis=1)
    mask = rng.random((4, t_h)) > 0.4
    mask[np.arange(4), rng.integers(0, t_h, 4)] = True               # at least one valid step each
    pred = kalman_cv(hist, mask, 5)
    assert pred.shape == (4, 5, 2)
    for i in range(4):
        np.testing.assert_allclose(pred[i], _reference_kalman(hist[i], mask[i], 5), atol=1e-6)


@settings(max_examples=30, deadline=None)
@given(st.floats(-100, 100), st.floats(-100, 100), st.floats(-np.pi, np.pi))
def test_baselines_commute_with_rigid_motion(dx, dy, theta):
    """Any frame: rotating and shifting the history rotates and shifts the prediction."""
    rng = np.random.default_rng(0)
    hist = np.cumsum(rng.normal(0, 1, (3, 8, 2)), axis=1)
    mask = np.ones((3, 8), bool)
    mask[1, 2] = False
    R = np.array([[np.cos(theta), -np.sin(theta)], [np.sin(theta), np.cos(theta)]])
    moved = hist @ R.T + np.array([dx, dy])
    for fn in (constant_velocity, kalman_cv):
        np.testing.assert_allclose(fn(moved, mask, 4), fn(hist, mask, 4) @ R.T + np.array([dx, dy]), atol=1e-6)
