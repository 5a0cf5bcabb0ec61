"""Online iterative clustering (IC), paper Sec. "Online Iterative Clustering Strategy".

During an epoch the target features of every mini-batch go into a FeatureBank; at the configured
interval, k-means (scikit-learn) on the bank gives the pseudo-labels DCL uses from then on. The same
`kmeans_labels` serves `amd cluster` and the static clustering of the noIC ablation.

Labels are canonical: cluster ids are renumbered in order of first appearance over the samples
(the first sample is in cluster 0, the next sample of a new cluster opens cluster 1, ...), so two
clusterings that make the same partition give the same labels, whatever ids k-means assigned.
"""

from __future__ import annotations

import warnings

import numpy as np
import torch
from sklearn.cluster import KMeans
from sklearn.exceptions import ConvergenceWarning


def canonical_labels(labels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """labels [S] (any ids, -1 = none) -> (canonical [S], order [C]) where canonical id j was id order[j]."""
    labels = np.asarray(labels)
    valid = labels >= 0
    ids, first = np.unique(labels[valid], return_index=True)
    order = ids[np.argsort(first)]                                         # [C] ids by first appearance
    lut = np.full(int(labels.max(initial=-1)) + 1, -1, np.int64)
    lut[order] = np.arange(len(order))
    out = np.full(labels.shape, -1, np.int64)
    out[valid] = lut[labels[valid]]
    return out, order


def kmeans_labels(features: np.ndarray, n_clusters: int, seed: int,
                  n_init: int = 1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """k-means on features [S, D] -> (labels [S] int64 canonical, distances [S] to own centre, centers [C, D]).

    C = min(n_clusters, S). Deterministic for a given seed.
    """
    features = np.asarray(features, dtype=np.float64)
    if features.ndim != 2 or len(features) == 0:
        raise ValueError(f"k-means needs features [S, D] with S > 0, got shape {features.shape}")
    k = max(1, min(int(n_clusters), len(features)))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)           # duplicate points: fewer distinct clusters
        km = KMeans(n_clusters=k, n_init=n_init, random_state=seed).fit(features)
    labels, order = canonical_labels(km.labels_)
    centers = km.cluster_centers_[order]                                   # [C', D] in canonical order
    distances = np.linalg.norm(features - centers[labels], axis=1)
    return labels, distances, centers


class FeatureBank:
    """Per-sample features of the training set [S, D], filled batch by batch during an epoch."""

    def __init__(self, n_samples: int, dim: int):
        self.features = np.zeros((n_samples, dim), np.float32)
        self.filled = np.zeros(n_samples, bool)

    def add(self, index: torch.Tensor | np.ndarray, features: torch.Tensor | np.ndarray) -> None:
        """Store features [B, D] of the samples at training-set positions index [B] (latest wins)."""
        if isinstance(index, torch.Tensor):
            index = index.detach().cpu().numpy()
        if isinstance(features, torch.Tensor):
            features = features.detach().cpu().numpy()
        self.features[index] = features
        self.filled[index] = True

    def reset(self) -> None:
        self.filled[:] = False

    def cluster(self, n_clusters: int, seed: int, n_init: int = 1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """k-means over the filled rows -> (labels [S], -1 where unfilled; distances [S], NaN there; centers)."""
        rows = np.flatnonzero(self.filled)
        labels = np.full(len(self.filled), -1, np.int64)
        distances = np.full(len(self.filled), np.nan)
        lab, dist, centers = kmeans_labels(self.features[rows], n_clusters, seed, n_init)
        labels[rows], distances[rows] = lab, dist
        return labels, distances, centers

    def state_dict(self) -> dict[str, torch.Tensor]:
        """Tensors only, for a weights_only checkpoint."""
        return {"features": torch.from_numpy(self.features.copy()), "filled": torch.from_numpy(self.filled.copy())}

    def load_state_dict(self, state: dict[str, torch.Tensor]) -> None:
        self.features = state["features"].numpy().astype(np.float32).copy()
        self.filled = state["filled"].numpy().astype(bool).copy()
