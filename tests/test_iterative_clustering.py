"""Iterative clustering: canonical k-means labels and the feature bank."""

from __future__ import annotations

import numpy as np
import torch

from amdcli.contrastive.iterative_clustering import FeatureBank, canonical_labels, kmeans_labels


def _blobs(seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    centres = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0]])
    truth = rng.integers(0, 3, 60)
    return centres[truth] + rng.normal(0, 0.3, (60, 2)), truth


def test_canonical_labels_are_first_appearance_order():
    out, order = canonical_labels(np.array([5, 5, 2, -1, 7, 2]))
    assert out.tolist() == [0, 0, 1, -1, 2, 1]
    assert order.tolist() == [5, 2, 7]


def test_canonical_labels_stable_under_relabelling():
    labels = np.random.default_rng(1).integers(0, 6, 100)
    perm = np.random.default_rng(2).permutation(6)
    assert np.array_equal(canonical_labels(labels)[0], canonical_labels(perm[labels])[0])


def test_kmeans_labels_recover_blobs_whatever_the_seed():
    x, truth = _blobs()
    runs = [kmeans_labels(x, 3, seed) for seed in (0, 1, 2, 3)]
    for labels, dist, centers in runs:
        assert np.array_equal(labels, runs[0][0])            # same partition -> same ids
        assert np.array_equal(labels, canonical_labels(truth)[0])
        assert labels[0] == 0
        np.testing.assert_allclose(dist, np.linalg.norm(x - centers[labels], axis=1))
        assert centers.shape == (3, 2)
    # deterministic for a seed
    again = kmeans_labels(x, 3, 0)
    assert np.array_equal(again[0], runs[0][0]) and np.allclose(again[2], runs[0][2])


def test_kmeans_more_clusters_than_samples():
    labels, dist, centers = kmeans_labels(np.eye(3), n_clusters=10, seed=0)
    assert sorted(labels.tolist()) == [0, 1, 2] and centers.shape == (3, 3)
    assert np.allclose(dist, 0.0)


def test_feature_bank_collects_and_clusters():
    x, truth = _blobs()
    bank = FeatureBank(70, 2)
    bank.add(torch.arange(30), torch.from_numpy(x[:30]))
    bank.add(np.arange(30, 60), x[30:])
    labels, dist, centers = bank.cluster(3, seed=0)
    assert labels.shape == (70,) and (labels[60:] == -1).all() and np.isnan(dist[60:]).all()
    assert np.array_equal(labels[:60], canonical_labels(truth)[0])
    state = bank.state_dict()
    other = FeatureBank(70, 2)
    other.load_state_dict(state)
    assert np.array_equal(other.features, bank.features) and np.array_equal(other.filled, bank.filled)
    bank.reset()
    assert not bank.filled.any()
