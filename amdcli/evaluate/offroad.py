"""Off-road rate (nuScenes): the share of predicted trajectories that are not entirely inside the drivable area,
as nuscenes-devkit's prediction metric `OffRoadRate` defines it (a mode counts once, whatever the number of its
points that leave the area; a point outside the map counts as off-road).

The devkit fits a cubic spline through each mode and checks 200 points of it; here each mode's polyline, from the
first predicted point to the last, is checked at 200 evenly spaced points (vectorised over every sample and mode),
which is the same for straight and gently curving paths and never misses a polyline's corner. The drivable area
is the AgentFormer raster's first layer (amdcli/preprocess/raster_lanes.py), found through the preprocessed data
set's manifest (its raw source); a data set without rasters gets no off-road figures.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

from amdcli.data.manifest import AGENTS, read_manifest

POINTS = 200


def densify(xy: np.ndarray, points: int = POINTS) -> np.ndarray:
    """xy [..., T, 2] polylines -> [..., points, 2] at evenly spaced positions of the step index 0..T-1."""
    t = xy.shape[-2]
    u = np.linspace(0.0, t - 1, points)                                       # [P]
    lo = np.minimum(np.floor(u).astype(np.int64), max(t - 2, 0))
    w = (u - lo)[:, None]                                                     # [P, 1]
    hi = np.minimum(lo + 1, t - 1)
    return xy[..., lo, :] * (1.0 - w) + xy[..., hi, :] * w


def offroad_modes(xy: np.ndarray, drivable: np.ndarray, x_min: float, y_min: float, scale: float) -> np.ndarray:
    """xy [S, K, T, 2] global modes, drivable [X, Y] bool (row = (x - x_min) * scale, column = (y - y_min) * scale)
    -> [S, K] bool: the mode leaves the drivable area (or the map) somewhere."""
    pts = densify(xy)                                                         # [S, K, P, 2]
    row = np.floor((pts[..., 0] - x_min) * scale).astype(np.int64)
    col = np.floor((pts[..., 1] - y_min) * scale).astype(np.int64)
    inside = (row >= 0) & (row < drivable.shape[0]) & (col >= 0) & (col < drivable.shape[1])
    on = np.zeros(row.shape, bool)
    on[inside] = drivable[row[inside], col[inside]]
    return ~on.all(-1)


def map_folder(data_root: Path) -> Path | None:
    """The raw rasters (map_0.1/) of a preprocessed nuScenes root in the AgentFormer layout, else None."""
    try:
        manifest = read_manifest(Path(data_root))
    except Exception:
        return None
    source = manifest.get("source") or {}
    folder = Path(str(source.get("path", ""))) / "map_0.1"
    return folder if manifest.get("dataset") == "nuscenes" and folder.is_dir() else None


def sample_scenes(part_dir: Path, sample_id: np.ndarray) -> np.ndarray:
    """[S] scene id of each sample of a part, from its agents.parquet."""
    t = pq.read_table(Path(part_dir) / AGENTS, columns=["sample_id", "scene_id", "is_target"])
    t = t.filter(t.column("is_target"))
    ids = np.asarray(t.column("sample_id").to_pylist(), object).astype(str)
    scenes = np.asarray(t.column("scene_id").to_pylist(), object).astype(str)
    order = np.argsort(ids)
    return scenes[order[np.searchsorted(ids, np.asarray(sample_id).astype(str), sorter=order)]]


def offroad_by_scene(xy: np.ndarray, scenes: np.ndarray, maps: Path,
                     cuts: dict[float, int]) -> dict[float, np.ndarray] | None:
    """{horizon: [S, K] bool off-road modes of the paths cut at that many steps} for samples from many scenes,
    each scene's raster read once (a loop over scenes, not samples); None where a scene's raster is missing."""
    from amdcli.preprocess.raster_lanes import read_raster_map

    out = {h: np.zeros(xy.shape[:2], bool) for h in cuts}
    for scene in np.unique(scenes):
        png, meta = maps / f"{scene}.png", maps / f"meta_{scene}.txt"
        if not (png.is_file() and meta.is_file()):
            return None
        raster = read_raster_map(png, meta)
        rows = np.flatnonzero(scenes == scene)
        for h, n in cuts.items():
            out[h][rows] = offroad_modes(xy[rows, :, :n], raster.layers[0], raster.x_min, raster.y_min,
                                         raster.scale)
    return out
