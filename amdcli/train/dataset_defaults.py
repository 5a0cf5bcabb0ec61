"""Training defaults that depend on the data set (the manifest's `dataset`), under --config and --set.

nuScenes: K = 10 modes, as the paper's nuScenes protocol (minADE_5/10, minFDE_1), a peak lr of 4e-3 and mirrored scenes;
ETH/UCY keeps the ModelConfig default of K = 20 (best-of-20), trains on the 4 nearest neighbours of each window at a
peak lr of 2e-3 and refines its paths.
"""

from __future__ import annotations

# Why each value: docs/experiments.md ("Schedules: what the learning curves say (nuScenes)", "Random mirror",
# "Schedules: ETH/UCY", "Peak learning rate", "Propose-then-refine").
DATASET_DEFAULTS: dict[str, dict] = {
    "nuscenes": {"model": {"num_modes": 10}, "optim": {"lr": 4e-3}, "contrastive": {"augment": {"random_mirror": True}}},
    "eth-ucy": {"data": {"max_neighbors": 4}, "model": {"refine": True}, "optim": {"lr": 2e-3}},
}


def train_defaults(dataset: str) -> dict | None:
    """The config base for a new run on `dataset` (None: the TrainConfig defaults alone)."""
    return DATASET_DEFAULTS.get(dataset)
