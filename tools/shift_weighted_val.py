"""Validation figures re-weighted to the speed distribution of the scene a model will be used on.

The ETH/UCY val parts are later frames of the training scenes, so their minADE judges the fit to those scenes,
not the transfer to a held-out scene that moves differently (the eth scene's pedestrians walk about twice as
fast as the training scenes'; docs/experiments.md "Random scale"). This script weights every val sample by the ratio
of two speed densities, p_shift(speed) / p_val(speed), where `speed` is the target's mean observed speed over its
history and p_shift is read from the histories of SHIFT_PART alone (importance-weighted validation under
covariate shift: no future of SHIFT_PART is read). Densities are histograms over quantile bins of log-speed; a
weight is capped at --cap. It prints both parts' median speeds and, per prediction file of VAL_PART (none: the
speeds only), the plain and the weighted minADE_K / minFDE_K and the effective sample size of the weights.

    .venv/bin/python tools/shift_weighted_val.py data/eth-ucy/eth/val data/eth-ucy/eth/test A.parquet B.parquet
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from amdcli.data.ids import positions
from amdcli.data.samples import SampleSet
from amdcli.evaluate.run import EvaluateConfig, score_files


def mean_speed(part: Path) -> tuple[np.ndarray, np.ndarray]:
    """(sample ids, mean observed speed in m/s) of the targets of `part`: path length over observed time."""
    s = SampleSet.from_part(part, max_neighbors=1, lanes=False)
    xy, m = s.arrays["target_hist"][..., :2], s.arrays["target_hist_mask"]       # [S, T, 2], [S, T]
    both = m[:, 1:] & m[:, :-1]                                                   # [S, T-1]
    step = np.linalg.norm(np.diff(xy, axis=1), axis=-1) * both                    # [S, T-1]
    return s.sample_id.astype(str), step.sum(1) / np.maximum(both.sum(1), 1) / s.dt_s


def density_ratio(val_speed: np.ndarray, shift_speed: np.ndarray, bins: int, cap: float) -> np.ndarray:
    """[S_val] weights p_shift / p_val on quantile bins of the pooled log-speeds, capped, mean 1."""
    lv, ls = np.log(val_speed + 0.05), np.log(shift_speed + 0.05)                 # 5 cm/s floor for standing
    edges = np.unique(np.quantile(np.concatenate([lv, ls]), np.linspace(0, 1, bins + 1)))
    edges[0], edges[-1] = -np.inf, np.inf
    pv = np.histogram(lv, edges)[0] / len(lv)
    ps = np.histogram(ls, edges)[0] / len(ls)
    w = np.minimum(ps / np.maximum(pv, 1e-12), cap)[np.searchsorted(edges, lv, side="right") - 1]
    return w / w.mean()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("val_part", type=Path)
    ap.add_argument("shift_part", type=Path, help="the part whose histories set the target speed distribution")
    ap.add_argument("predictions", type=Path, nargs="*", help="prediction files of VAL_PART")
    ap.add_argument("--bins", type=int, default=10)
    ap.add_argument("--cap", type=float, default=20.0)
    args = ap.parse_args()

    _, shift_speed = mean_speed(args.shift_part)
    ids, val_speed = mean_speed(args.val_part)
    print(f"median speed (m/s): {args.val_part} {np.median(val_speed):.2f}, {args.shift_part} "
          f"{np.median(shift_speed):.2f}")
    if not args.predictions:
        return
    w_all = density_ratio(val_speed, shift_speed, args.bins, args.cap)
    scored, _, _, _ = score_files(args.predictions, args.val_part, EvaluateConfig(ks=[]))
    for sc in scored:
        w = w_all[positions(ids, sc.scores.sample_id)[0]]                         # [S]; score_files checked the ids
        (h, k), m = max(sc.scores.metrics.items())                                # full horizon, k = K
        ade, fde = m["minADE"], m["minFDE"]
        ess = w.sum() ** 2 / (w ** 2).sum()
        print(f"{sc.path}: K {k} at {h:g} s, n {len(w)}: minADE/minFDE {ade.mean():.4f}/{fde.mean():.4f}; "
              f"speed-weighted {np.average(ade, weights=w):.4f}/{np.average(fde, weights=w):.4f} "
              f"(effective n {ess:.0f})")


if __name__ == "__main__":
    main()
