"""Per-sample metrics of one model on one part, and their averages over every subset.

A record (one row of report.csv) is the mean of minADE_k / minFDE_k / MR_k over the samples of one subset
at one horizon: {model, part, horizon_s, k, subset, n, minADE, minFDE, MR}. Samples with no valid future
step within the horizon are left out of the means (n counts the samples used).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from amdcli.metrics import mode_errors

METRICS = ("minADE", "minFDE", "MR")
OPTIONAL = ("offroad",)      # nuScenes with its rasters: the share of the first k modes that leave the drivable area


@dataclass
class SampleScores:
    """Per-sample metrics: metrics[(horizon_s, k)][name] -> [S] float64 (NaN where no valid step)."""

    model: str
    part: str
    num_modes: int
    sample_id: np.ndarray                      # [S]
    metrics: dict[tuple[float, int], dict[str, np.ndarray]]
    subsets: dict[str, np.ndarray]             # column -> [S] bool
    meta: dict


def ks_for(num_modes: int, ks: tuple[int, ...]) -> tuple[int, ...]:
    """The k values evaluated for a model with K modes: each requested k clipped to K, plus K itself."""
    return tuple(sorted({min(k, num_modes) for k in ks} | {num_modes}))


def horizon_steps(horizons_s: tuple[float, ...], dt_s: float, future_steps: int) -> dict[float, int]:
    """{horizon in seconds: number of future steps}; each horizon must be a whole number of steps."""
    out = {}
    for h in horizons_s:
        n = int(round(h / dt_s))
        if n < 1 or abs(n * dt_s - h) > 1e-6 or n > future_steps:
            raise ValueError(f"horizon {h} s is not a whole number of {dt_s} s steps within "
                             f"{future_steps * dt_s:g} s")
        out[float(h)] = n
    return out


def add_offroad(metrics: dict[tuple[float, int], dict[str, np.ndarray]],
                offroad: dict[float, np.ndarray] | None) -> None:
    """metrics[(h, k)]["offroad"] = the share of the first k modes off-road, from `offroad` {h: [S, K] bool off-road
    modes of the paths cut at that horizon} (None: no off-road figures)."""
    for h, k in metrics:
        if offroad is not None and h in offroad:
            metrics[(h, k)]["offroad"] = offroad[h][:, :k].mean(-1)


def score_samples(pred: np.ndarray, gt: np.ndarray, mask: np.ndarray, horizons: dict[float, int],
                  ks: tuple[int, ...], threshold_m: float) -> dict[tuple[float, int], dict[str, np.ndarray]]:
    """pred [S, K, T_f, 2] sorted modes, gt [S, T_f, 2], mask [S, T_f] -> per-sample metrics per (horizon, k)."""
    p, g, m = torch.as_tensor(pred), torch.as_tensor(gt), torch.as_tensor(mask, dtype=torch.bool)
    out = {}
    for h, n in horizons.items():
        ade, fde, worst = mode_errors(p[:, :, :n], g[:, :n], m[:, :n])      # [S, K] each, truncated to the horizon
        valid = m[:, :n].any(-1).numpy()                                     # [S]
        for k in ks:
            mr = (worst[:, :k] >= threshold_m).all(-1).numpy().astype(np.float64)
            out[(h, k)] = {"minADE": ade[:, :k].amin(-1).numpy(), "minFDE": fde[:, :k].amin(-1).numpy(),
                           "MR": np.where(valid, mr, np.nan)}
    return out


def pool(scores: list[SampleScores], part: str) -> SampleScores:
    """One model's scores on several parts as one set (subset columns present in every part)."""
    keys = set.intersection(*(set(s.metrics) for s in scores))
    cols = set.intersection(*(set(s.subsets) for s in scores))
    return SampleScores(scores[0].model, part, scores[0].num_modes,
                        np.concatenate([s.sample_id for s in scores]),
                        {key: {m: np.concatenate([s.metrics[key][m] for s in scores])
                               for m in (*METRICS, *OPTIONAL) if all(m in s.metrics[key] for s in scores)}
                         for key in sorted(keys)},
                        {c: np.concatenate([s.subsets[c] for s in scores]) for c in cols}, scores[0].meta)


def aggregate(scores: SampleScores) -> list[dict]:
    """Mean of every metric over every subset at every (horizon, k): a list of records."""
    names = list(scores.subsets)
    member = np.stack([scores.subsets[c] for c in names]).astype(np.float64)    # [G, S]
    records = []
    for (h, k), values in scores.metrics.items():
        valid = np.isfinite(values["minADE"])                                   # [S]
        counts = member @ valid                                                 # [G]
        shown = [m for m in (*METRICS, *OPTIONAL) if m in values]
        means = {m: (member @ np.where(valid, values[m], 0.0)) / np.maximum(counts, 1) for m in shown}
        for g, col in enumerate(names):
            n = int(counts[g])
            records.append({"model": scores.model, "part": scores.part, "horizon_s": h, "k": k, "subset": col,
                            "n": n, **{m: float(means[m][g]) if n else float("nan") for m in shown}})
    return records
