"""Scene speed normalisation at prediction time (`amd predict --speed-norm`).

A scene whose walkers move at a speed outside the range that the training scenes span among themselves (a
recording at another frame rate or scale: the eth file of ETH/UCY walks about 2.4 times faster than the other
scenes) is scaled about each target so that its speed matches the training windows', predicted, and the modes
scaled back. Scenes inside that range are left as they are: there a speed difference is behaviour the model
has seen. `faster_only` keeps only the scenes faster than every training scene: walkers at twice the usual
speed point to another time scale, where a slow scene may be a dense crowd. Only the histories set the
factor, never the futures. Measured in docs/model.md "Scene speed normalisation".
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from amdcli.data.samples import SampleSet

MOVING_MS = 0.3     # a target moves if its last observed step is faster (m/s): standing groups do not set a speed
MIN_MOVING = 20     # moving targets a scene needs to have a speed of its own; fewer: never normalised
SCALED = ("target_hist", "nbr_hist", "lane_nodes")   # the positions an input scene is scaled by (target frame)


@dataclass(frozen=True)
class SpeedReference:
    """The training windows' speed and how far their scenes' speeds spread about it."""

    moving_ms: float    # median last-step speed of the training windows' moving targets
    ratio_min: float    # lowest and highest moving_ms / a training scene's own speed
    ratio_max: float

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, value: dict) -> "SpeedReference":
        return cls(float(value["moving_ms"]), float(value["ratio_min"]), float(value["ratio_max"]))


def last_step_speed(samples: SampleSet) -> np.ndarray:
    """[S] float64 m/s of each target's last observed step; NaN where one of its last two steps is missing."""
    hist = samples.arrays["target_hist"].astype(np.float64)                  # [S, T_h, 2]
    mask = samples.arrays["target_hist_mask"]                                # [S, T_h]
    speed = np.linalg.norm(hist[:, -1] - hist[:, -2], axis=-1) / samples.dt_s  # [S]
    return np.where(mask[:, -1] & mask[:, -2], speed, np.nan)


def moving_speed(speed: np.ndarray) -> float:
    """Median of the moving targets' speeds (> MOVING_MS); NaN with fewer than MIN_MOVING of them."""
    moving = speed[speed > MOVING_MS]                                        # NaN compares False
    return float(np.median(moving)) if len(moving) >= MIN_MOVING else float("nan")


def scene_speeds(samples: SampleSet) -> tuple[np.ndarray, np.ndarray]:
    """(scene ids [U], their moving speeds [U], NaN for a scene with too few moving targets); a loop over
    scenes, not samples."""
    speed = last_step_speed(samples)
    scenes, inverse, counts = np.unique(samples.scene_id.astype(str), return_inverse=True, return_counts=True)
    groups = np.split(speed[np.argsort(inverse, kind="stable")], np.cumsum(counts)[:-1])   # one per scene
    return scenes, np.array([moving_speed(g) for g in groups])


def speed_reference(train: SampleSet) -> SpeedReference:
    """The reference of a training set: its moving speed and its scenes' ratios to it (scenes with too few moving
    targets left out; a set with no scene of its own speed has the ratio range [1, 1])."""
    ref = moving_speed(last_step_speed(train))
    if not np.isfinite(ref):
        raise ValueError(f"{train.source}: fewer than {MIN_MOVING} moving targets; no speed reference")
    ratios = ref / scene_speeds(train)[1]
    ratios = ratios[np.isfinite(ratios)]
    return SpeedReference(ref, float(ratios.min(initial=1.0)), float(ratios.max(initial=1.0)))


def scene_factors(samples: SampleSet, ref: SpeedReference) -> dict[str, float]:
    """{scene id: the factor its positions are scaled by}: ref.moving_ms / the scene's speed where that ratio
    lies outside the training scenes' [ratio_min, ratio_max], else 1 (and 1 for a scene too still to tell)."""
    scenes, speeds = scene_speeds(samples)
    ratio = ref.moving_ms / speeds                                           # [U], NaN where unknown
    outside = np.isfinite(ratio) & ((ratio < ref.ratio_min) | (ratio > ref.ratio_max))
    return {str(s): float(r) if o else 1.0 for s, r, o in zip(scenes, ratio, outside)}


def faster_only(factors: dict[str, float]) -> dict[str, float]:
    """`scene_factors` of the scenes faster than every training scene alone (the others 1): a reference's range
    holds 1 (ratio_min <= 1 <= ratio_max), so those are the factors below 1."""
    return {s: f if f < 1.0 else 1.0 for s, f in factors.items()}


def sample_factors(samples: SampleSet, factors: dict[str, float]) -> np.ndarray:
    """[S] float64: each sample's scene factor."""
    scenes, inverse = np.unique(samples.scene_id.astype(str), return_inverse=True)
    return np.array([factors[s] for s in scenes], np.float64)[inverse]


def scaled_samples(samples: SampleSet, factor: np.ndarray) -> SampleSet:
    """The samples with every input position scaled about its target by `factor` [S] (futures untouched)."""
    arrays = dict(samples.arrays)
    for key in SCALED:
        f = factor.reshape((-1,) + (1,) * (arrays[key].ndim - 1))
        arrays[key] = (arrays[key] * f).astype(arrays[key].dtype)
    return SampleSet(arrays, samples.sample_id, samples.scene_id, samples.frame, samples.dt_s, samples.source,
                     samples.target_agent_id)
