"""How many torch threads a command should use: the cores that are free now, not every core.

Two threads that wait on each other for every small op are several times slower than one when another job
holds a core (`amd predict` on nuScenes val: 31.7 s quiet and 98.6 s with one core busy at 2 threads, 52-55 s
either way at 1; docs/benchmarks.md). So the default counts the idle cores over a short look at /proc/stat
(Linux; elsewhere every core) and uses that many, at least one. OMP_NUM_THREADS, where set, wins.
"""

from __future__ import annotations

import os
import time

import torch


def _cpu_times() -> tuple[float, float] | None:
    try:
        with open("/proc/stat") as f:
            fields = [float(v) for v in f.readline().split()[1:]]
    except (OSError, ValueError):
        return None
    idle = fields[3] + (fields[4] if len(fields) > 4 else 0.0)               # idle + iowait
    return sum(fields), idle


def free_cores(look_s: float = 0.2) -> int:
    """The cores idle over the next `look_s` seconds (rounded, at least 1, at most the cores this process may use)."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    a = _cpu_times()
    time.sleep(look_s)
    b = _cpu_times()
    if a is None or b is None or b[0] <= a[0]:
        return cores
    share = (b[1] - a[1]) / (b[0] - a[0])                                    # idle share of all cores
    return max(1, min(cores, round(share * (os.cpu_count() or cores))))


def set_threads(threads: int = 0) -> int:
    """torch's intra-op threads: `threads` where > 0, else OMP_NUM_THREADS where set, else the free cores."""
    if threads <= 0:
        env = os.environ.get("OMP_NUM_THREADS", "")
        threads = int(env) if env.isdigit() and int(env) > 0 else free_cores()
    torch.set_num_threads(threads)
    return threads
