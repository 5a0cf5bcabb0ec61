"""An independent, straightforward Social-GAN windowing for the ETH/UCY tests (loops and dicts on purpose).

It follows agrimgupta92/sgan `sgan/data/trajectories.py` loop for loop, with no code shared with
amdcli: unique sorted frames, every window of obs+pred consecutive frames at stride 1, a pedestrian
qualifies when annotated in every frame of the window, a window counts when more than min_ped qualify.
"""

from __future__ import annotations

import math

import numpy as np


def load_rows(path) -> np.ndarray:
    """[R, 4] frame ped x y, with numpy's own text reader (not amdcli's)."""
    return np.loadtxt(path, ndmin=2)


def reference_windows(rows: np.ndarray, obs: int = 8, pred: int = 12, min_ped: int = 1) -> dict:
    """{(current frame, ped): {"window": [frames], "neighbours": set of peds}} for every sample."""
    seq = obs + pred
    by_frame: dict[float, dict[float, tuple[float, float]]] = {}
    for f, p, x, y in rows.tolist():
        by_frame.setdefault(f, {})[p] = (x, y)
    frames = sorted(by_frame)
    samples = {}
    for idx in range(max(len(frames) - seq + 1, 0)):  # sgan's extra last window is short: never kept
        window = frames[idx:idx + seq]
        peds_in_window = set()
        for f in window:
            peds_in_window |= set(by_frame[f])
        full = [p for p in sorted(peds_in_window) if all(p in by_frame[f] for f in window)]
        if len(full) > min_ped:
            for p in full:
                samples[(int(window[obs - 1]), int(p))] = {"window": window, "neighbours": peds_in_window - {p}}
    return samples


def position_table(rows: np.ndarray) -> dict:
    """{(frame, ped): (x, y)} of the raw rows."""
    return {(int(f), int(p)): (x, y) for f, p, x, y in rows.tolist()}


def observed_distance(table: dict, window: list, target: int, other: int, obs: int = 8) -> float:
    """Distance to `other` at its last observed frame of the window's history (inf if never observed)."""
    for f in reversed(window[:obs]):
        if (int(f), other) in table:
            (x0, y0), (x1, y1) = table[(int(f), target)], table[(int(f), other)]
            return math.hypot(x1 - x0, y1 - y0)
    return math.inf
