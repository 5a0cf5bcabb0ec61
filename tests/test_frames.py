"""Global <-> target frame: hand-computed rotation and an exact round trip (hypothesis)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from amdcli.data.frames import heading_from_track, to_global, to_local


def test_to_local_hand_computed():
    # origin (1, 1), heading +90 deg: a point 2 m north of the origin is 2 m ahead (+x local)
    out = to_local(np.array([[1.0, 3.0]]), np.array([1.0, 1.0]), np.array(np.pi / 2))
    np.testing.assert_allclose(out, [[2.0, 0.0]], atol=1e-12)


@settings(max_examples=50, deadline=None)
@given(st.floats(-5e3, 5e3), st.floats(-5e3, 5e3), st.floats(-np.pi, np.pi),
       st.lists(st.tuples(st.floats(-5e3, 5e3), st.floats(-5e3, 5e3)), min_size=1, max_size=20))
def test_round_trip_exact(ox, oy, rot, pts):
    xy = np.array(pts)
    back = to_global(to_local(xy, np.array([ox, oy]), np.array(rot)), np.array([ox, oy]), np.array(rot))
    assert np.abs(back - xy).max() < 1e-5


def test_heading_from_track_skips_standing_still_and_masks():
    xy = np.array([[[0, 0], [1, 1], [1, 1], [1, 1]], [[0, 0], [0, 0], [0, 0], [0, 0]]], float)
    mask = np.ones((2, 4), bool)
    h = heading_from_track(xy, mask)
    np.testing.assert_allclose(h, [np.pi / 4, 0.0])


def test_headings_from_motion_fills_standing_steps():
    from amdcli.data.frames import headings_from_motion

    xy = np.array([[[0, 0], [0, 0], [1, 0], [1, 0], [1, 1]]], float)  # still, east, still, north
    h = headings_from_motion(xy, np.ones((1, 5), bool))
    np.testing.assert_allclose(h, [[0.0, 0.0, 0.0, 0.0, np.pi / 2]])
