"""Training defaults that depend on the data set (the manifest's `dataset`), under --config and --set.

nuScenes: K = 10 modes, as the paper's nuScenes protocol (minADE_5/10, minFDE_1); ETH/UCY keeps the
ModelConfig default of K = 20 (best-of-20).
"""

from __future__ import annotations

DATASET_DEFAULTS: dict[str, dict] = {
    "nuscenes": {"model": {"num_modes": 10}},
}


def train_defaults(dataset: str) -> dict | None:
    """The config base for a new run on `dataset` (None: the TrainConfig defaults alone)."""
    return DATASET_DEFAULTS.get(dataset)
