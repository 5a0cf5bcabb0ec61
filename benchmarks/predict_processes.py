"""Two ways of using 2 cores for `amd predict`'s batches: torch's intra-op threads against batches split over
forked one-thread processes, beside one thread, on the first N targets of a real part (the same batches and
`forecast_batch` as `AMDPredictor.predict`; loading and writing are left out). Checks the predictions agree.

    .venv/bin/python benchmarks/predict_processes.py data/nuscenes/val --checkpoint nuscenes [--targets 3072]
"""

from __future__ import annotations

import argparse
import multiprocessing
import time
from pathlib import Path

import numpy as np
import torch

import amdcli.api as amd
from amdcli.predict.predictors import forecast_batch
from amdcli.predict.run import load_samples

BATCH = 256   # amd predict's default batch size
_STATE: dict = {}


def _run(starts: list[int]) -> list[np.ndarray]:
    """The ranked mode paths of the batches that begin at `starts` -> one [B, K, T, 2] array per batch."""
    p, samples, n = _STATE["predictor"], _STATE["samples"], _STATE["n"]
    r, out = p.recipe, []
    with torch.inference_mode():
        for s in starts:
            batch = samples.batch(np.arange(s, min(s + BATCH, n)))
            out.append(forecast_batch(p.model, batch, r.ranking, r.mirror, r.aggregate, p.nested_modes, r.miss,
                                      None)[1].numpy())
    return out


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("data", type=Path)
    ap.add_argument("--checkpoint", default="nuscenes")
    ap.add_argument("--targets", type=int, default=3072)
    args = ap.parse_args(argv)
    predictor = amd.load(args.checkpoint).model
    samples = load_samples(args.data, predictor)
    n = min(args.targets, len(samples))
    _STATE.update(predictor=predictor, samples=samples, n=n)
    starts = list(range(0, n, BATCH))
    times, results = {}, {}
    for name in ("1 thread", "2 threads", "2 processes x 1 thread"):
        torch.set_num_threads(2 if name == "2 threads" else 1)
        t0 = time.perf_counter()
        if name.startswith("2 processes"):
            with multiprocessing.get_context("fork").Pool(2) as pool:
                halves = pool.map(_run, [starts[0::2], starts[1::2]])
            out = [None] * len(starts)
            out[0::2], out[1::2] = halves
        else:
            out = _run(starts)
        times[name] = time.perf_counter() - t0
        results[name] = np.concatenate(out)
    same = all(np.array_equal(results["1 thread"], v) for v in results.values())
    print(f"{args.data}: first {n} targets, predictions identical: {same}")
    for name, v in times.items():
        print(f"  {name:24s} {v:6.1f} s  {times['1 thread'] / v:4.2f}x one thread")


if __name__ == "__main__":
    main()
