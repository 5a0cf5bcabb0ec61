"""The pseudo-labels of a run: the initial ones (amd cluster output or one clustering of the initial
encoder) and iterative clustering (IC) on the epoch's feature bank, with the same k-means as `amd cluster`.

K-means runs on rank 0 and its labels are broadcast, so every rank trains with identical labels.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from sklearn.metrics import adjusted_rand_score

from amdcli.contrastive.encode import encode_all
from amdcli.contrastive.iterative_clustering import kmeans_labels
from amdcli.contrastive.motion_labels import clustering_features, motion_descriptors
from amdcli.data.samples import SampleSet
from amdcli.train.config import TrainConfig
from amdcli.train.distributed import DistInfo, broadcast_
from amdcli.train.pseudo_labels import labels_from_clusters
from amdcli.train.state import RunState


def _kmeans_broadcast(features: np.ndarray, cfg: TrainConfig, info: DistInfo, seed: int) -> torch.Tensor:
    labels = torch.zeros(len(features), dtype=torch.long)
    if info.is_main:
        c = cfg.contrastive
        labels = torch.from_numpy(np.asarray(kmeans_labels(features, c.n_clusters, seed, c.kmeans_n_init)[0],
                                             np.int64))
    return broadcast_(labels, info)


def read_init_labels(init_labels: Path | None, train: SampleSet, train_part: str) -> torch.Tensor | None:
    """[S] labels from an `amd cluster` clusters.parquet (`--init-labels`), checked before anything is written."""
    if init_labels is None:
        return None
    return torch.from_numpy(labels_from_clusters(init_labels, train.sample_id, train_part))


def train_motion(train: SampleSet, cfg: TrainConfig) -> np.ndarray:
    """[S, M] motion descriptors of the training windows (contrastive/motion_labels.py)."""
    a = train.arrays
    return motion_descriptors(a["target_hist"], a["target_hist_mask"], a["target_fut"], a["target_fut_mask"],
                              cfg.contrastive.motion_stride)


def initial_labels(model: torch.nn.Module, train: SampleSet, cfg: TrainConfig, info: DistInfo,
                   device: torch.device, preset: torch.Tensor | None) -> torch.Tensor:
    """[S] labels the run starts with: `preset` (from --init-labels), else k-means of the windows' motion
    (`label_source` "motion", "motion+embedding") or of the initial encoder's features. For the noIC ablation
    these stay fixed for the whole run (the paper's static clustering).
    """
    if preset is not None:
        return preset
    if cfg.contrastive.label_source != "embedding":
        return _kmeans_broadcast(clustering_features(train_motion(train, cfg), None, "motion"), cfg, info, cfg.seed)
    features = encode_all(model, train, cfg.val_batch_size, device)             # [S, D]
    return _kmeans_broadcast(features, cfg, info, cfg.seed)


def cluster_labels(model: torch.nn.Module, train: SampleSet, state: RunState, cfg: TrainConfig,
                   info: DistInfo, device: torch.device) -> torch.Tensor:
    """IC: k-means on this epoch's feature bank -> the new [S] pseudo-labels.

    Samples the epoch did not visit (the remainder after equal shards of whole batches) are encoded
    now with the current encoder, so every sample gets a label from this clustering.
    """
    source = cfg.contrastive.label_source
    if source == "motion":                       # the motion does not change: the labels the run started with
        return state.pseudo_labels
    bank = state.bank
    missing = np.flatnonzero(~bank.filled)
    if len(missing):
        bank.add(missing, encode_all(model, train, cfg.val_batch_size, device, indices=missing))
    motion = train_motion(train, cfg) if source == "motion+embedding" else None
    return _kmeans_broadcast(clustering_features(motion, bank.features, source), cfg, info,
                             cfg.seed + state.epoch + 1)


def label_agreement(old: np.ndarray, new: np.ndarray) -> float:
    """Adjusted Rand index of two labelings (1 = the same partition, ~0 = unrelated)."""
    return float(adjusted_rand_score(old, new))
