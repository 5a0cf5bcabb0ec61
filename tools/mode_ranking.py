"""How an AMD model's modes rank on a validation set: the numbers behind docs/model.md's L_cls paragraph.

For each target: which mode wins (lowest ADE), how probable the model thinks it is, and what the k first
modes score when ranked by the model's probability, by coverage (amdcli/predict/mode_ranking.py), by coverage
of the pooled modes of each scene and its mirror image (`amd predict --mirror on`), with those pooled modes
merged into K (`--aggregate on`), those ranked for misses (`--ranking miss`), and by an oracle (MR_K, the floor
of MR_5 for any ranking of those K modes).
Default: the shipped nuScenes model on the scene hold-out of data/nuscenes/train (the validation set of its
run; never the evaluation set val).

    .venv/bin/python tools/mode_ranking.py data/nuscenes/train
    .venv/bin/python tools/mode_ranking.py data/nuscenes/train --checkpoint runs/nuscenes-full/best.pt
    .venv/bin/python tools/mode_ranking.py data/nuscenes/train --checkpoint runs/a/best.pt --checkpoint runs/b/best.pt
    .venv/bin/python tools/mode_ranking.py data/nuscenes/val --all --miss-cost 5 --miss-cost 10 --miss-cost 20 \
        --miss-cost 40 --record docs/rankings       # the trade-off figure of docs/results.md (val.json, val.png)

--record DIR writes every ranking's figures to DIR/<part>.json and their trade-off (minADE_5 against MR_5, each
point labelled with its minFDE_1) to DIR/<part>.png.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np
import torch

from amdcli.metrics import ade, min_ade, min_fde, miss_rate
from amdcli.predict.mode_ranking import MISS_COST_M, MISS_RADIUS_M, RANKINGS, rank_modes
from amdcli.predict.predictors import AMDPredictor
from amdcli.predict.run import load_samples
from amdcli.train.parts import holdout_scenes
from amdcli.artifact.index import resolve_checkpoint

SPEED_BINS = ((0.0, 0.5), (0.5, 3.0), (3.0, 8.0), (8.0, 30.0))   # m/s, the target's last step



def _recipe(predictor, ranking: str, mirror: bool, aggregate: bool):
    """The predictor's recipe with these views and ranking."""
    return predictor.recipe.with_settings(ranking=ranking, mirror=mirror, aggregate=aggregate)

def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("part", type=Path, help="a preprocessed part folder (e.g. data/nuscenes/train)")
    ap.add_argument("--checkpoint", action="append", default=None,
                    help="run checkpoint or shipped model name (default: nuscenes); repeat for an ensemble")
    ap.add_argument("--all", action="store_true", help="every sample of the part, not only its scene hold-out")
    ap.add_argument("--miss-cost", type=float, action="append", default=None,
                    help=f"the miss ranking's cost of a miss in metres (repeat; default {MISS_COST_M:g})")
    ap.add_argument("--record", type=Path, default=None, help="write DIR/<part>.json and DIR/<part>.png")
    args = ap.parse_args(argv)
    RECORDS.clear()
    args.miss_cost = args.miss_cost or [MISS_COST_M]
    checkpoints = [resolve_checkpoint(c) for c in args.checkpoint or ["nuscenes"]]
    predictor = AMDPredictor(checkpoints if len(checkpoints) > 1 else checkpoints[0])
    samples = load_samples(args.part, predictor)
    if not args.all:
        samples = samples.subset(np.flatnonzero(holdout_scenes(samples.scene_id)))
    gt = torch.from_numpy(samples.arrays["target_fut"].astype(np.float64))           # [S, T_f, 2]
    mask = torch.from_numpy(samples.arrays["target_fut_mask"])                        # [S, T_f]
    keep = mask.any(-1)
    gt, mask = gt[keep], mask[keep]
    print(f"{' + '.join(args.checkpoint or ['nuscenes'])} on {args.part}{'' if args.all else ' (scene hold-out)'}: {int(keep.sum())} targets")
    for ranking in RANKINGS:     # the coverage keeps a nested model's sets first (loss.nested_modes)
        fc = predictor.predict(samples, _recipe(predictor, ranking, False, False), show_progress=False)
        loc = torch.from_numpy(fc.loc)[keep]                                          # [S, K, T_f, 2] ranked
        k = loc.shape[1]
        if ranking == "probability":
            prob = torch.from_numpy(fc.prob)[keep]                                    # [S, K] sorted
            winner = ade(loc, gt, mask).argmin(1)                                     # [S] rank of the winner
            freq = np.bincount(winner.numpy(), minlength=k) / len(winner)
            entropy = float(-(prob * prob.clamp_min(1e-12).log()).sum(1).mean())
            print(f"  mean top probability {float(prob[:, 0].mean()):.3f}, entropy {entropy:.2f} nats "
                  f"(ln {k} = {math.log(k):.2f}); the most probable mode wins for {freq[0]:.1%}")
            print(f"  the winner's rank by probability, share 0..{k - 1}: "
                  + " ".join(f"{f:.2f}" for f in freq))
            hist = samples.arrays["target_hist"][keep.numpy()]                        # [S, T_h, 2]
            speed = np.linalg.norm(hist[:, -1] - hist[:, -2], axis=-1) / samples.dt_s  # [S] m/s
            ahead = np.sort(loc[:, :, -1, 0].numpy(), axis=1)                         # [S, K] rungs by endpoint
            for lo, hi in SPEED_BINS:
                s_bin = (speed >= lo) & (speed < hi)
                if s_bin.any():
                    print(f"  at {lo:g}-{hi:g} m/s ({s_bin.sum()}): modes end "
                          + " ".join(f"{x:.0f}" for x in ahead[s_bin].mean(0))
                          + f" m ahead; truth {gt[s_bin.tolist(), -1, 0].mean():.0f} +- "
                          f"{gt[s_bin.tolist(), -1, 0].std():.0f} m")
            print(f"  MR_{k} (any ranking's floor for MR_5) {float(miss_rate(loc, gt, mask, k).double().mean()):.3f}, "
                  f"minADE_{k} {float(min_ade(loc, gt, mask, k).mean()):.3f}")
        _scores(f"ranked by {ranking:11s}", loc, gt, mask,
                f"{ranking}{f' {MISS_COST_M:g} m' if ranking == 'miss' else ''}, one view")
    mirrored = predictor.predict(samples, _recipe(predictor, "coverage", True, False), show_progress=False)
    _scores("mirrored + coverage (--mirror on)", torch.from_numpy(mirrored.loc)[keep], gt, mask, "coverage, both views")
    merged = predictor.predict(samples, _recipe(predictor, "coverage", True, True), show_progress=False)
    _scores("mirrored, aggregated (--aggregate on)", torch.from_numpy(merged.loc)[keep], gt, mask,
            "coverage, both views merged")
    prob, loc, scale = (torch.from_numpy(a)[keep] for a in (merged.model_prob, merged.loc, merged.scale))
    for cost in args.miss_cost:       # the same merged modes, ranked again (in batches: [B, K, 144 K] costs)
        ranked = torch.cat([rank_modes("miss", prob[i:i + 512], loc[i:i + 512], scale[i:i + 512],
                                       miss=(cost, MISS_RADIUS_M))[1] for i in range(0, len(loc), 512)])
        _scores(f"aggregated, ranked for misses (--ranking miss, miss_cost_m={cost:g})", ranked, gt, mask,
                f"miss {cost:g} m, both views merged")
    if args.record:
        _record(args.record, args.part.name, f"{' + '.join(args.checkpoint or ['nuscenes'])} on {args.part}"
                f"{'' if args.all else ' (scene hold-out)'}, {int(keep.sum())} targets")


RECORDS: list[dict] = []


def _scores(label: str, loc: torch.Tensor, gt: torch.Tensor, mask: torch.Tensor, name: str = "") -> None:
    k = loc.shape[1]
    RECORDS.append({"ranking": name or label, "minADE_5": float(min_ade(loc, gt, mask, 5).mean()),
                    f"minADE_{k}": float(min_ade(loc, gt, mask, k).mean()),
                    "minFDE_1": float(min_fde(loc, gt, mask, 1).mean()),
                    "MR_5": float(miss_rate(loc, gt, mask, 5).double().mean()),
                    f"MR_{k}": float(miss_rate(loc, gt, mask, k).double().mean())})
    print(f"  {label}: minADE_5 {float(min_ade(loc, gt, mask, 5).mean()):.3f}  minADE_{k} "
          f"{float(min_ade(loc, gt, mask, k).mean()):.3f}  minFDE_{k} {float(min_fde(loc, gt, mask, k).mean()):.3f}  "
          f"minFDE_1 {float(min_fde(loc, gt, mask, 1).mean()):.3f}  "
          f"MR_5 {float(miss_rate(loc, gt, mask, 5).double().mean()):.3f}  "
          f"MR_{k} {float(miss_rate(loc, gt, mask, k).double().mean()):.3f}")


def _record(folder: Path, part: str, title: str) -> None:
    """DIR/<part>.json (every ranking's figures) and DIR/<part>.png (minADE_5 against MR_5, minFDE_1 written)."""
    import json

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder.mkdir(parents=True, exist_ok=True)
    (folder / f"{part}.json").write_text(json.dumps({"title": title, "records": RECORDS}, indent=1) + "\n")
    points: dict[tuple, list[str]] = {}          # rankings with the same figures share a point
    for r in RECORDS:
        points.setdefault((r["MR_5"], r["minADE_5"], r["minFDE_1"]), []).append(r["ranking"])
    fig, ax = plt.subplots(figsize=(7.0, 4.6))
    for (mr, ade5, fde1), names in points.items():
        miss = names[0].startswith("miss")
        ax.scatter(mr, ade5, color="tab:red" if miss else "tab:blue", s=28, zorder=3)
        ax.annotate(" = ".join(names) + f"\nminFDE_1 {fde1:.2f}", (mr, ade5), fontsize=6.5, xytext=(4, 3),
                    textcoords="offset points", ha="right" if mr > 0.57 else "left")
    ax.set_xlabel("MR_5 (share of targets whose 5 first modes all miss by 2 m or more)")
    ax.set_ylabel("minADE_5 (m)")
    ax.set_title(title, fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(folder / f"{part}.png", dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    main()
