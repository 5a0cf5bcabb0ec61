"""Benchmark of `amd label-tail`: the vectorised labelling against a naive per-sample loop, same run.

Usage: .venv/bin/python benchmarks/label_tail.py [PART_DIR] [--baseline-samples 500]
PART_DIR defaults to a synthetic nuScenes-sized part (32,186 samples, 5 + 12 steps at 2 Hz, 8 neighbours).
Prints the load time, the labelling time, the whole command (tables + figure written) and the
per-sample loop over the first samples, extrapolated to the part, with the ratio.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import torch

from amdcli.data.synthetic import write_synthetic_root
from amdcli.tails.config import TailConfig
from amdcli.tails.label import _chunk_labels, label_samples, label_tail, load_agents

KEYS = ("target_hist", "target_hist_mask", "target_fut", "target_fut_mask", "target_type", "target_size",
        "nbr_hist", "nbr_hist_mask", "nbr_mask", "nbr_type", "nbr_size")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("part", nargs="?", type=Path, help="a preprocessed part folder (holding agents.parquet)")
    ap.add_argument("--baseline-samples", type=int, default=500)
    args = ap.parse_args()
    torch.set_num_threads(2)
    with tempfile.TemporaryDirectory() as tmp:
        part = args.part
        if part is None:
            root = write_synthetic_root(Path(tmp) / "data", {"train": 32186}, n_neighbors=8, history_steps=5,
                                        future_steps=12, dt_s=0.5)
            part = root / "train"
        cfg = TailConfig()
        t0 = time.perf_counter()
        samples = load_agents(part)
        t_load = time.perf_counter() - t0
        t0 = time.perf_counter()
        label_samples(samples, cfg)
        t_label = time.perf_counter() - t0
        t0 = time.perf_counter()
        label_tail(part, cfg, out=Path(tmp) / "tails", quiet=True)
        t_cmd = time.perf_counter() - t0
        n_base = min(args.baseline_samples, len(samples))
        t0 = time.perf_counter()
        for i in range(n_base):                                   # the naive way: one sample at a time
            _chunk_labels({k: samples.arrays[k][i:i + 1] for k in KEYS}, samples.dt_s, cfg)
        t_loop = (time.perf_counter() - t0) / n_base * len(samples)
    n = len(samples)
    print(f"part: {args.part or 'synthetic'}  samples: {n}  neighbours (padded): {samples.arrays['nbr_mask'].shape[1]}")
    print(f"load agents.parquet           {t_load:7.2f} s")
    print(f"label (vectorised)            {t_label:7.2f} s   {n / t_label:10.0f} samples/s")
    print(f"whole label_tail (+ writes)   {t_cmd:7.2f} s   (load + label + tails.parquet + tails.toml + tails.png)")
    print(f"per-sample loop (first {n_base}, extrapolated) {t_loop:7.2f} s")
    print(f"speed-up of the vectorised labelling over the loop: {t_loop / t_label:.0f}x")


if __name__ == "__main__":
    main()
