"""Motion descriptors and pseudo-labels from them (contrastive/motion_labels.py, train/labels.py)."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from amdcli.contrastive.motion_labels import clustering_features, cv_velocity, motion_descriptors


def _track(vx: float, fut: list[tuple[float, float]]):
    hist = np.array([[[-2 * vx, 0.0], [-vx, 0.0], [0.0, 0.0]]])                 # [1, 3, 2] ending at the origin
    return hist, np.ones((1, 3), bool), np.array([fut], float), np.ones((1, len(fut)), bool)


def test_constant_velocity_has_zero_motion():
    hist, hm, fut, fm = _track(1.0, [(1, 0), (2, 0), (3, 0), (4, 0)])
    assert np.allclose(motion_descriptors(hist, hm, fut, fm, stride=1), 0.0)


def test_residual_by_hand_and_stride_ends_at_the_last_step():
    # velocity 1 m/step along x; the future brakes to a stop at x = 1 and turns left 1 m at the end
    hist, hm, fut, fm = _track(1.0, [(1, 0), (1, 0), (1, 0), (1, 1)])
    d = motion_descriptors(hist, hm, fut, fm, stride=2)                          # steps 1 and 3
    assert d.tolist() == [[-1.0, 0.0, -3.0, 1.0]]


def test_mirror_image_has_the_same_descriptor():
    hist, hm, fut, fm = _track(1.0, [(1, 0.2), (2, 0.6), (3, 1.2)])
    mirrored = fut * np.array([1.0, -1.0])
    a = motion_descriptors(hist, hm, fut, fm, stride=1)
    b = motion_descriptors(hist * np.array([1.0, -1.0]), hm, mirrored, fm, stride=1)
    assert np.allclose(a, b)
    assert a[0, -1] > 0                                                           # canonical: final y >= 0


def test_velocity_across_a_gap_and_missing_future_steps():
    hist = np.array([[[-4.0, 0.0], [9.0, 9.0], [0.0, 0.0]]])
    hm = np.array([[True, False, True]])                                          # 4 m over 2 steps
    assert cv_velocity(hist, hm).tolist() == [[2.0, 0.0]]
    fut = np.array([[[2.0, 0.0], [0.0, 0.0], [7.0, 0.0]]])
    fm = np.array([[True, False, True]])                                          # step 2 missing
    d = motion_descriptors(hist, hm, fut, fm, stride=1)
    assert d.tolist() == [[0.0, 0.0, 0.0, 0.0, 1.0, 0.0]]                        # forward-filled residual


def test_a_history_of_one_point_extrapolates_standing_still():
    hist = np.zeros((1, 3, 2)); hm = np.array([[False, False, True]])
    fut = np.array([[[1.0, 0.0], [2.0, 0.0]]]); fm = np.ones((1, 2), bool)
    assert motion_descriptors(hist, hm, fut, fm, stride=1).tolist() == [[1.0, 0.0, 2.0, 0.0]]


@settings(max_examples=30, deadline=None)
@given(st.integers(1, 6), st.integers(2, 12), st.integers(1, 4))
def test_shape_and_finite(s, t_f, stride):
    rng = np.random.default_rng(s * 100 + t_f)
    hist = rng.normal(size=(s, 4, 2)); hm = rng.random((s, 4)) < 0.7
    fut = rng.normal(size=(s, t_f, 2)); fm = rng.random((s, t_f)) < 0.7
    d = motion_descriptors(hist, hm, fut, fm, stride)
    assert d.shape == (s, 2 * len(range(t_f - 1, -1, -stride))) and np.isfinite(d).all()


def test_clustering_features_scale_and_concatenate():
    motion = np.array([[3.0, 4.0], [0.0, 0.0]])                                   # rms row norm sqrt(25 / 2)
    emb = np.eye(2, dtype=np.float32)
    m = clustering_features(motion, None, "motion")
    assert np.isclose(np.sqrt((m ** 2).sum(1).mean()), 1.0)
    both = clustering_features(motion, emb, "motion+embedding")
    assert both.shape == (2, 4) and np.array_equal(both[:, 2:], emb)
    assert clustering_features(None, emb, "embedding") is not None
    with pytest.raises(ValueError):
        clustering_features(motion, emb, "future")


def test_motion_labels_isolate_a_rare_manoeuvre():
    # 95 windows cruise, 5 brake hard: k-means on the motion puts the 5 in a cluster of their own
    s = 100
    hist = np.tile(np.array([[[-2.0, 0.0], [-1.0, 0.0], [0.0, 0.0]]]), (s, 1, 1))
    fut = np.tile(np.arange(1, 7, dtype=float)[None, :, None] * np.array([1.0, 0.0]), (s, 1, 1))
    rng = np.random.default_rng(0)
    fut += rng.normal(0, 0.05, fut.shape)
    fut[:5] = 0.5                                                                 # stopped
    from amdcli.contrastive.iterative_clustering import kmeans_labels

    d = motion_descriptors(hist, np.ones((s, 3), bool), fut, np.ones((s, 6), bool))
    labels = kmeans_labels(clustering_features(d, None, "motion"), 2, seed=0)[0]
    assert len(set(labels[:5])) == 1 and labels[0] not in set(labels[5:])
