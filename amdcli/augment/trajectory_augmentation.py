"""Trajectory augmentation (TA), paper Sec. "Trajectory Augmentation", after TrajCL `utils/traj.py`.

Batch-time, on torch tensors: every function takes the target's history xy [B, T_h, 2] (target frame,
metres) with its mask [B, T_h] and returns new tensors, vectorised over the batch; randomness only
from the `torch.Generator` passed in (on the batch's device), so a run is reproducible and resumable.
Dropped points are re-masked (their positions set to 0, as SampleSet stores invalid steps).

- Simplify: Ramer-Douglas-Peucker with tolerance epsilon (m): keeps the points that carry the shape.
- Shift: Gaussian offset of std sigma (m) on every valid point (sensor noise, perturbations).
- Mask: drops floor(ratio * n) of the n valid points at random, never the last observed one.
- Subset: keeps a contiguous run of ceil(ratio * n) of the valid points, at a random start.
Each keeps at least two valid points where the input had two. Per sample a random non-empty subset of
the four is applied, in the order simplify, mask, subset, shift. Defaults (AugmentConfig) rescale
TrajCL's city-trace values (epsilon 100 m, sigma 50 m, 30 % mask, 70 % subset) to 8-20 point tracks
of pedestrians (~0.5 m per step) and vehicles: epsilon 0.1 m, sigma 0.1 m, 30 %, 70 %.

`random_rotation` is the ETH/UCY practice of rotating each training scene by a random angle; it is a
different interface (a whole AgentBatch, lanes included) and independent of TA. `random_mirror` reflects
each training scene about the target's heading axis (y -> -y) with probability 1/2: a left turn becomes a
right turn, right-hand traffic left-hand (nuScenes has both, Boston and Singapore), and the data doubles.
"""

from __future__ import annotations

import dataclasses
import math

import torch

from amdcli.data.samples import AgentBatch
from amdcli.model.config import AugmentConfig

AUGMENTATIONS = ("simplify", "shift", "mask", "subset")


def _masked(xy: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    return torch.where(mask[..., None], xy, torch.zeros_like(xy))


def _point_segment_distance(p: torch.Tensor, a: torch.Tensor, c: torch.Tensor) -> torch.Tensor:
    """Distance of points p to segments a-c, all [..., 2] -> [...]."""
    ac = c - a
    t = ((p - a) * ac).sum(-1) / (ac * ac).sum(-1).clamp(min=1e-12)
    proj = a + t.clamp(0.0, 1.0)[..., None] * ac
    return torch.linalg.vector_norm(p - proj, dim=-1)


def _last_valid(mask: torch.Tensor) -> torch.Tensor:
    """mask [B, T] bool -> [B] index of each row's last valid step (T - 1 for a row without one)."""
    return mask.shape[1] - 1 - torch.flip(mask, dims=[1]).to(torch.int64).argmax(1)


def simplify(xy: torch.Tensor, mask: torch.Tensor, epsilon_m: float) -> torch.Tensor:
    """Ramer-Douglas-Peucker over the valid points: -> the mask of the points kept [B, T].

    All segments are split in parallel: each round, every segment between two kept points keeps its
    farthest point (first one on ties) if that lies more than epsilon from the segment. At most T rounds.
    """
    bsz, t = mask.shape
    idx = torch.arange(t, device=mask.device).expand(bsz, t)                  # [B, T]
    has = mask.any(1)
    first = mask.to(torch.int64).argmax(1)
    last = _last_valid(mask)                                                  # [B]
    keep = torch.zeros_like(mask)
    rows = torch.arange(bsz, device=mask.device)
    keep[rows[has], first[has]] = True
    keep[rows[has], last[has]] = True
    for _ in range(t):
        prev = torch.cummax(torch.where(keep, idx, -1), dim=1).values          # [B, T] kept at/before t
        nxt = torch.flip(torch.cummin(torch.flip(torch.where(keep, idx, t), dims=[1]), dim=1).values, dims=[1])
        seg = prev.clamp(min=0)                                               # [B, T] segment id
        a = xy.gather(1, seg[..., None].expand(-1, -1, 2))                    # [B, T, 2]
        c = xy.gather(1, nxt.clamp(max=t - 1)[..., None].expand(-1, -1, 2))
        cand = mask & ~keep & (prev >= 0) & (nxt < t)
        dist = torch.where(cand, _point_segment_distance(xy, a, c), torch.full_like(xy[..., 0], -1.0))
        seg_max = torch.full_like(dist, -1.0).scatter_reduce(1, seg, dist, "amax")  # [B, T] per segment
        is_max = cand & (dist == seg_max.gather(1, seg)) & (dist > epsilon_m)
        first_max = torch.full_like(idx, t).scatter_reduce(1, seg, torch.where(is_max, idx, t), "amin")
        new = is_max & (idx == first_max.gather(1, seg))
        if not bool(new.any()):
            break
        keep = keep | new
    return keep & mask


def shift(xy: torch.Tensor, mask: torch.Tensor, sigma_m: float, generator: torch.Generator) -> torch.Tensor:
    """Add N(0, sigma^2) to each coordinate of every valid point: -> xy [B, T, 2]."""
    noise = torch.randn(xy.shape, generator=generator, device=xy.device, dtype=xy.dtype) * sigma_m
    return _masked(xy + noise, mask)


def mask_points(mask: torch.Tensor, ratio: float, generator: torch.Generator) -> torch.Tensor:
    """Drop floor(ratio * n) of the n valid points (never the last valid one; at least 2 stay): -> mask [B, T]."""
    bsz = mask.shape[0]
    n = mask.sum(1)                                                           # [B]
    n_drop = torch.clamp(torch.minimum(torch.floor(n * ratio).to(torch.long), n - 2), min=0)  # [B]
    last = _last_valid(mask)                                                  # [B]
    droppable = mask.clone()
    droppable[torch.arange(bsz, device=mask.device), last] = False
    keys = torch.rand(mask.shape, generator=generator, device=mask.device)
    keys = torch.where(droppable, keys, torch.full_like(keys, 2.0))           # never drawn first
    rank = keys.argsort(1).argsort(1)                                         # [B, T] 0 = drawn first
    return mask & ~(rank < n_drop[:, None])


def subset(mask: torch.Tensor, ratio: float, generator: torch.Generator) -> torch.Tensor:
    """Keep a contiguous run of w = min(n, max(2, ceil(ratio * n))) of the n valid points: -> mask [B, T]."""
    n = mask.sum(1)                                                           # [B]
    w = torch.minimum(torch.clamp(torch.ceil(n * ratio).to(torch.long), min=2), n)
    span = (n - w + 1).clamp(min=1)
    start = (torch.rand(n.shape, generator=generator, device=mask.device) * span).to(torch.long)
    start = torch.minimum(start, span - 1)                                    # [B]
    rank = torch.cumsum(mask.to(torch.long), 1) - 1                           # [B, T] order among valid
    return mask & (rank >= start[:, None]) & (rank < (start + w)[:, None])


def choose_augmentations(batch_size: int, p_apply: float, generator: torch.Generator,
                         device: torch.device | str = "cpu") -> torch.Tensor:
    """[B, 4] bool: which of AUGMENTATIONS each sample gets; every row has at least one."""
    pick = torch.rand((batch_size, 4), generator=generator, device=device) < p_apply
    fallback = torch.randint(0, 4, (batch_size,), generator=generator, device=device)
    one = torch.nn.functional.one_hot(fallback, 4).to(torch.bool)
    return torch.where(pick.any(1, keepdim=True), pick, one)


def augment_trajectories(xy: torch.Tensor, mask: torch.Tensor, cfg: AugmentConfig,
                         generator: torch.Generator) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """The TA view of a batch of histories: -> (xy [B, T, 2], mask [B, T], applied [B, 4] bool)."""
    applied = choose_augmentations(xy.shape[0], cfg.p_apply, generator, xy.device)  # [B, 4]
    m = torch.where(applied[:, 0:1], simplify(xy, mask, cfg.simplify_epsilon_m), mask)
    m = torch.where(applied[:, 2:3], mask_points(m, cfg.mask_ratio, generator), m)
    m = torch.where(applied[:, 3:4], subset(m, cfg.subset_ratio, generator), m)
    out = torch.where(applied[:, 1:2, None], shift(xy, m, cfg.shift_sigma_m, generator), _masked(xy, m))
    return out, m, applied


def _rotate(xy: torch.Tensor, c: torch.Tensor, s: torch.Tensor) -> torch.Tensor:
    """Rotate xy [B, ..., 2] by per-sample angles given as cos/sin [B]."""
    shape = (-1,) + (1,) * (xy.dim() - 2)
    c, s = c.view(shape).to(xy.dtype), s.view(shape).to(xy.dtype)
    return torch.stack([c * xy[..., 0] - s * xy[..., 1], s * xy[..., 0] + c * xy[..., 1]], dim=-1)


def random_rotation(batch: AgentBatch, generator: torch.Generator, max_deg: float = 180.0) -> AgentBatch:
    """Rotate every position of each sample (target, neighbours, lanes) by one random angle about the
    frame origin. `rotation` is updated (rotation - angle) so that `to_global_torch` still maps the
    rotated local coordinates to the right global ones."""
    b = len(batch)
    angle = (torch.rand(b, generator=generator, device=batch.target_hist.device, dtype=torch.float64) * 2 - 1)
    angle = angle * math.radians(max_deg)                                     # [B]
    c, s = torch.cos(angle), torch.sin(angle)
    return dataclasses.replace(
        batch,
        target_hist=_rotate(batch.target_hist, c, s), target_fut=_rotate(batch.target_fut, c, s),
        nbr_hist=_rotate(batch.nbr_hist, c, s), lane_nodes=_rotate(batch.lane_nodes, c, s),
        rotation=batch.rotation - angle.to(batch.rotation.dtype))


def random_scale(batch: AgentBatch, generator: torch.Generator, low: float, high: float) -> AgentBatch:
    """Scale every position of each sample (target, neighbours, lanes) about the frame origin by one factor,
    log-uniform in [low, high]: the same scene walked faster or slower (or another annotation rate or map
    scale), which a model trained on one set of scenes meets in the next. Training batches only; the
    factor is not undone (the scaled future is the target), so `origin` and `rotation` stay."""
    u = torch.rand(len(batch), generator=generator, device=batch.target_hist.device)             # [B]
    factor = torch.exp(math.log(low) + u * (math.log(high) - math.log(low)))                     # [B]

    def scale(xy: torch.Tensor) -> torch.Tensor:                                                 # [B, ..., 2]
        return xy * factor.view((-1,) + (1,) * (xy.dim() - 1)).to(xy.dtype)

    return dataclasses.replace(batch, target_hist=scale(batch.target_hist), target_fut=scale(batch.target_fut),
                               nbr_hist=scale(batch.nbr_hist), lane_nodes=scale(batch.lane_nodes))


def mirror(batch: AgentBatch, flip: torch.Tensor) -> AgentBatch:
    """Reflect every position of the samples where `flip` [B] is True (target, neighbours, lanes) about the
    target frame's x axis, y -> -y. A reflection is no rotation, so `origin` and `rotation` no longer map
    a mirrored sample to global coordinates: map predictions back with `reflect_y` first."""
    def reflect(xy: torch.Tensor) -> torch.Tensor:                                           # [B, ..., 2]
        return torch.where(flip.view((-1,) + (1,) * (xy.dim() - 1)), reflect_y(xy), xy)

    return dataclasses.replace(batch, target_hist=reflect(batch.target_hist), target_fut=reflect(batch.target_fut),
                               nbr_hist=reflect(batch.nbr_hist), lane_nodes=reflect(batch.lane_nodes))


def reflect_y(xy: torch.Tensor) -> torch.Tensor:
    """[..., 2] -> the same points with y negated (a mirrored sample's positions back in its own frame)."""
    return torch.stack([xy[..., 0], -xy[..., 1]], dim=-1)


def random_mirror(batch: AgentBatch, generator: torch.Generator, p: float = 0.5) -> AgentBatch:
    """`mirror` each sample with probability `p`: training batches only."""
    return mirror(batch, torch.rand(len(batch), generator=generator, device=batch.target_hist.device) < p)  # [B]
