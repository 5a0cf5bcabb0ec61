"""AgentFormer raster map -> lane polylines, so that one lane encoder serves both nuScenes layouts.

The raster (`map_0.1/scene-*.png` + `meta_scene-*.txt`, 3 px/m) has three binary layers; on disk the PNG is
BGR (written by cv2), so read as RGB with Pillow the channels are reversed:
[drivable area, road_divider, lane_divider]. Array layout [x, y]: row = (x - x_min) * scale,
column = (y - y_min) * scale.

Per layer, once per scene (all numpy/scipy, no loop over pixels):
1. lines one pixel wide: dividers are thinned (Zhang-Suen, vectorised over the foreground pixels); the
   drivable area gives its boundary (pixels with a 4-neighbour outside it; the image border is not a boundary);
2. the 8-connected pixel graph -> minimum spanning forest (drops the small cycles of pixel staircases) ->
   one depth-first traversal from a virtual root linked to one end of every tree; the traversal order, cut
   wherever a node's parent is not the previous node, gives ordered chains (a branch starts at its junction);
3. each chain is resampled at `lane_spacing_m` along its length and cut into segments of P nodes sharing their
   end nodes; chains shorter than `lane_min_length_m` are dropped as raster noise.
Adjacency: consecutive segments of a chain, and segments with nodes within `lane_touch_m`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import sparse
from scipy.sparse import csgraph

from amdcli.errors import AmdInputError
from amdcli.preprocess.lane_segments import LanePool, polylines_to_pool, segment_pairs
from amdcli.preprocess.nuscenes_config import NuScenesConfig

LAYERS = ("drivable_boundary", "road_divider", "lane_divider")  # channel order as read by cv2 (BGR)
# 8-neighbourhood offsets P2..P9 of Zhang-Suen: N, NE, E, SE, S, SW, W, NW as (drow, dcol)
_RING = np.array([(-1, 0), (-1, 1), (0, 1), (1, 1), (1, 0), (1, -1), (0, -1), (-1, -1)])


@dataclass
class RasterMap:
    layers: np.ndarray   # [3, X, Y] bool: drivable area, road divider, lane divider
    x_min: float
    y_min: float
    scale: float         # pixels per metre


def read_raster_map(png: Path, meta: Path) -> RasterMap:
    """Read one scene's raster and its meta file (x_min, y_min, scale), refusing broken files."""
    from PIL import Image, UnidentifiedImageError

    for path in (png, meta):
        if not Path(path).is_file():
            raise AmdInputError(path, "map file not found (pass --set lanes=false to preprocess without lanes)")
    try:
        values = np.array([float(v) for v in Path(meta).read_text().split()], np.float64)
    except ValueError:
        raise AmdInputError(meta, "expected three numbers: x_min, y_min, scale") from None
    if values.shape != (3,) or not np.isfinite(values).all() or values[2] <= 0:
        raise AmdInputError(meta, "expected three finite numbers: x_min, y_min, scale (> 0)")
    try:
        with Image.open(png) as im:
            if im.mode not in ("RGB", "RGBA"):
                raise AmdInputError(png, f"is a {im.mode} image; expected an RGB raster of three layers")
            bands = (im if im.mode == "RGB" else im.convert("RGB")).split()     # R, G, B
            layers = np.stack([np.asarray(b) > 127 for b in bands[::-1]])      # cv2 order: B, G, R
    except (UnidentifiedImageError, OSError) as exc:
        raise AmdInputError(png, f"not a readable PNG image ({type(exc).__name__})") from None
    return RasterMap(layers, values[0], values[1], values[2])


def thin(mask: np.ndarray) -> np.ndarray:
    """Zhang-Suen thinning of a bool image to 8-connected lines one pixel wide."""
    m = np.pad(mask, 1).astype(np.uint8)
    w = m.shape[1]
    flat = m.reshape(-1)
    offs = _RING[:, 0] * w + _RING[:, 1]
    idx = np.flatnonzero(flat)                                               # foreground, shrinks as we go
    while True:
        removed = 0
        for step in (0, 1):
            idx = idx[flat[idx] == 1]
            nb = flat[idx[:, None] + offs]                                   # [n, 8] P2..P9
            b = nb.sum(1)
            a = ((nb == 0) & (np.roll(nb, -1, axis=1) == 1)).sum(1)
            p2, p4, p6, p8 = nb[:, 0], nb[:, 2], nb[:, 4], nb[:, 6]
            if step == 0:
                c = (p2 * p4 * p6 == 0) & (p4 * p6 * p8 == 0)
            else:
                c = (p2 * p4 * p8 == 0) & (p2 * p6 * p8 == 0)
            gone = idx[(b >= 2) & (b <= 6) & (a == 1) & c]
            flat[gone] = 0
            removed += len(gone)
        if not removed:
            return m[1:-1, 1:-1].astype(bool)


def boundary(mask: np.ndarray) -> np.ndarray:
    """Pixels of `mask` with a 4-neighbour outside it (the image border counts as inside)."""
    m = np.pad(mask, 1, mode="edge")
    inner = m[:-2, 1:-1] & m[2:, 1:-1] & m[1:-1, :-2] & m[1:-1, 2:]
    return mask & ~inner


def pixel_chains(line: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Ordered chains of a one-pixel-wide bool image -> (rc [M, 2] int pixel coords, chain id [M])."""
    rc = np.argwhere(line)
    n = len(rc)
    if n == 0:
        return np.zeros((0, 2), np.int64), np.zeros(0, np.int64)
    lo = rc.min(0) - 1                                                       # work in the bounding box
    local = rc - lo
    index = np.full(tuple(local.max(0) + 2), -1, np.int64)
    index[local[:, 0], local[:, 1]] = np.arange(n)
    src, dst, wt = [], [], []
    for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):                       # each undirected edge once
        j = index[local[:, 0] + dr, local[:, 1] + dc]
        ok = j >= 0
        src.append(np.flatnonzero(ok)), dst.append(j[ok]), wt.append(np.full(ok.sum(), np.hypot(dr, dc)))
    graph = sparse.coo_matrix((np.concatenate(wt), (np.concatenate(src), np.concatenate(dst))), (n, n)).tocsr()
    tree = csgraph.minimum_spanning_tree(graph)
    tree = (tree + tree.T).tocsr()
    degree = np.diff(tree.indptr)
    _, comp = csgraph.connected_components(tree, directed=False)
    # one start per tree: a leaf (degree 1) where it has one, else its only node
    pref = np.lexsort((np.arange(n), degree != 1, comp))
    start = pref[np.r_[True, comp[pref][1:] != comp[pref][:-1]]]
    root = sparse.coo_matrix((np.ones(len(start)), (np.full(len(start), n), start)), (n + 1, n + 1))
    full = sparse.bmat([[tree, None], [None, sparse.csr_matrix((1, 1))]]).tocsr() + root.tocsr()
    order, pred = csgraph.depth_first_order(full, n, directed=False, return_predecessors=True)
    order = order[1:]
    parent = pred[order]
    new = np.r_[True, parent[1:] != order[:-1]]                              # chain starts
    joins = new & (parent != n)                                              # branch: prepend its junction
    seq = np.concatenate([order, parent[joins]])
    key = np.concatenate([2 * np.arange(len(order)) + 1, 2 * np.flatnonzero(joins)])
    chain_of = np.cumsum(new) - 1
    chain = np.concatenate([chain_of, chain_of[joins]])
    ordr = np.argsort(key, kind="stable")
    return rc[seq[ordr]], chain[ordr]


def raster_lane_pool(raster: RasterMap, cfg: NuScenesConfig) -> LanePool:
    """All lane segments of one scene's raster (see the module docstring)."""
    xy, chain, types, base = [], [], [], 0
    for name, layer in zip(LAYERS, raster.layers):
        line = thin(boundary(layer)) if name == "drivable_boundary" else thin(layer)
        rc, ch = pixel_chains(line)
        xy.append(np.stack([raster.x_min, raster.y_min]) + (rc + 0.5) / raster.scale)   # [M, 2] metres
        n_chains = int(ch.max()) + 1 if len(ch) else 0
        chain.append(ch + base), types.append(np.full(n_chains, name, object))
        base += n_chains
    pool = polylines_to_pool(np.concatenate(xy), np.concatenate(chain), np.concatenate(types),
                             cfg.lane_spacing_m, cfg.nodes_per_lane, cfg.lane_min_length_m)
    touch = segment_pairs(pool.node_xy, pool.node_mask, cfg.lane_touch_m)
    pool.pairs = np.concatenate([pool.pairs, touch]).astype(np.int64)
    return pool
