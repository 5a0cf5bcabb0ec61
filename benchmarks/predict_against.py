"""Wall time of `amd predict` on a real part for this checkout and for an earlier commit, in the same run.

The earlier commit is checked out in a temporary git worktree and run with this checkout's virtual environment
(`python -m amdcli.cli` with that tree first on PYTHONPATH); the two alternate, `--repeat` times each, and the
predictions of the last pair are compared. Run it on a quiet machine.

    .venv/bin/python benchmarks/predict_against.py data/nuscenes/val --checkpoint nuscenes --baseline cac2cc7
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pyarrow.parquet as pq

REPO = Path(__file__).resolve().parents[1]


def timed_predict(tree: Path, data: Path, checkpoint: str, out: Path, extra: list[str]) -> float:
    """Seconds `amd predict` takes from the code in `tree`."""
    env = {**os.environ, "PYTHONPATH": str(tree)}
    cmd = [sys.executable, "-m", "amdcli.cli", "predict", str(data), "--checkpoint", checkpoint, "--out", str(out),
           "--overwrite", *extra]
    t = time.perf_counter()
    subprocess.run(cmd, env=env, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=REPO)
    return time.perf_counter() - t


def same_predictions(a: Path, b: Path) -> bool:
    cols = ["sample_id", "mode", "prob", "rank_weight", "pred_x", "pred_y", "scale_x", "scale_y"]
    ta, tb = pq.read_table(a), pq.read_table(b)
    cols = [c for c in cols if c in ta.column_names and c in tb.column_names]
    return ta.select(cols).equals(tb.select(cols))


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("data", type=Path, help="a preprocessed part (e.g. data/nuscenes/val)")
    ap.add_argument("--checkpoint", default="nuscenes", help="a shipped model's name or a checkpoint")
    ap.add_argument("--baseline", required=True, help="the git commit to compare against")
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--set", action="append", default=[], help="an `amd predict --set` for both")
    args = ap.parse_args(argv)
    extra = [x for s in args.set for x in ("--set", s)]
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(tmp) / "baseline"
        subprocess.run(["git", "-C", str(REPO), "worktree", "add", "--detach", str(base), args.baseline],
                       check=True, capture_output=True)
        try:
            times = {"baseline": [], "this checkout": []}
            for _ in range(args.repeat):
                for name, tree, out in (("baseline", base, "a"), ("this checkout", REPO, "b")):
                    times[name].append(timed_predict(tree, args.data, args.checkpoint, Path(tmp) / f"{out}.parquet",
                                                     extra))
            same = same_predictions(Path(tmp) / "a.parquet", Path(tmp) / "b.parquet")
        finally:
            subprocess.run(["git", "-C", str(REPO), "worktree", "remove", "--force", str(base)], capture_output=True)
    print(f"amd predict {args.data} --checkpoint {args.checkpoint} {' '.join(extra)}".rstrip())
    for name, ts in times.items():
        print(f"  {name:14s} " + ", ".join(f"{t:.1f} s" for t in ts))
    ratio = min(times["baseline"]) / min(times["this checkout"])
    print(f"  speed-up (best of each): {ratio:.2f}x; predictions identical: {same}")


if __name__ == "__main__":
    main()
