"""Matching sample ids between tables (predictions, tails, clusters, lanes) by a sorted search."""

from __future__ import annotations

import numpy as np


def positions(haystack: np.ndarray, needles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(row of each needle in haystack, found [N] bool) by binary search; haystack ids must be unique."""
    haystack, needles = np.asarray(haystack).astype(str), np.asarray(needles).astype(str)
    if len(haystack) == 0:
        return np.zeros(len(needles), np.int64), np.zeros(len(needles), bool)
    order = np.argsort(haystack, kind="stable")
    pos = np.minimum(np.searchsorted(haystack, needles, sorter=order), len(order) - 1)
    rows = order[pos]
    return rows, haystack[rows] == needles
