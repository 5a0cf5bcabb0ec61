"""Training defaults that depend on the data set (the manifest's `dataset`), under --config and --set.

nuScenes: K = 10 modes, as the paper's nuScenes protocol (minADE_5/10, minFDE_1), a peak lr of 4e-3 and mirrored scenes;
ETH/UCY keeps the ModelConfig default of K = 20 (best-of-20), trains on the 4 nearest neighbours of each window at a
peak lr of 2e-3 and refines its paths.
"""

from __future__ import annotations

DATASET_DEFAULTS: dict[str, dict] = {
    # Peak lr 4e-3: on all of nuScenes train less its hold-out, 5 epochs, seed 0, hold-out minADE_10 1.341 m
    # against 1.365 at 2e-3 and 1.546 at 1e-3 (the TrainConfig default); at 70 epochs it peaks at epoch 42 (1.139).
    # Mirrored scenes (contrastive.augment.random_mirror): 26 epochs, seed 0, one process, hold-out minADE_10 1.094 m
    # against 1.129 without (and 1.135 with mirroring plus model.dropout = 0.1); docs/model.md "Random mirror".
    # The shipped model trains 60 epochs so (hold-out 1.069, against 1.086 at 40); docs/model.md "Schedules".
    "nuscenes": {"model": {"num_modes": 10}, "optim": {"lr": 4e-3}, "contrastive": {"augment": {"random_mirror": True}}},
    # The 4 nearest of the 16 neighbours a window keeps: as accurate at one schedule (3 epochs, seed 0, val
    # best-of-20 minADE/minFDE, m) on zara1 (0.200/0.362 vs 0.203/0.370 with 8 and 0.202/0.367 with 16) and on
    # the crowded univ split (0.222/0.439 vs 0.229/0.468 and 0.230/0.448), at 1.4-1.9x the samples/s; at univ's
    # shipped 48 epochs still no clear gain: 0.1633/0.3019 vs 0.1647/0.2968 (8) and 0.1644/0.3007 (16), at 1.15x
    # and 1.3x the time (docs/model.md "Schedules: ETH/UCY").
    # No mirrored scenes by default: at 12 epochs the mirror moved the five splits' val minADE_20 by -1.0 % to
    # +1.0 % (mean 0.1836 vs 0.1839 m; 3 better, 1 equal, 1 worse): too small and mixed to call (docs/model.md
    # "Random mirror").
    # Propose-then-refine (model.refine): univ/val at 48 epochs 0.1587/0.2854 against 0.1633/0.3019, and lower on
    # both figures of the two scenes held out of the eth split that were tried (zara2, hotel; docs/model.md
    # "Propose-then-refine"), at about 1.1x the training time, 64 wide; at 128 wide lower on both figures of the
    # same two held-out scenes too (zara2 0.1244/0.2272 vs 0.1277/0.2335, hotel 0.1282/0.1916 vs 0.1290/0.1952).
    # Peak lr 2e-3: on the same two held-out scenes at 128 wide, 12 epochs, minADE_20/minFDE_20 zara2 0.1252/0.2270
    # against 0.1244/0.2272 at 1e-3 (4e-3: 0.1263/0.2278), hotel 0.1254/0.1847 against 0.1282/0.1916
    # (docs/model.md "Schedules: ETH/UCY").
    "eth-ucy": {"data": {"max_neighbors": 4}, "model": {"refine": True}, "optim": {"lr": 2e-3}},
}


def train_defaults(dataset: str) -> dict | None:
    """The config base for a new run on `dataset` (None: the TrainConfig defaults alone)."""
    return DATASET_DEFAULTS.get(dataset)
