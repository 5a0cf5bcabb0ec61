"""Whether AMD's contrastive parts act: the figures `amd train` writes to metrics.csv (and `amd cluster` reports).

- pseudo-labels: cluster sizes (largest and smallest share, entropy as a share of log C) and how the tail lies in
  them: normalised mutual information with the Top 1 % / Top 5 % tags and the vehicle-state tag, and the share
  of the Top 1 % / 5 % in the smallest clusters that together hold at most `SMALL_SHARE` of the samples. DCL's
  decoupling can only favour the tail where the labels single it out.
- chance levels of L_moco and L_dcl: their values with every similarity equal (an embedding that separates
  nothing), to read the logged losses against.
- gradients on the shared trunk (the parameters both L_task and the contrastive terms reach): the norm of the
  contrastive gradient over the task gradient's, and their cosine.
- the queue and the positives at one step: the Top 5 % share of MoCo-DT's queue and of the Top-K hard negatives
  of tail and of other queries (does the queue hold the tail, are tail queries pushed from it?), and the number
  of DCL positives |P_i| of tail and other anchors (Eq. 8's w_r = (1 - alpha)(|P_i| + 1) / |P_i| follows from it:
  DCL can only treat the tail apart where tail anchors have fewer same-label partners).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import torch
from sklearn.metrics import normalized_mutual_info_score

SMALL_SHARE = 0.10
STATE_TAGS = ("rapid_acceleration", "rapid_deceleration", "sharp_lane_change", "sharp_turn")
LABEL_COLUMNS = ("label_max_share", "label_min_share", "label_entropy", "label_nmi_top1", "label_nmi_top5",
                 "label_nmi_state", "label_small_share", "label_small_top1", "label_small_top5")
QUEUE_COLUMNS = ("queue_top5", "hard_top5_tail", "hard_top5_head", "dcl_pos_tail", "dcl_pos_head")
DIAG_COLUMNS = ("moco_chance", "dcl_chance", "grad_ratio", "grad_cos", *QUEUE_COLUMNS)


def tail_tags(part_dir: Path, sample_id: np.ndarray) -> dict[str, np.ndarray] | None:
    """The part's tails.parquet tags aligned to `sample_id` [S]: top_1pct, top_5pct [S] bool, state [S] int
    (0 normal, 1.. the first of STATE_TAGS a sample has); None without a tails.parquet or if it does not
    cover every sample."""
    path = Path(part_dir) / "tails.parquet"
    if not path.is_file():
        return None
    t = pq.read_table(path, columns=["sample_id", "top_1pct", "top_5pct", *STATE_TAGS])
    ids = t.column("sample_id").to_numpy(zero_copy_only=False).astype(str)
    order = np.argsort(ids)
    pos = np.searchsorted(ids, np.asarray(sample_id).astype(str), sorter=order)
    pos = order[np.clip(pos, 0, len(ids) - 1)]
    if len(ids) == 0 or not np.array_equal(ids[pos], np.asarray(sample_id).astype(str)):
        return None
    col = {n: t.column(n).to_numpy(zero_copy_only=False).astype(bool)[pos] for n in t.column_names[1:]}
    tags = np.stack([col[n] for n in STATE_TAGS], 1)                             # [S, 4]
    state = np.where(tags.any(1), tags.argmax(1) + 1, 0)
    return {"top_1pct": col["top_1pct"], "top_5pct": col["top_5pct"], "state": state}


def label_diagnostics(labels: np.ndarray, tags: dict[str, np.ndarray] | None) -> dict[str, float]:
    """labels [S] (-1 = none) -> the LABEL_COLUMNS figures over the labelled samples (tail ones need `tags`)."""
    labels = np.asarray(labels)
    ok = labels >= 0
    if not ok.any():
        return {}
    lab = labels[ok]
    _, inverse, sizes = np.unique(lab, return_inverse=True, return_counts=True)
    share = sizes / sizes.sum()
    c = len(sizes)
    out = {"label_max_share": float(share.max()), "label_min_share": float(share.min()),
           "label_entropy": float(-(share * np.log(share)).sum() / math.log(c)) if c > 1 else 0.0}
    by_size = np.argsort(sizes, kind="stable")
    n_small = max(1, int(np.searchsorted(np.cumsum(share[by_size]), SMALL_SHARE, side="right")))
    small = np.isin(inverse, by_size[:n_small])                                  # [S'] in the smallest clusters
    out["label_small_share"] = float(small.mean())
    if tags is not None:
        for name, key in (("top1", "top_1pct"), ("top5", "top_5pct")):
            tag = tags[key][ok]
            out[f"label_nmi_{name}"] = float(normalized_mutual_info_score(tag, lab))
            out[f"label_small_{name}"] = float(small[tag].mean()) if tag.any() else math.nan
        out["label_nmi_state"] = float(normalized_mutual_info_score(tags["state"][ok], lab))
    return out


def tags_for_diagnostics(tags: dict[str, np.ndarray]) -> dict[str, np.ndarray] | None:
    """`amd cluster`'s tag columns ({column: [S] bool}) as label_diagnostics wants them; None without the Top tags."""
    if not {"top_1pct", "top_5pct"} <= set(tags):
        return None
    n = len(tags["top_1pct"])
    state_tags = np.stack([tags.get(t, np.zeros(n, bool)) for t in STATE_TAGS], 1)           # [S, 4]
    return {"top_1pct": tags["top_1pct"], "top_5pct": tags["top_5pct"],
            "state": np.where(state_tags.any(1), state_tags.argmax(1) + 1, 0)}


def tail_silhouette(features: np.ndarray, tail: np.ndarray, seed: int = 0, samples: int = 4000) -> float:
    """Silhouette (cosine) of the tail against the rest in feature space, on an even subsample: near 0 where the
    tail mixes with the rest, towards 1 where it forms a region of its own (the paper's Fig. 4 claim)."""
    from sklearn.metrics import silhouette_score

    tail = np.asarray(tail, bool)
    if tail.all() or not tail.any():
        return math.nan
    rng = np.random.default_rng(seed)
    pick = np.sort(rng.choice(len(tail), min(samples, len(tail)), replace=False))
    if tail[pick].all() or not tail[pick].any():
        return math.nan
    return float(silhouette_score(features[pick], tail[pick].astype(int), metric="cosine"))


def chance_losses(batch_size: int, queue_size: int, top_k: int) -> dict[str, float]:
    """L_moco and L_dcl when every similarity is equal: log(1 + negatives) and log(|contrast set| - 1)."""
    negatives = min(top_k, queue_size) if top_k > 0 else queue_size
    return {"moco_chance": math.log(1 + negatives), "dcl_chance": math.log(2 * batch_size + queue_size - 1)}


def gradient_alignment(task: torch.Tensor, contrastive: torch.Tensor,
                       params: list[torch.nn.Parameter]) -> tuple[float, float]:
    """(|g_contrastive| / |g_task|, cosine) over the parameters both losses reach; the graph is kept for the
    step's own backward. NaN where they share none."""
    g_t = torch.autograd.grad(task, params, retain_graph=True, allow_unused=True)
    g_c = torch.autograd.grad(contrastive, params, retain_graph=True, allow_unused=True)
    shared = [(a.flatten(), b.flatten()) for a, b in zip(g_t, g_c) if a is not None and b is not None]
    if not shared:
        return math.nan, math.nan
    t = torch.cat([a for a, _ in shared]).double()
    c = torch.cat([b for _, b in shared]).double()
    nt, nc = float(t.norm()), float(c.norm())
    if nt == 0.0 or nc == 0.0:
        return (math.nan if nt == 0.0 else 0.0), math.nan
    return nc / nt, float(t @ c) / (nt * nc)


@torch.no_grad()
def queue_diagnostics(q: torch.Tensor, queue: torch.Tensor, queue_index: torch.Tensor, exclude: torch.Tensor | None,
                      top_k: int, anchor_index: torch.Tensor, tail: torch.Tensor,
                      labels: torch.Tensor | None = None) -> dict[str, float]:
    """The QUEUE_COLUMNS figures of one step: q [B, D] the queries, queue [Q, D] with queue_index [Q] (training-set
    index, -1 = empty), exclude [B, Q] bool (no negatives), anchor_index [B], tail [S] bool (Top 5 %), labels [S]
    long pseudo-labels (-1 = none) or None. NaN where a group is empty."""
    filled = queue_index >= 0
    q_tail = torch.where(filled, tail[queue_index.clamp(min=0)], torch.zeros_like(filled))       # [Q]
    a_tail = tail[anchor_index]                                                                 # [B]
    out = {"queue_top5": _mean(q_tail[filled])}
    sim = (q @ queue.T).masked_fill(~filled[None], float("-inf"))                              # [B, Q]
    if exclude is not None:
        sim = sim.masked_fill(exclude, float("-inf"))
    value, hard = sim.topk(min(top_k if top_k > 0 else sim.shape[1], sim.shape[1]), dim=1)     # [B, K]
    picked = torch.isfinite(value)                                    # [B, K] a real negative (not empty, not excluded)
    hard_tail = q_tail[hard]                                                                    # [B, K]
    out["hard_top5_tail"] = _mean(hard_tail[picked & a_tail[:, None]])
    out["hard_top5_head"] = _mean(hard_tail[picked & ~a_tail[:, None]])
    if labels is not None:
        a_lab = labels[anchor_index]                                                            # [B]
        q_lab = torch.where(filled, labels[queue_index.clamp(min=0)], torch.full_like(queue_index, -1))  # [Q]
        in_batch = (a_lab[:, None] == a_lab[None]).sum(1) - 1         # [B] other anchors of the label
        in_queue = (a_lab[:, None] == q_lab[None]).sum(1)             # [B]
        positives = (2 * in_batch + in_queue).float()                 # |P_i|: their queries and keys, and the queue
        ok = a_lab >= 0
        out["dcl_pos_tail"] = _mean(positives[ok & a_tail])
        out["dcl_pos_head"] = _mean(positives[ok & ~a_tail])
    return out


def _mean(x: torch.Tensor) -> float:
    return float(x.double().mean()) if x.numel() else math.nan
