"""Benchmark of `amd preprocess`: wall time and peak memory at 1/4, 1/2 and all of the input, plus baselines.

Each measurement runs in a fresh Python process, so its peak RSS is its own (main process and, separately,
the largest worker). One function per data set; `--dataset all` runs every one.

    .venv/bin/python benchmarks/preprocess.py --dataset eth-ucy [--raw ../shared/data/eth_ucy] [--workers 2]

ETH/UCY: the fractions keep the first 1/4, 1/2, all of the annotated frames of every file (same layout, so
every part keeps its files and the work scales with the rows). Baselines measured in the same run:
(a) the Social-GAN reference loop (sgan/data/trajectories.py, counting samples only) on one split's files,
against `amd preprocess` on the same split; (b) writing the same tables with the shared writer alone (the
floor every adapter pays: schema building + Parquet), against the whole preprocess.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared" / "data"

_RUN = r"""
import json, resource, sys, time
from pathlib import Path
t0 = time.perf_counter()
{body}
wall = time.perf_counter() - t0
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
child = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
print(json.dumps(dict(wall_s=wall, peak_mib=peak, worker_peak_mib=child, **extra)))
"""


def measure(body: str) -> dict:
    """Run `body` (which sets `extra`) in a fresh interpreter; wall time and peak RSS."""
    out = subprocess.run([sys.executable, "-c", _RUN.format(body=body)], capture_output=True, text=True, cwd=ROOT)
    if out.returncode:
        raise SystemExit(out.stderr)
    return json.loads(out.stdout.strip().splitlines()[-1])


def truncate_eth_ucy(raw: Path, dst: Path, fraction: float) -> int:
    """Copy the Social-GAN layout keeping the first `fraction` of each file's annotated frames; rows kept."""
    import numpy as np

    rows = 0
    for f in sorted(raw.glob("*/*/*.txt")):
        if f.parts[-3] not in ("eth", "hotel", "univ", "zara1", "zara2"):
            continue
        data = np.loadtxt(f, ndmin=2)
        frames = np.unique(data[:, 0])
        keep = data[data[:, 0] <= frames[max(int(len(frames) * fraction) - 1, 0)]]
        out = dst / f.relative_to(raw)
        out.parent.mkdir(parents=True, exist_ok=True)
        np.savetxt(out, keep, fmt=["%d", "%.1f", "%.10g", "%.10g"], delimiter="\t")
        rows += len(keep)
    return rows


def bench_eth_ucy(args) -> list[str]:
    raw = Path(args.raw or SHARED / "eth_ucy")
    lines = [f"## eth-ucy ({raw}, workers={args.workers})", "",
             "| input | raw rows | samples | agent rows | wall s | s per 100k agent rows | peak MiB (main) | peak MiB (worker) |",
             "|---|---|---|---|---|---|---|---|"]
    tmp = Path(tempfile.mkdtemp(prefix="bench-pre-"))
    try:
        for frac in (0.25, 0.5, 1.0):
            src = tmp / f"raw{frac}"
            n_raw = truncate_eth_ucy(raw, src, frac)
            r = measure(f"""
from amdcli.preprocess.eth_ucy import EthUcyConfig, preprocess_eth_ucy
c = preprocess_eth_ucy(Path({str(src)!r}), Path({str(tmp / 'out')!r}), EthUcyConfig(workers={args.workers}),
                       overwrite=True, quiet=True)
extra = dict(samples=sum(v['samples'] for v in c.values()), rows=sum(v['agent_rows'] for v in c.values()))
""")
            lines.append(f"| {frac:g} of the frames | {n_raw} | {r['samples']} | {r['rows']} | {r['wall_s']:.2f} | "
                         f"{r['wall_s'] / r['rows'] * 1e5:.3f} | {r['peak_mib']:.0f} | {r['worker_peak_mib']:.0f} |")
            print(lines[-1], flush=True)
        full_wall = r["wall_s"]
        # (b) the writer alone on the tables the full run produced (read back from its output)
        w = measure(f"""
import pyarrow.parquet as pq
from amdcli.data.manifest import part_dirs
from amdcli.data.samples import SampleSet
parts = part_dirs(Path({str(tmp / 'out')!r}))
tables = {{k: pq.read_table(d / 'agents.parquet') for k, d in parts.items()}}
t0 = time.perf_counter()
for k, t in tables.items():
    pq.write_table(t, {str(tmp)!r} + '/w.parquet')
extra = dict(parquet_only_s=time.perf_counter() - t0)
""")
        # (a) the Social-GAN reference loop against us, on one split
        split = "zara1"
        ref = measure(f"""
import sys; sys.path.insert(0, {str(ROOT / 'benchmarks')!r})
from preprocess import social_gan_reference_count
n = sum(social_gan_reference_count(f) for f in sorted(Path({str(raw / split)!r}).glob('*/*.txt')))
extra = dict(samples=n)
""")
        ours = measure(f"""
from amdcli.preprocess.eth_ucy import EthUcyConfig, preprocess_eth_ucy
c = preprocess_eth_ucy(Path({str(raw / split)!r}), Path({str(tmp / 'out1')!r}), EthUcyConfig(workers={args.workers}),
                       overwrite=True, quiet=True)
extra = dict(samples=sum(v['samples'] for v in c.values()))
""")
        assert ref["samples"] == ours["samples"], (ref, ours)
        lines += ["", f"- Social-GAN reference loop on {split}/ (samples only, no output): {ref['wall_s']:.2f} s; "
                      f"`amd preprocess eth-ucy {split}` with output: {ours['wall_s']:.2f} s "
                      f"(x{ref['wall_s'] / ours['wall_s']:.1f} faster, same {ours['samples']} samples)",
                  f"- Parquet writing alone (pyarrow.write_table of the full run's tables, the floor): "
                  f"{w['parquet_only_s']:.2f} s = {w['parquet_only_s'] / full_wall:.0%} of the full run's {full_wall:.2f} s"]
        print("\n".join(lines[-2:]))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return lines


def social_gan_reference_count(path: Path, obs_len: int = 8, pred_len: int = 12, min_ped: int = 1) -> int:
    """The sample count of agrimgupta92/sgan TrajectoryDataset for one file, transcribed loop for loop."""
    import math

    import numpy as np

    data = np.loadtxt(path, ndmin=2)
    seq_len = obs_len + pred_len
    frames = np.unique(data[:, 0]).tolist()
    frame_data = [data[frame == data[:, 0], :] for frame in frames]
    num_sequences = int(math.ceil((len(frames) - seq_len + 1) / 1))
    total = 0
    for idx in range(0, num_sequences + 1):
        curr_seq_data = np.concatenate(frame_data[idx:idx + seq_len], axis=0)
        considered = 0
        for ped_id in np.unique(curr_seq_data[:, 1]):
            curr_ped_seq = curr_seq_data[curr_seq_data[:, 1] == ped_id, :]
            pad_front = frames.index(curr_ped_seq[0, 0]) - idx
            pad_end = frames.index(curr_ped_seq[-1, 0]) - idx + 1
            if pad_end - pad_front == seq_len:
                considered += 1
        if considered > min_ped:
            total += considered
    return total


DATASETS = {"eth-ucy": bench_eth_ucy}  # nuScenes: bench_nuscenes (engineer B)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dataset", choices=[*DATASETS, "all"], default="all")
    ap.add_argument("--raw", help="raw input folder (default ../shared/data/<data set>)")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    for name, fn in DATASETS.items():
        if args.dataset in (name, "all"):
            fn(args)


if __name__ == "__main__":
    main()
