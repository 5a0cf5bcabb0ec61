"""Disc time-to-collision against closed forms: head-on, parallel, crossing, overlapping, diverging."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from amdcli.data.schema import AGENT_TYPES
from amdcli.tails.config import RiskConfig
from amdcli.tails.time_to_collision import disc_radius, min_ttc, min_ttc_and_gap, step_velocity, ttc_discs

DT = 0.5


def _track(start, velocity, t_h=5, dt=DT):
    """[T_h, 2] positions ending at `start` (the current frame) moving at `velocity` m/s."""
    k = np.arange(t_h - 1, -1, -1)[:, None]
    return np.asarray(start, float) - k * dt * np.asarray(velocity, float)


def _pair_ttc(p1, v1, p2, v2, r1=1.0, r2=1.0, along_history=False):
    t1 = _track(p1, v1)[None]
    t2 = _track(p2, v2)[None, None]
    return min_ttc(t1, np.ones((1, 5), bool), np.array([r1]), t2, np.ones((1, 1, 5), bool),
                   np.array([[r2]]), DT, along_history)[0]


def test_head_on_matches_closed_form():
    d, v1, v2, r1, r2 = 30.0, 5.0, 7.0, 1.2, 0.8
    ttc = _pair_ttc((0, 0), (v1, 0), (d, 0), (-v2, 0), r1, r2)
    assert ttc == pytest.approx((d - r1 - r2) / (v1 + v2), rel=1e-9)


def test_history_steps_count_when_the_current_frame_is_safe():
    # the neighbour approaches head-on at 7 m/s, then swerves sideways at the current frame (step 4)
    target = _track((0, 0), (5, 0))[None]                                   # [1, 5, 2]
    nbr = np.array([[[30 + 4 * 3.5, 0], [30 + 3 * 3.5, 0], [30 + 2 * 3.5, 0], [30 + 3.5, 0], [30, 10]]])
    args = (np.ones((1, 5), bool), np.array([1.0]), nbr[None], np.ones((1, 1, 5), bool), np.array([[1.0]]), DT)
    now_only = min_ttc(target, *args, along_history=False)[0]
    along = min_ttc(target, *args, along_history=True)[0]
    assert np.isinf(now_only)
    # at step 3 the gap is 30 + 3.5 - (-2.5) = 36 m, closing at 12 m/s, radii 1 + 1
    assert along == pytest.approx((36.0 - 2.0) / 12.0, rel=1e-9)


def test_parallel_same_velocity_is_infinite():
    assert np.isinf(_pair_ttc((0, 0), (10, 0), (0, 3.5), (10, 0)))


def test_parallel_lanes_passing_never_collide():
    assert np.isinf(_pair_ttc((0, 0), (10, 0), (20, 3.5), (-10, 0)))  # offset 3.5 m > 2 m summed radius


def test_diverging_is_infinite():
    assert np.isinf(_pair_ttc((0, 0), (-5, 0), (10, 0), (5, 0)))


def test_crossing_hand_computed():
    # target heads +x from (-10, 0) at 5 m/s, neighbour heads +y from (0, -10) at 5 m/s; radii 1 + 1.
    # d(t) = (10 - 5t) * (1, -1)  ->  |d| = sqrt(2) (10 - 5t) = 2  ->  t = 2 - 2 / (5 sqrt 2)
    ttc = _pair_ttc((-10, 0), (5, 0), (0, -10), (0, 5))
    assert ttc == pytest.approx(2 - 2 / (5 * np.sqrt(2)), rel=1e-9)


def test_crossing_behind_misses():
    # the neighbour crosses the target's path 4 s after the target has passed: no overlap ever
    ttc = _pair_ttc((-10, 0), (5, 0), (0, -30), (0, 5))
    assert np.isinf(ttc)


def test_overlapping_is_zero_even_when_diverging():
    assert _pair_ttc((0, 0), (-1, 0), (1.5, 0), (1, 0)) == 0.0


def test_ttc_discs_vectorised_matches_scalar_cases():
    d = np.array([[30.0, 0], [0, 3.5], [1.0, 0], [10, 0]])
    w = np.array([[-12.0, 0], [0, 0], [3, 0], [5, 0]])
    out = ttc_discs(d, w, np.full(4, 2.0))
    np.testing.assert_allclose(out, [28 / 12, np.inf, 0.0, np.inf])


def test_masked_steps_and_padded_neighbours_are_ignored():
    target = _track((0, 0), (5, 0))[None]
    nbr = np.stack([_track((30, 0), (-7, 0)), _track((3, 0), (0, 0))])[None]   # second: would overlap
    nmask = np.ones((1, 2, 5), bool)
    nmask[0, 1] = False                                                         # ... but is padding
    ttc = min_ttc(target, np.ones((1, 5), bool), np.array([1.0]), nbr, nmask, np.array([[1.0, 1.0]]), DT)
    assert ttc[0] == pytest.approx(28 / 12)
    no_nbr = min_ttc(target, np.ones((1, 5), bool), np.array([1.0]), nbr, np.zeros((1, 2, 5), bool),
                     np.ones((1, 2)), DT)
    assert np.isinf(no_nbr[0])


def test_step_velocity_bridges_a_gap():
    xy = np.array([[0.0, 0], [1, 0], [99, 99], [3, 0]])
    mask = np.array([True, True, False, True])
    v, ok = step_velocity(xy, mask, 0.5)
    assert ok.tolist() == [False, True, False, True]
    np.testing.assert_allclose(v[3], [2.0, 0.0])                 # (3 - 1) m over 2 steps of 0.5 s
    np.testing.assert_allclose(v[1], [2.0, 0.0])


def test_disc_radius_rules_and_type_defaults():
    size = np.array([[4.5, 1.9], [np.nan, np.nan], [np.nan, np.nan], [np.nan, np.nan], [np.nan, 2.0]])
    types = np.array([AGENT_TYPES.index(t) for t in ("car", "pedestrian", "bus", "bicycle", "car")])
    mean = RiskConfig(radius_rule="mean_half_extent")
    np.testing.assert_allclose(disc_radius(size, types, mean), [1.6, 0.2, (10 + 2.8) / 4, (1.8 + 0.7) / 4, 1.6])
    half_width = RiskConfig()                                    # the default rule
    np.testing.assert_allclose(disc_radius(size, types, half_width), [0.95, 0.2, 1.4, 0.35, 0.95])
    diag = RiskConfig(radius_rule="half_diagonal", pedestrian_radius_m=0.3)
    np.testing.assert_allclose(disc_radius(size[:2], types[:2], diag), [np.hypot(4.5, 1.9) / 2, 0.3])


def test_gap_is_negative_inside_overlap():
    target = _track((0, 0), (0, 0))[None]
    nbr = np.stack([_track((1.5, 0), (0, 0)), _track((0, 5), (0, 0))])[None]
    ttc, gap = min_ttc_and_gap(target, np.ones((1, 5), bool), np.array([1.0]), nbr, np.ones((1, 2, 5), bool),
                               np.array([[1.0, 1.0]]), DT)
    assert ttc[0] == 0.0 and gap[0] == pytest.approx(-0.5)


@settings(max_examples=50, deadline=None)
@given(st.integers(0, 2**31 - 1), st.floats(-np.pi, np.pi), st.floats(-50, 50), st.floats(-50, 50))
def test_ttc_is_invariant_to_rigid_motion(seed, theta, dx, dy):
    rng = np.random.default_rng(seed)
    target = np.cumsum(rng.normal(0, 1, (3, 5, 2)), axis=1)
    nbr = np.cumsum(rng.normal(0, 1, (3, 4, 5, 2)), axis=2) + rng.normal(0, 4, (3, 4, 1, 2))
    tmask, nmask = np.ones((3, 5), bool), rng.random((3, 4, 5)) > 0.2
    r_t, r_n = rng.uniform(0.2, 1.5, 3), rng.uniform(0.2, 1.5, (3, 4))
    R = np.array([[np.cos(theta), -np.sin(theta)], [np.sin(theta), np.cos(theta)]])
    base = min_ttc(target, tmask, r_t, nbr, nmask, r_n, DT)
    moved = min_ttc(target @ R.T + (dx, dy), tmask, r_t, nbr @ R.T + (dx, dy), nmask, r_n, DT)
    assert (base >= 0).all()
    np.testing.assert_allclose(moved, base, rtol=1e-6, atol=1e-9)


def _reference_min_ttc(target, tmask, r_t, nbr, nmask, r_n, dt):
    """Loops over samples, neighbours and steps; velocity from the previous valid step of each agent."""
    out = np.full(len(target), np.inf)
    for s in range(len(target)):
        for n in range(nbr.shape[1]):
            for t in range(target.shape[1]):
                prev_t = [k for k in range(t) if tmask[s, k]]
                prev_n = [k for k in range(t) if nmask[s, n, k]]
                if not (tmask[s, t] and nmask[s, n, t] and prev_t and prev_n):
                    continue
                vt = (target[s, t] - target[s, prev_t[-1]]) / ((t - prev_t[-1]) * dt)
                vn = (nbr[s, n, t] - nbr[s, n, prev_n[-1]]) / ((t - prev_n[-1]) * dt)
                d, w, R = nbr[s, n, t] - target[s, t], vn - vt, r_t[s] + r_n[s, n]
                if d @ d <= R * R:
                    out[s] = 0.0
                    continue
                a, b, c = w @ w, 2 * d @ w, d @ d - R * R
                if a > 0 and b < 0 and b * b - 4 * a * c >= 0:
                    out[s] = min(out[s], (-b - np.sqrt(b * b - 4 * a * c)) / (2 * a))
    return out


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_min_ttc_matches_a_loop_reference(seed):
    rng = np.random.default_rng(seed)
    s, n, t = 4, 3, 5
    target = np.cumsum(rng.normal(0, 1, (s, t, 2)), axis=1)
    nbr = np.cumsum(rng.normal(0, 1, (s, n, t, 2)), axis=2) + rng.normal(0, 3, (s, n, 1, 2))
    tmask, nmask = rng.random((s, t)) > 0.2, rng.random((s, n, t)) > 0.3
    nmask[0] = False                                                             # a sample without neighbours
    r_t, r_n = rng.uniform(0.2, 1.0, s), rng.uniform(0.2, 1.0, (s, n))
    np.testing.assert_allclose(min_ttc(target, tmask, r_t, nbr, nmask, r_n, DT),
                               _reference_min_ttc(target, tmask, r_t, nbr, nmask, r_n, DT), rtol=1e-9)
