"""Judge `amd predict --speed-norm` on scenes held out of training (docs/experiments.md "Speed normalisation").

For each held-out scene Y, a model trained on a train part less Y (`amd train DATA --train-part eth/train --val-part
holdout:Y ...`, its run folder RUNS/Y) predicts Y's windows twice, as they are and speed-normalised (the factor
from the histories alone, against the speed reference of the windows it trained on), on Y's own windows and on
copies of Y's raw file resampled in time (the position at time r·t shown at time t: the same walkers seen r
times faster, as a recording at another frame rate looks). Prints minADE_K / minFDE_K (all K modes) per case;
--faster-only judges `--speed-norm fast` (only windows faster than every training scene are scaled).

    .venv/bin/python tools/speed_norm_check.py data/eth-ucy eth/train ../shared/data/eth_ucy/eth/train RUNS \\
        crowds_zara01 biwi_hotel crowds_zara02 students00
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np
import torch

from amdcli.data.samples import SampleSet
from amdcli.metrics import min_ade, min_fde
from amdcli.predict.predictors import AMDPredictor
from amdcli.predict.run import load_samples
from amdcli.predict.speed_norm import faster_only, speed_reference, window_factors
from amdcli.preprocess.eth_ucy import EthUcyConfig, preprocess_eth_ucy

RATES = (0.5, 0.667, 1.5, 2.0)


def resample(rows: np.ndarray, r: float) -> np.ndarray:
    """Raw `frame ped x y` rows (frame step 10) seen r times faster: new frame 10k holds each pedestrian's
    position at frame 10kr, linearly interpolated between annotations at most one step apart (or annotated)."""
    out = []
    for ped in np.unique(rows[:, 1]):                                 # per pedestrian (an offline tool)
        track = rows[rows[:, 1] == ped]
        track = track[np.argsort(track[:, 0])]
        f = track[:, 0]
        k = np.arange(np.ceil(f[0] / (10 * r)), np.floor(f[-1] / (10 * r)) + 1)
        t = k * 10 * r
        i = np.clip(np.searchsorted(f, t), 1, len(f) - 1) if len(f) > 1 else np.zeros(len(t), int)
        ok = ((f[i] - f[i - 1] <= 10.5) if len(f) > 1 else np.zeros(len(t), bool)) | np.isin(t, f)
        out.append(np.c_[k[ok] * 10, np.full(ok.sum(), ped), np.interp(t[ok], f, track[:, 2]),
                         np.interp(t[ok], f, track[:, 3])])
    out = np.concatenate(out)
    return out[np.lexsort((out[:, 1], out[:, 0]))]


def scores(predictor: AMDPredictor, samples: SampleSet, factor: np.ndarray | None,
           mirror: bool = False, aggregate: bool = False) -> tuple[float, float]:
    """(minADE_K, minFDE_K) of the predictor's K modes (with `mirror`, as `amd predict --mirror on` covers them;
    with `aggregate` too, as `--aggregate on` merges both views' modes)."""
    recipe = predictor.recipe.with_settings(ranking="coverage" if mirror else "probability", mirror=mirror,
                                            aggregate=aggregate)
    fc = predictor.predict(samples, recipe, show_progress=False, speed_factor=factor)
    loc = torch.from_numpy(fc.loc)                                                # [S, K, T_f, 2]
    gt = torch.from_numpy(samples.arrays["target_fut"].astype(np.float64))        # [S, T_f, 2]
    mask = torch.from_numpy(samples.arrays["target_fut_mask"])                    # [S, T_f]
    return float(min_ade(loc, gt, mask).mean()), float(min_fde(loc, gt, mask).mean())


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("data", type=Path, help="preprocessed ETH/UCY root")
    ap.add_argument("train_part", help="the part the runs trained on less their held-out scene, e.g. eth/train")
    ap.add_argument("raw", type=Path, help="the raw folder of that part's files (<scene>_train.txt)")
    ap.add_argument("runs", type=Path, help="folder of one run per held-out scene, named after it")
    ap.add_argument("scenes", nargs="+", help="held-out scene id prefixes (as --val-part holdout:Y)")
    ap.add_argument("--rates", type=float, nargs="+", default=list(RATES), help="the time resampling rates")
    ap.add_argument("--faster-only", action="store_true", help="scale only scenes faster than the range")
    args = ap.parse_args(argv)
    print(f"{'held out':14s} {'case':12s} {'n':>6s} {'factor':>7s}  as they are    normalised")
    for y in args.scenes:
        predictor = AMDPredictor(args.runs / y / "best.pt")
        part = load_samples(args.data / args.train_part, predictor)  # capped at the run's neighbours / lanes
        held = np.char.startswith(part.scene_id.astype(str), y)
        ref = speed_reference(part.subset(np.flatnonzero(~held)))
        cases = [("windows", part.subset(np.flatnonzero(held)))]
        with tempfile.TemporaryDirectory() as tmp:
            for r in args.rates:
                raw = Path(tmp) / f"r{r}" / "copy"
                for sub in ("train", "val", "test"):
                    (raw / sub).mkdir(parents=True)
                for f in sorted(args.raw.glob(f"{y}*.txt")):
                    np.savetxt(raw / "test" / f.name, resample(np.loadtxt(f), r), fmt="%.3f", delimiter="\t")
                    for sub in ("train", "val"):
                        (raw / sub / f.name).symlink_to(raw / "test" / f.name)
                preprocess_eth_ucy(raw.parent, Path(tmp) / f"d{r}", EthUcyConfig(workers=1), quiet=True)
                cases.append((f"speed x{r:g}", load_samples(Path(tmp) / f"d{r}" / "copy" / "test", predictor)))
            for name, samples in cases:
                factor = window_factors(samples, ref)
                factor = faster_only(factor) if args.faster_only else factor
                plain = scores(predictor, samples, None)
                normed = scores(predictor, samples, factor) if (factor != 1.0).any() else plain
                shown = f"{(factor != 1.0).mean():.0%}"                     # share of the windows scaled
                print(f"{y:14s} {name:12s} {len(samples):6d} {shown:>7s}  {plain[0]:.4f}/{plain[1]:.4f}  "
                      f"{normed[0]:.4f}/{normed[1]:.4f}", flush=True)


if __name__ == "__main__":
    main()
