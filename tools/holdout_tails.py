"""Paper Table 6 figures on the scene hold-out of a training part, for choosing between training variants.

The tail tiers are the Top 1-5 % of the hold-out itself by the Kalman reference's FDE (the paper's
prediction-error criterion, amdcli/tails), so no val or test figure enters a choice. For each checkpoint:
minADE / minFDE over all K modes (the model's own modes: no mirror, no aggregation) at 2 s and at the full
horizon, on Top 1 %, 2 %, 3 %, 4 %, 5 %, the Rest and All, as JSON lines (one per checkpoint and horizon) and a
table.

    .venv/bin/python tools/holdout_tails.py data/nuscenes/train runs/a/best.pt runs/b/best.pt --json out.jsonl
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from amdcli.metrics import min_ade, min_fde
from amdcli.predict.predictors import AMDPredictor
from amdcli.predict.run import load_samples
from amdcli.tails.config import KalmanConfig
from amdcli.tails.prediction_error import kalman_errors
from amdcli.tails.top_k import top_k_flags
from amdcli.train.parts import holdout_scenes

TIERS = (1, 2, 3, 4, 5)


def subsets(samples) -> dict[str, np.ndarray]:
    """{name: [S] bool}: Top k % of `samples` by Kalman FDE, the Rest (outside Top 5 %) and All."""
    a = samples.arrays
    _, fde = kalman_errors(a["target_hist"].astype(np.float64), a["target_hist_mask"],
                           a["target_fut"].astype(np.float64), a["target_fut_mask"], KalmanConfig())
    ok = ~np.isnan(fde)
    flags = top_k_flags(np.where(ok, fde, -np.inf), samples.sample_id.astype(str), TIERS)
    out = {f"top{k}": flags[k] & ok for k in TIERS}
    out["rest"] = ok & ~flags[5]
    out["all"] = ok
    return out


def scores(loc: np.ndarray, samples, masks: dict[str, np.ndarray], steps: int) -> dict[str, list[float]]:
    """loc [S, K, T_f, 2] -> {subset: [minADE, minFDE]} over the first `steps` future steps."""
    gt = torch.from_numpy(samples.arrays["target_fut"][:, :steps].astype(np.float64))
    m = torch.from_numpy(samples.arrays["target_fut_mask"][:, :steps])
    pred = torch.from_numpy(loc[:, :, :steps].astype(np.float64))
    ade, fde = min_ade(pred, gt, m).numpy(), min_fde(pred, gt, m).numpy()
    out = {}
    for name, sel in masks.items():
        sel = sel & ~np.isnan(ade)
        out[name] = [float(ade[sel].mean()), float(fde[sel].mean()), int(sel.sum())]
    return out


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("part", type=Path, help="a preprocessed training part (e.g. data/nuscenes/train)")
    ap.add_argument("checkpoints", nargs="+", type=Path)
    ap.add_argument("--short-s", type=float, default=2.0, help="the short horizon in seconds (default 2)")
    ap.add_argument("--json", type=Path, default=None, help="append one JSON line per checkpoint and horizon")
    args = ap.parse_args(argv)
    samples = None
    for ckpt in args.checkpoints:
        predictor = AMDPredictor(ckpt)
        if samples is None:
            samples = load_samples(args.part, predictor)
            samples = samples.subset(np.flatnonzero(holdout_scenes(samples.scene_id)))
            masks = subsets(samples)
            dt = float(samples.dt_s)
        own = predictor.recipe.with_settings(ranking="probability", mirror=False, aggregate=False)
        loc = predictor.predict(samples, own, show_progress=False).loc                  # [S, K, T_f, 2]
        t_f = loc.shape[2]
        for steps in sorted({min(t_f, int(round(args.short_s / dt))), t_f}):
            res = scores(loc, samples, masks, steps)
            line = {"checkpoint": str(ckpt), "horizon_s": round(steps * dt, 3), "k": int(loc.shape[1]), **res}
            print(f"{ckpt} @ {steps * dt:g} s  " + "  ".join(f"{n} {v[0]:.3f}/{v[1]:.3f}" for n, v in res.items()))
            if args.json is not None:
                with open(args.json, "a") as f:
                    f.write(json.dumps(line) + "\n")


if __name__ == "__main__":
    main()
