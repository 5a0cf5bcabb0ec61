"""Lane polylines -> segments of P nodes, and the lanes of each sample: shared by both nuScenes layouts.

A reader gives ordered polylines (points + a chain id per point); `polylines_to_pool` resamples them at a
fixed spacing and cuts them into segments of P nodes that share their end nodes (chained adjacency). Per
sample, `select_lanes` keeps the `max_lanes` segments most relevant to the target, most relevant first, with
the adjacency among the kept segments: relevance is the distance to the stretch of road the target reaches
at its current speed over the prediction horizon, ahead along its heading (`lane_relevance`), with road
boundaries ranked after the lanes and dividers a vehicle drives along.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from amdcli.data.schema import AgentRows, LaneRows


@dataclass
class LanePool:
    """G lane segments of P nodes of one scene (or map area), with undirected adjacency pairs."""

    node_xy: np.ndarray       # [G, P, 2] float64 global
    node_mask: np.ndarray     # [G, P] bool
    lane_type: np.ndarray     # [G] str, one of LANE_TYPES
    pairs: np.ndarray         # [E, 2] int64 undirected adjacency (i != j)
    chain: np.ndarray         # [G] int64, the polyline each segment was cut from

    def subset(self, keep: np.ndarray) -> "LanePool":
        """The segments where keep [G] is True, adjacency renumbered."""
        new = np.cumsum(keep) - 1
        ok = keep[self.pairs[:, 0]] & keep[self.pairs[:, 1]]
        return LanePool(self.node_xy[keep], self.node_mask[keep], self.lane_type[keep], new[self.pairs[ok]],
                        self.chain[keep])


def resample_chains(xy: np.ndarray, chain: np.ndarray, spacing: float, min_length: float
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points at equal steps along each chain, both ends included: round(length / spacing) steps (at least one),
    so the step is `spacing` up to rounding (within [2/3, 2] x spacing on chains shorter than 2.5 spacings, closer
    to it the longer the chain). Chains shorter than min_length are dropped.

    xy [M, 2] ordered points, chain [M] (contiguous runs) -> (nodes [K, 2], node chain [K] numbered 0..,
    kept [C'] the rank among the input chains of each kept chain)."""
    if len(xy) == 0:
        return np.zeros((0, 2)), np.zeros(0, np.int64), np.zeros(0, np.int64)
    rank = np.cumsum(np.r_[0, chain[1:] != chain[:-1]])                      # [M] 0, 1, ... per chain
    first = np.flatnonzero(np.r_[True, rank[1:] != rank[:-1]])               # [C]
    last = np.r_[first[1:] - 1, len(xy) - 1]
    step = np.where(rank[1:] == rank[:-1], np.linalg.norm(np.diff(xy, axis=0), axis=1), 0.0)
    cum = np.r_[0.0, np.cumsum(step)]
    arc = cum - cum[first][rank]                                             # [M] arc length within chain
    length = arc[last]                                                       # [C]
    steps = np.maximum(np.round(length / spacing), 1).astype(np.int64)      # [C]
    count = np.where((length >= min_length) & (length > 0), steps + 1, 0)
    ch = np.repeat(np.arange(len(first)), count)                             # [K] chain of each node
    k = np.arange(len(ch)) - np.repeat(np.cumsum(count) - count, count)
    s = k * (length / steps)[ch]                                             # [K] arc position
    big = length.max() + 1.0                                                 # chains side by side on one axis
    j = np.searchsorted(rank * big + arc, ch * big + s, side="right") - 1
    j = np.clip(j, first[ch], np.maximum(last[ch] - 1, first[ch]))           # segment [j, j+1] holds s
    nxt = np.minimum(j + 1, last[ch])
    span = arc[nxt] - arc[j]
    t = np.clip(np.divide(s - arc[j], span, out=np.zeros_like(s), where=span > 0), 0.0, 1.0)[:, None]
    kept, renum = np.unique(ch, return_inverse=True)
    return xy[j] * (1 - t) + xy[nxt] * t, renum, kept


def cut_segments(nodes: np.ndarray, chain: np.ndarray, p: int
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Cut chains of nodes (ids 0..C-1, contiguous) into segments of P nodes sharing their end nodes.

    -> (node_xy [G, P, 2], node_mask [G, P], segment chain [G], chained pairs [E, 2])."""
    if len(nodes) == 0:
        return np.zeros((0, p, 2)), np.zeros((0, p), bool), np.zeros(0, np.int64), np.zeros((0, 2), np.int64)
    first = np.flatnonzero(np.r_[True, chain[1:] != chain[:-1]])
    n = np.diff(np.r_[first, len(chain)])                                    # nodes per chain
    n_seg = np.maximum(1, -(-(n - 1) // (p - 1)))                            # ceil((n-1)/(P-1))
    seg_chain = np.repeat(np.arange(len(first)), n_seg)                      # [G]
    k = np.arange(len(seg_chain)) - np.repeat(np.cumsum(n_seg) - n_seg, n_seg)
    local = k[:, None] * (p - 1) + np.arange(p)                              # [G, P] index within chain
    mask = local < n[seg_chain, None]
    idx = first[seg_chain, None] + np.minimum(local, n[seg_chain, None] - 1)
    follow = np.flatnonzero(seg_chain[1:] == seg_chain[:-1])
    return nodes[idx], mask, seg_chain, np.stack([follow, follow + 1], 1)


def polylines_to_pool(xy: np.ndarray, chain: np.ndarray, lane_type: np.ndarray, spacing: float, p: int,
                      min_length: float = 0.0) -> LanePool:
    """Ordered points xy [M, 2] of chains [M] (contiguous), one type per chain [C] -> segments, chained pairs."""
    nodes, node_chain, kept = resample_chains(xy, chain, spacing, min_length)
    seg_xy, seg_mask, seg_chain, chained = cut_segments(nodes, node_chain, p)
    return LanePool(seg_xy, seg_mask, np.asarray(lane_type, object)[kept][seg_chain], chained, kept[seg_chain])


def side_pairs(node_xy: np.ndarray, node_mask: np.ndarray, chain: np.ndarray, lateral_m: float,
               max_angle_deg: float = 30.0) -> np.ndarray:
    """Neighbour pairs: segments of different polylines whose middle nodes are within `lateral_m` and whose
    directions differ by less than `max_angle_deg` (either way: lanes side by side). -> [E, 2] int64."""
    from scipy.spatial import cKDTree

    if len(node_xy) < 2:
        return np.zeros((0, 2), np.int64)
    n = node_mask.sum(1)                                                     # [G] valid nodes (a prefix)
    g = np.arange(len(n))
    mid = node_xy[g, (n - 1) // 2]                                           # [G, 2]
    d = node_xy[g, n - 1] - node_xy[g, 0]
    d = d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-9)       # [G, 2] unit direction
    pairs = cKDTree(mid).query_pairs(lateral_m, output_type="ndarray")
    ok = (chain[pairs[:, 0]] != chain[pairs[:, 1]]) & \
        (np.abs((d[pairs[:, 0]] * d[pairs[:, 1]]).sum(1)) >= np.cos(np.radians(max_angle_deg)))
    return pairs[ok].astype(np.int64)


def segment_pairs(node_xy: np.ndarray, node_mask: np.ndarray, touch_m: float) -> np.ndarray:
    """Pairs (i, j) of segments with a node of i within `touch_m` of a node of j. -> [E, 2] int64."""
    from scipy.spatial import cKDTree

    seg = np.nonzero(node_mask)[0]
    if len(seg) == 0:
        return np.zeros((0, 2), np.int64)
    pts = cKDTree(node_xy[node_mask]).query_pairs(touch_m, output_type="ndarray")  # [M, 2] node pairs
    pairs = seg[pts]
    pairs = pairs[pairs[:, 0] != pairs[:, 1]]
    return np.unique(np.sort(pairs, axis=1), axis=0) if len(pairs) else np.zeros((0, 2), np.int64)


# Lane types that bound the road rather than lead along it: ranked after lanes a vehicle can follow.
BOUNDARY_TYPES = ("drivable_boundary",)


def lane_relevance(pool: LanePool, origin: np.ndarray, heading: np.ndarray, reach_m: np.ndarray,
                   boundary_penalty_m: float) -> np.ndarray:
    """[S, G] relevance distance of every segment to every target (smaller = more relevant), metres.

    The distance of a segment's closest node to the target's *reach corridor*: the stretch of its heading
    line from the target (0) to `reach_m` ahead, so a lane 20 m ahead scores as close as one beside the
    target and a lane 20 m behind scores 20 m. Boundaries (BOUNDARY_TYPES) get `boundary_penalty_m` on top:
    centrelines and dividers come first. origin [S, 2], heading [S] rad, reach_m [S].
    """
    c, s = np.cos(heading)[:, None, None], np.sin(heading)[:, None, None]      # [S, 1, 1]
    dx = pool.node_xy[None, ..., 0] - origin[:, 0, None, None]                # [S, G, P]
    dy = pool.node_xy[None, ..., 1] - origin[:, 1, None, None]
    along, side = c * dx + s * dy, -s * dx + c * dy                           # [S, G, P] target frame
    out = np.maximum(np.maximum(-along, along - reach_m[:, None, None]), 0.0)  # [S, G, P] beyond the corridor
    d = np.where(pool.node_mask[None], np.hypot(out, side), np.inf).min(-1)   # [S, G]
    return d + np.where(np.isin(pool.lane_type, BOUNDARY_TYPES), boundary_penalty_m, 0.0)[None]


def select_lanes(pool: LanePool, sample_id: np.ndarray, target_xy: np.ndarray, radius_m: float,
                 max_lanes: int, heading: np.ndarray | None = None, reach_m: np.ndarray | None = None,
                 boundary_penalty_m: float = 0.0) -> LaneRows:
    """Per sample, the `max_lanes` most relevant segments within `radius_m`, most relevant first.

    With `heading` [S] and `reach_m` [S], relevance is `lane_relevance` (ahead along the heading, within
    reach, lanes before boundaries); without them, the plain distance of the closest node to target_xy [S, 2].
    """
    g, p = pool.node_mask.shape
    if g == 0:
        return empty_lanes(p)
    if heading is None:
        heading, reach_m, boundary_penalty_m = np.zeros(len(target_xy)), np.zeros(len(target_xy)), 0.0
    dist = lane_relevance(pool, target_xy, heading, reach_m, boundary_penalty_m)  # [S, G]
    key = np.where(dist <= radius_m + boundary_penalty_m, dist, np.inf)
    sel = np.argsort(key, axis=1, kind="stable")[:, :max_lanes]            # [S, L]
    valid = np.isfinite(np.take_along_axis(key, sel, 1))                        # [S, L], a prefix per row
    adj = np.zeros((g, g), bool)
    adj[pool.pairs[:, 0], pool.pairs[:, 1]] = True
    adj |= adj.T
    sub = adj[sel[:, :, None], sel[:, None, :]] & valid[:, :, None] & valid[:, None, :]  # [S, L, L]
    rs, rk = np.nonzero(valid)                                                   # [Q]
    _, _, nj = np.nonzero(sub)
    counts = sub.sum(-1)[rs, rk]
    rows = sel[rs, rk]
    return LaneRows(sample_id=np.asarray(sample_id, object)[rs], lane_index=rk.astype(np.int32),
                    lane_type=pool.lane_type[rows].astype(object), node_xy=pool.node_xy[rows],
                    node_mask=pool.node_mask[rows], adj_offsets=np.r_[0, np.cumsum(counts)].astype(np.int64),
                    adj_values=nj.astype(np.int32))


def empty_lanes(p: int) -> LaneRows:
    return LaneRows(sample_id=np.zeros(0, object), lane_index=np.zeros(0, np.int32), lane_type=np.zeros(0, object),
                    node_xy=np.zeros((0, p, 2)), node_mask=np.zeros((0, p), bool),
                    adj_offsets=np.zeros(1, np.int64), adj_values=np.zeros(0, np.int32))


def target_reach(rows: AgentRows, dt_s: float, horizon_s: float, min_reach_m: float) -> np.ndarray:
    """[R] how far each row's agent gets at its current speed in `horizon_s` (at least `min_reach_m`).

    The speed is the last history step's displacement over `dt_s` where both of the last two steps are
    observed (0 otherwise, so a standing or just-appeared agent gets min_reach_m)."""
    h, m = rows.hist_xy, rows.hist_mask                                        # [R, T_h, 2], [R, T_h]
    if h.shape[1] < 2:
        return np.full(len(h), min_reach_m)
    step = np.where(m[:, -1] & m[:, -2], np.hypot(*(h[:, -1] - h[:, -2]).T), 0.0)  # [R] metres
    return np.maximum(step / dt_s * horizon_s, min_reach_m)


def scene_lanes(pool: LanePool, rows: AgentRows, cfg) -> LaneRows:
    """`select_lanes` by relevance for the target rows of `rows` (a scene's samples); cfg: NuScenesConfig."""
    t = rows.is_target
    return select_lanes(pool, rows.sample_id[t], rows.origin[t], cfg.lane_radius_m, cfg.max_lanes,
                        rows.rotation[t], lane_reach(rows, cfg)[t], cfg.lane_boundary_penalty_m)


def lane_reach(rows: AgentRows, cfg) -> np.ndarray:
    """[R] the reach corridor length of every row under a NuScenesConfig (its future horizon)."""
    from amdcli.preprocess.nuscenes_config import DT_S

    return target_reach(rows, DT_S, cfg.future_steps * DT_S, cfg.lane_min_reach_m)


def concat_lanes(parts: list[LaneRows], release: bool = False) -> LaneRows:
    """Concatenate lane rows; adjacency offsets are shifted so each row keeps its own list.
    `release` drops each input field once copied (a part is then held about once, not twice)."""
    shift = np.cumsum([0] + [len(r.adj_values) for r in parts[:-1]])
    out = {"adj_offsets": np.concatenate([np.zeros(1, np.int64)] + [r.adj_offsets[1:] + k
                                                                   for r, k in zip(parts, shift)])}
    for n in LaneRows.__dataclass_fields__:
        if n != "adj_offsets":
            out[n] = np.concatenate([getattr(r, n) for r in parts])
            if release:
                for r in parts:
                    setattr(r, n, None)
    return LaneRows(**out)
