"""Where `amd predict`'s time goes on a real part: loading, each model forward pass (members x views), the mode
aggregation and the ranking, timed apart over the same batches as `AMDPredictor.predict` (writing the Parquet
file is left out).

    .venv/bin/python benchmarks/predict_profile.py data/nuscenes/val --checkpoint nuscenes [--threads 2]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import torch

import amdcli.api as amd
from amdcli.augment.trajectory_augmentation import mirror as mirror_scene, reflect_y
from amdcli.predict.mode_aggregation import aggregate_modes
from amdcli.predict.mode_ranking import pooled_mixture, rank_modes
from amdcli.predict.run import load_samples


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("data", type=Path)
    ap.add_argument("--checkpoint", default="nuscenes")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--batch", type=int, default=256, help="amd predict's default batch size")
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    t = {"load": 0.0, "forward": 0.0, "aggregate": 0.0, "rank": 0.0}
    t0 = time.perf_counter()
    predictor = amd.load(args.checkpoint).model
    samples = load_samples(args.data, predictor)
    t["load"] = time.perf_counter() - t0
    r, model = predictor.recipe, predictor.model
    members = len(getattr(model, "members", [model]))
    k = model.cfg.num_modes
    passes = 0
    with torch.inference_mode():
        for start in range(0, len(samples), args.batch):
            batch = samples.batch(np.arange(start, min(start + args.batch, len(samples))))
            t0 = time.perf_counter()
            out = model(batch)
            views = [(torch.softmax(out.logits.double(), -1), out.loc.double(), out.scale.double())]
            if r.mirror:
                m = model(mirror_scene(batch, torch.ones(len(batch), dtype=torch.bool)))
                views.append((torch.softmax(m.logits.double(), -1), reflect_y(m.loc.double()), m.scale.double()))
            passes += members * len(views)
            t1 = time.perf_counter()
            (prob, loc, scale), mixture = views[0], None
            if r.mirror:
                mixture = pooled_mixture(prob, loc, views[1][0], views[1][1])
                mix_scale = torch.cat([scale, views[1][2]], 1)
            if r.aggregate or loc.shape[1] > k:
                mixture = mixture if mixture is not None else (prob, loc)
                prob, loc, scale = aggregate_modes(*mixture, mix_scale if r.mirror else scale, loc[:, :k], scale[:, :k])
            t2 = time.perf_counter()
            rank_modes(r.ranking, prob, loc, scale, mixture if r.ranking == "coverage" else None,
                       predictor.nested_modes, r.miss)
            t3 = time.perf_counter()
            t["forward"] += t1 - t0
            t["aggregate"] += t2 - t1
            t["rank"] += t3 - t2
    total = sum(t.values())
    print(f"{args.data}: {len(samples)} targets, {members} member(s) x {1 + r.mirror} view(s) = "
          f"{passes // max(1, -(-len(samples) // args.batch))} forward passes per batch, {args.threads} thread(s)")
    for name, v in t.items():
        print(f"  {name:10s} {v:6.1f} s  {100 * v / total:5.1f} %")
    print(f"  {'total':10s} {total:6.1f} s")


if __name__ == "__main__":
    main()
