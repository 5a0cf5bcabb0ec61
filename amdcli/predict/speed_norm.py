"""Speed normalisation at prediction time (`amd predict --speed-norm`), window by window.

A window whose agents move at a speed outside the range that the training scenes span among themselves (a
recording at another frame rate or scale: the eth file of ETH/UCY walks about 2.4 times faster than the other
scenes) is scaled about its target so that its speed matches the training windows', predicted, and the modes
scaled back. `faster_only` scales only the windows faster than every training scene. A window's speed is the
median last-step speed of its moving agents (the target and its neighbours, as observed at the window's
time): every prediction stays a function of its own window, online as offline; a predicted part and any
subset of it give the same predictions for the windows they share. Only histories set the factor, never
futures. Off unless asked for; measured in docs/experiments.md "Speed normalisation".
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from amdcli.data.samples import SampleSet

MOVING_MS = 0.3     # a target moves if its last observed step is faster (m/s): standing groups do not set a speed
MIN_MOVING = 20     # moving targets a training scene needs to have a speed of its own (the reference)
MIN_WINDOW_MOVING = 3   # moving agents a window needs to have a speed of its own; fewer: never normalised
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


def window_speeds(samples: SampleSet) -> np.ndarray:
    """[S] float64 m/s: the median last-step speed of each window's moving agents (target and neighbours, speed
    > MOVING_MS, their last two steps observed); NaN with fewer than MIN_WINDOW_MOVING of them."""
    a = samples.arrays
    hist = np.concatenate([a["target_hist"][:, None], a["nbr_hist"]], 1).astype(np.float64)      # [S, 1+N, T_h, 2]
    mask = np.concatenate([a["target_hist_mask"][:, None], a["nbr_hist_mask"]], 1)              # [S, 1+N, T_h]
    speed = np.linalg.norm(hist[..., -1, :] - hist[..., -2, :], axis=-1) / samples.dt_s      # [S, 1+N]
    moving = mask[..., -1] & mask[..., -2] & (speed > MOVING_MS)
    enough = moving.sum(1) >= MIN_WINDOW_MOVING
    ranked = np.sort(np.where(moving, speed, np.inf), axis=1)                # [S, 1+N] moving ones first
    n = moving.sum(1)
    rows = np.arange(len(n))
    lo, hi = ranked[rows, np.maximum((n - 1) // 2, 0)], ranked[rows, np.maximum(n // 2, 0)]
    return np.where(enough, (lo + hi) / 2, np.nan)                            # the median of the moving ones


def window_factors(samples: SampleSet, ref: SpeedReference) -> np.ndarray:
    """[S] float64: ref.moving_ms / the window's speed where that ratio lies outside the training scenes'
    [ratio_min, ratio_max], else 1 (and 1 for a window too still to tell)."""
    ratio = ref.moving_ms / window_speeds(samples)                           # [S], NaN where unknown
    outside = np.isfinite(ratio) & ((ratio < ref.ratio_min) | (ratio > ref.ratio_max))
    return np.where(outside, ratio, 1.0)


def faster_only(factors: np.ndarray) -> np.ndarray:
    """`window_factors` of the windows faster than every training scene alone (the others 1): a reference's range
    holds 1 (ratio_min <= 1 <= ratio_max), so those are the factors below 1."""
    return np.where(factors < 1.0, factors, 1.0)


def scaled_samples(samples: SampleSet, factor: np.ndarray) -> SampleSet:
    """The samples with every input position scaled about its target by `factor` [S] (futures untouched)."""
    arrays = dict(samples.arrays)
    for key in SCALED:
        f = factor.reshape((-1,) + (1,) * (arrays[key].ndim - 1))
        arrays[key] = (arrays[key] * f).astype(arrays[key].dtype)
    return SampleSet(arrays, samples.sample_id, samples.scene_id, samples.frame, samples.dt_s, samples.source,
                     samples.target_agent_id)
