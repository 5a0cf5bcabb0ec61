"""Whole-epoch training speed of `amd train` on the real data, against an earlier commit in the same run.

    .venv/bin/python benchmarks/train.py [--ref ab441ad] [--epochs 1] [--data nuscenes eth-ucy]

For each data set (nuScenes train; ETH/UCY zara1/train) this preprocesses ../shared/data with each code
version's own defaults (the reference commit is exported with `git archive` into a temporary folder and run
from there with this venv, its import taking precedence over the editable install), then times `amd train` with default settings and a fixed seed: the full model,
`--epochs` whole epochs, no validation part (validation is not training speed). Printed per run:
samples/s over the whole epochs (metrics.csv `samples_per_s`, mean over epochs), the start-up (command start
to the first step: the command's wall time minus the loop's own wall time), and the processes used. Extra
rows for the current code: one process with two threads, and one process with one thread, so the default's
choice is measured too. Runs go one at a time; the load average is printed before each.
"""

from __future__ import annotations

import argparse
import csv
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("AMD_SHARED_DATA", ROOT.parent / "shared" / "data"))
# data set -> (preprocess kind, raw root, train part, settings both versions get: the K = 10 on nuScenes)
DATA = {"nuscenes": ("nuscenes", SHARED / "nuscenes_pred_agentformer", "train", ["--set", "model.num_modes=10"]),
        "eth-ucy": ("eth-ucy", SHARED / "eth_ucy", "zara1/train", [])}


def export(ref: str, into: Path) -> Path:
    """The tree of commit `ref` in a folder of its own (imported through PYTHONPATH)."""
    into.mkdir(parents=True)
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", ref], check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(into)], input=archive, check=True)
    return into


# Runs `amd` from a given tree: the editable install's import hook is dropped first (it would import this
# checkout's amdcli whatever PYTHONPATH says), then the tree goes first on sys.path.
BOOT = ("import sys; sys.meta_path[:] = [f for f in sys.meta_path if 'editable' not in repr(f).lower()]; "
        "sys.path.insert(0, sys.argv.pop(1)); from amdcli.cli import main; sys.argv[0] = 'amd'; main()")


def amd(code: Path, *args: str) -> float:
    """Run `amd ARGS` from the code tree `code`; -> wall seconds."""
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", BOOT, str(code), *args], capture_output=True, text=True)
    if proc.returncode:
        sys.exit(f"amd {' '.join(args)} failed:\n{proc.stderr[-2000:]}")
    return time.perf_counter() - t0


def train_run(code: Path, data: Path, part: str, out: Path, epochs: int, extra: list[str]) -> dict:
    load = os.getloadavg()[0]
    wall = amd(code, "train", str(data), "--train-part", part, "--val-part", "none", "--out", str(out),
               "--epochs", str(epochs), "--seed", "0", "--quiet", *extra)
    rows = list(csv.DictReader((out / "metrics.csv").open()))
    speeds = [float(r["samples_per_s"]) for r in rows]
    return {"samples_s": sum(speeds) / len(speeds), "start_s": wall - float(rows[-1]["wall_s"]), "load": load,
            "wall_s": wall}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ref", default="ab441ad", help="the commit to compare with (default: before issue 9)")
    ap.add_argument("--epochs", type=int, default=1)
    ap.add_argument("--data", nargs="+", default=list(DATA), choices=list(DATA))
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="amd-bench-epochs-"))
    ref = export(args.ref, tmp / "ref")
    print(f"machine: {os.cpu_count()} cores; reference {args.ref}; {args.epochs} epoch(s); runs in {tmp}")
    for name in args.data:
        kind, raw, part, both = DATA[name]
        rows = []
        for label, code in (("reference", ref), ("current", ROOT)):
            data = tmp / f"{label}-{name}"
            amd(code, "preprocess", kind, str(raw), "--out", str(data))
            runs = [("default", [])]
            if label == "current":
                runs += [("1 process x 2 threads", ["--set", "processes=1", "--set", "threads=2"]),
                         ("1 process x 1 thread", ["--set", "processes=1", "--set", "threads=1"])]
            for what, extra in runs:
                r = train_run(code, data, part, tmp / f"run-{label}-{name}-{len(rows)}", args.epochs, both + extra)
                rows.append((f"{label} ({what})", r))
                print(f"  {name:8s} {label} ({what}): {r['samples_s']:7.0f} samples/s, start-up {r['start_s']:5.1f} s,"
                      f" command {r['wall_s']:6.1f} s, load before {r['load']:.2f}", flush=True)
        base = rows[0][1]["samples_s"]
        print(f"{name} {part}: " + "; ".join(f"{w} {r['samples_s'] / base:.2f}x" for w, r in rows))


if __name__ == "__main__":
    main()
