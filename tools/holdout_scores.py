"""minADE_K / minFDE_K (all K modes) of runs on the windows of one scene of a part: the scene a run held out of
training (`amd train ... --val-part holdout:PREFIX`), scored on the same windows for runs whose data roots differ
(docs/experiments.md "Training on the val files too"); --ensemble scores the runs as one ensemble too, --mirror predicts
the mirrored scene as well (as `amd predict` does for models trained on mirrored scenes; an ensemble then merges
both views' modes of every run), --aggregate merges them for a single run too (`amd predict --aggregate on`),
--key-encoder predicts with each run's MoCo-DT key encoder (the EMA of the whole model its checkpoint holds).

    .venv/bin/python tools/holdout_scores.py data/eth-ucy/eth/train crowds_zara01 RUN_A/best.pt RUN_B/best.pt
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from speed_norm_check import scores  # noqa: E402

from amdcli.predict.predictors import AMDPredictor  # noqa: E402
from amdcli.predict.run import load_samples  # noqa: E402


def key_encoder_state(checkpoint: Path) -> dict[str, torch.Tensor]:
    """The model weights of a run checkpoint's MoCo-DT key encoder (`moco` entries named key_encoder.*)."""
    moco = torch.load(checkpoint, map_location="cpu", weights_only=True).get("moco") or {}
    state = {k.removeprefix("key_encoder."): v for k, v in moco.items() if k.startswith("key_encoder.")}
    if not state:
        sys.exit(f"error: {checkpoint}: no key encoder (a run checkpoint of a MoCo-DT ablation holds one)")
    return state


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("part", type=Path, help="a part folder holding the scene's windows")
    ap.add_argument("scene", help="scene id prefix, as --val-part holdout:PREFIX")
    ap.add_argument("checkpoints", type=Path, nargs="+")
    ap.add_argument("--ensemble", action="store_true", help="also score the checkpoints as one ensemble")
    ap.add_argument("--mirror", action="store_true", help="predict the mirrored scenes too")
    ap.add_argument("--aggregate", action="store_true", help="merge both views' modes (needs --mirror)")
    ap.add_argument("--key-encoder", action="store_true", help="predict with each run's momentum key encoder")
    args = ap.parse_args(argv)
    if args.key_encoder and args.ensemble:
        ap.error("--key-encoder scores single runs")
    for ckpt in args.checkpoints + ([list(args.checkpoints)] if args.ensemble else []):
        predictor = AMDPredictor(ckpt)
        if args.key_encoder:
            predictor.model.load_state_dict(key_encoder_state(ckpt))
        part = load_samples(args.part, predictor)                  # capped at the run's neighbours / lanes
        held = part.subset(np.flatnonzero(np.char.startswith(part.scene_id.astype(str), args.scene)))
        if not len(held):
            sys.exit(f"error: {args.part}: no windows of a scene starting with {args.scene!r}")
        ade, fde = scores(predictor, held, None, args.mirror, args.aggregate)
        name = " + ".join(map(str, ckpt)) if isinstance(ckpt, list) else ckpt
        print(f"{name}  {args.scene} n={len(held)}  minADE/minFDE {ade:.4f}/{fde:.4f}", flush=True)


if __name__ == "__main__":
    main()
