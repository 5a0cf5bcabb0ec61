"""Social-GAN windowing of one ETH/UCY file, vectorised.

The protocol of agrimgupta92/sgan `sgan/data/trajectories.py` (also Social-STGCNN `utils.py`), which the
ETH/UCY tables of the paper use: the file's annotated frames, unique and sorted, are cut into every window
of `seq = history + future` consecutive frames at stride 1 (frame-id gaps are not closed, as there); a
pedestrian is a sample of a window when it is annotated in all `seq` frames of it; a window is kept only
when more than `min_ped` pedestrians qualify. Every other pedestrian annotated anywhere in a kept window
is a neighbour of each of its samples (masked where it is not annotated); the `max_neighbors` nearest are
kept, nearest first, by the distance to the target at the neighbour's last observed frame (the current
frame where it is annotated there); neighbours seen only in the future come last, by id.

How: rows sorted by (pedestrian, frame) and laid out on a per-pedestrian timeline from its first to its
last frame (O(rows) memory in practice, never frames x pedestrians); a cumulative count over it gives, for
every (pedestrian, window) pair that overlaps, how many of the window's frames the pedestrian has. The
tracks of the pedestrians of each kept window are gathered once; samples and neighbours index them.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from amdcli.errors import AmdInputError
from amdcli.preprocess.eth_ucy_parse import RawTrack

PAIR_CHUNK = 1 << 16  # (sample, neighbour) pairs whose distances are computed at once (bounds memory)


def ragged_arange(counts: np.ndarray) -> np.ndarray:
    """[0..c0-1, 0..c1-1, ...] for counts [c0, c1, ...]."""
    counts = np.asarray(counts, np.int64)
    ends = np.cumsum(counts)
    return np.arange(ends[-1] if len(ends) else 0) - np.repeat(ends - counts, counts)


@dataclass
class Timeline:
    """Row lookup by (pedestrian index, frame index): one slot per frame between a pedestrian's first and last."""

    first: np.ndarray   # [P] first frame index of each pedestrian
    last: np.ndarray    # [P] last frame index
    base: np.ndarray    # [P] offset of the pedestrian's first slot
    slot: np.ndarray    # [sum of spans] sorted row index, -1 where the pedestrian is not annotated

    def rows(self, ped: np.ndarray, frame: np.ndarray) -> np.ndarray:
        """Sorted row index of each (ped, frame) pair, -1 where there is none.

        ped [n, 1] and frame [n, T] (or any shapes that broadcast, ped the smaller one): per-pedestrian
        lookups happen before broadcasting, so they cost n, not n x T."""
        first, last, base = self.first[ped], self.last[ped], self.base[ped] - self.first[ped]
        inside = (frame >= first) & (frame <= last)
        return np.where(inside, self.slot[np.where(inside, base + frame, 0)], -1)


@dataclass
class FileWindows:
    """The samples of one file and their neighbours, as indices into the file's (window, pedestrian) tracks."""

    frames: np.ndarray         # [F] int64 annotated frame ids, sorted
    peds: np.ndarray           # [P] int64 pedestrian ids, sorted
    seen_window: np.ndarray    # [N] int64 first frame index of a kept window (sorted)
    seen_ped: np.ndarray       # [N] int64 a pedestrian annotated in it (sorted within the window)
    seen_xy: np.ndarray        # [N, seq, 2] float64 its positions over the window's frames (0 where absent)
    seen_mask: np.ndarray      # [N, seq] bool annotated at that frame
    sample_seen: np.ndarray    # [S] int64 the target's entry in seen_*, samples in (window, ped) order
    nbr_sample: np.ndarray     # [M] int64 sample of each kept neighbour (sorted; nearest first within)
    nbr_seen: np.ndarray       # [M] int64 the neighbour's entry in seen_*
    n_seen: np.ndarray         # [S] int64 neighbours annotated in the window before the cap

    @property
    def sample_window(self) -> np.ndarray:
        return self.seen_window[self.sample_seen]

    @property
    def sample_ped(self) -> np.ndarray:
        return self.seen_ped[self.sample_seen]


def social_gan_windows(track: RawTrack, history_steps: int, future_steps: int, min_ped: int,
                       max_neighbors: int, path: Path) -> FileWindows:
    """Window one file (see module docstring); refuses a file shorter than one window."""
    seq = history_steps + future_steps
    frames, fi = np.unique(track.frame, return_inverse=True)
    if len(frames) < seq:
        raise AmdInputError(path, f"has {len(frames)} annotated frames, fewer than one window of {seq} "
                                  f"({history_steps} observed + {future_steps} future)")
    peds, pi = np.unique(track.ped, return_inverse=True)
    order = np.lexsort((fi, pi))
    fi, pi, xy = fi[order], pi[order], track.xy[order]
    n_p, n_w = len(peds), len(frames) - seq + 1
    per_ped = np.bincount(pi, minlength=n_p)
    start = np.cumsum(per_ped) - per_ped
    first, last = fi[start], fi[start + per_ped - 1]
    span = last - first + 1
    base = np.cumsum(span) - span
    slot = np.full(int(span.sum()), -1, np.int64)
    slot[base[pi] + fi - first[pi]] = np.arange(len(fi))
    timeline = Timeline(first, last, base, slot)
    present = np.r_[0, np.cumsum(slot >= 0)]                      # [slots + 1] cumulative presence

    # every (pedestrian, window) pair whose window overlaps the pedestrian's span
    lo, hi = np.maximum(first - seq + 1, 0), np.minimum(last, n_w - 1)
    n_cand = np.maximum(hi - lo + 1, 0)
    c_ped = np.repeat(np.arange(n_p), n_cand)
    c_win = lo[c_ped] + ragged_arange(n_cand)
    a = np.maximum(c_win, first[c_ped]) - first[c_ped] + base[c_ped]
    b = np.minimum(c_win + seq - 1, last[c_ped]) - first[c_ped] + base[c_ped]
    count = present[b + 1] - present[a]                            # frames of the window the ped has
    full = count == seq
    kept_window = np.bincount(c_win[full], minlength=n_w) > min_ped    # Social-GAN: considered > min_ped
    seen = kept_window[c_win] & (count > 0)                          # annotated in a kept window
    by_window = np.lexsort((c_ped[seen], c_win[seen]))               # window, then pedestrian id order
    n_win, n_ped, n_full = c_win[seen][by_window], c_ped[seen][by_window], full[seen][by_window]
    rows = timeline.rows(n_ped[:, None], n_win[:, None] + np.arange(seq))   # [N, seq]
    seen_mask = rows >= 0
    seen_xy = np.where(seen_mask[..., None], xy[np.maximum(rows, 0)], 0.0)  # [N, seq, 2]
    n_start = np.searchsorted(n_win, np.arange(n_w))
    n_count = np.bincount(n_win, minlength=n_w)
    sample_seen = np.flatnonzero(n_full)                             # [S]

    # (sample, other pedestrian of its window) pairs, then the nearest max_neighbors per sample
    s_win = n_win[sample_seen]
    per_sample = n_count[s_win]
    p_sample = np.repeat(np.arange(len(sample_seen)), per_sample)
    p_seen = n_start[s_win][p_sample] + ragged_arange(per_sample)
    other = p_seen != sample_seen[p_sample]
    p_sample, p_seen = p_sample[other], p_seen[other]
    n_seen = np.bincount(p_sample, minlength=len(sample_seen))
    dist = _observed_distance(seen_xy, seen_mask, sample_seen[p_sample], p_seen, history_steps)
    # one stable sort by (sample, distance): d/(1+d)/2 maps [0, inf] into [0, 0.5] monotonically, so adding
    # it to the (sorted, integer) sample index orders within each sample; ties keep pedestrian-id order
    frac = np.divide(dist, 1.0 + dist, out=np.ones_like(dist), where=np.isfinite(dist))
    nearest = np.argsort(p_sample + 0.5 * frac, kind="stable")
    p_sample, p_seen = p_sample[nearest], p_seen[nearest]
    rank = np.arange(len(p_sample)) - (np.cumsum(n_seen) - n_seen)[p_sample]
    keep = rank < max_neighbors
    return FileWindows(frames=frames, peds=peds, seen_window=n_win, seen_ped=n_ped, seen_xy=seen_xy,
                       seen_mask=seen_mask, sample_seen=sample_seen, nbr_sample=p_sample[keep],
                       nbr_seen=p_seen[keep], n_seen=n_seen)


def _observed_distance(seen_xy: np.ndarray, seen_mask: np.ndarray, target: np.ndarray, other: np.ndarray,
                       history_steps: int) -> np.ndarray:
    """[pairs] target-neighbour distance at the neighbour's last observed step (the current frame where it is
    annotated there); inf for a neighbour seen only in the future. Only observed steps count, so the choice
    of neighbours leaks nothing of the future into the model's input."""
    hist_mask = seen_mask[:, :history_steps]                            # [N, T_h]
    last = history_steps - 1 - np.argmax(hist_mask[:, ::-1], axis=1)    # [N] last observed step of each entry
    observed = hist_mask.any(axis=1)                                     # [N]
    at_last = seen_xy[np.arange(len(last)), last]                        # [N, 2] its position there
    dist = np.empty(len(target))
    for lo in range(0, len(target), PAIR_CHUNK):                         # chunks of pairs, vectorised inside
        sl = slice(lo, lo + PAIR_CHUNK)
        o = other[sl]
        d = seen_xy[target[sl], last[o]] - at_last[o]                    # [c, 2] target at the same step
        dist[sl] = np.where(observed[o], np.hypot(d[:, 0], d[:, 1]), np.inf)
    return dist
