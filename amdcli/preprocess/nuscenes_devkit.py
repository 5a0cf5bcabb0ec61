"""The official nuScenes layout (v1.0-*/*.json, maps/expansion/*.json, maps/prediction/prediction_scenes.json),
read through nuscenes-devkit (the optional extra `amdcli[nuscenes]`, imported only here and only when used).

Targets: the prediction-challenge tokens `{instance}_{sample}` of each split (`get_prediction_challenge_split`);
the token is the sample_id. Parts: v1.0-mini -> mini_train, mini_val; v1.0-trainval -> train, train_val, val
(a split with no token in the data is left out). Agents: vehicles, pedestrians, cyclists (category prefix, see
CATEGORIES) and the ego (LIDAR_TOP ego pose, agent_id "ego"). Lanes: every lane and lane connector of the map
expansion, discretised along its arcline path, resampled at `lane_spacing_m` and cut into segments of P nodes;
adjacency = consecutive segments of a lane, lane-graph successors (last segment -> first segment of each
outgoing lane), touching segments, and side-by-side neighbours (middle nodes within `lane_side_m`, parallel).
"""

from __future__ import annotations

import contextlib
import io
import json
from pathlib import Path

import numpy as np

from amdcli.errors import AmdInputError
from amdcli.preprocess.lane_segments import (LanePool, concat_lanes, lane_reach, polylines_to_pool, scene_lanes,
                                             segment_pairs, side_pairs)
from amdcli.preprocess.nuscenes_config import NuScenesConfig
from amdcli.preprocess.nuscenes_samples import SceneTracks, concat_agents, dense_grid, scene_samples

SPLITS = {"v1.0-mini": ("mini_train", "mini_val"), "v1.0-trainval": ("train", "train_val", "val")}
CATEGORIES = (("vehicle.car", "car"), ("vehicle.bus", "bus"), ("vehicle.truck", "truck"),
              ("vehicle.trailer", "vehicle"), ("vehicle.emergency", "emergency"),
              ("vehicle.construction", "construction"), ("vehicle.bicycle", "bicycle"),
              ("vehicle.motorcycle", "motorcycle"), ("human.pedestrian", "pedestrian"))
EGO = "ego"
EGO_SIZE = (4.084, 1.730)  # length, width (m): the nuScenes Renault Zoe, as AgentFormer uses


def devkit():
    """The devkit entry points, or a clear error if the extra is not installed."""
    try:
        from nuscenes.eval.prediction.splits import get_prediction_challenge_split
        from nuscenes.map_expansion.map_api import NuScenesMap
        from nuscenes.nuscenes import NuScenes
        from nuscenes.prediction import PredictHelper
    except ImportError:
        raise AmdInputError(None, "the official nuScenes layout is read with nuscenes-devkit, which is not installed: "
                                  "pip install 'amdcli[nuscenes]'") from None
    return NuScenes, PredictHelper, get_prediction_challenge_split, NuScenesMap


def _yaw(q: np.ndarray) -> np.ndarray:
    """Yaw of quaternions [N, 4] (w, x, y, z)."""
    w, x, y, z = q.T
    return np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def _load(root: Path, version: str):
    NuScenes, PredictHelper, _, _ = devkit()
    try:
        with contextlib.redirect_stdout(io.StringIO()):
            nusc = NuScenes(version=version, dataroot=str(root), verbose=False)
    except (AssertionError, KeyError, TypeError, IndexError, json.JSONDecodeError, FileNotFoundError) as exc:
        raise AmdInputError(root / version, f"nuscenes-devkit cannot load these tables ({type(exc).__name__}: "
                                            f"{exc})") from None
    return nusc, PredictHelper(nusc)


def _annotations(nusc) -> dict[str, np.ndarray]:
    """Agent annotations (categories in CATEGORIES) and the ego poses as flat arrays, one pass over the records."""
    anns = nusc.sample_annotation
    sd = [nusc.get("sample_data", s["data"]["LIDAR_TOP"]) for s in nusc.sample if "LIDAR_TOP" in s["data"]]
    ego = [nusc.get("ego_pose", r["ego_pose_token"]) for r in sd]
    cat = np.array([r["category_name"] for r in anns], str)
    agent_type = np.full(len(anns), "", object)
    for prefix, name in CATEGORIES:
        agent_type[np.char.startswith(cat, prefix)] = name
    n = len(ego)
    cols = dict(sample=np.array([r["sample_token"] for r in anns + sd], object),
                agent=np.array([r["instance_token"] for r in anns] + [EGO] * n, object),
                type=np.r_[agent_type, np.full(n, "car", object)],
                xy=np.array([r["translation"][:2] for r in anns + ego], float).reshape(-1, 2),
                yaw=_yaw(np.array([r["rotation"] for r in anns + ego], float).reshape(-1, 4)),
                length=np.array([r["size"][1] for r in anns] + [EGO_SIZE[0]] * n, float),
                width=np.array([r["size"][0] for r in anns] + [EGO_SIZE[1]] * n, float))
    keep = cols["type"] != ""
    return {k: v[keep] for k, v in cols.items()}


def _frames(nusc) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per sample: token, scene name, keyframe index in its scene (by timestamp)."""
    scene_name = {s["token"]: s["name"] for s in nusc.scene}
    tok = np.array([s["token"] for s in nusc.sample], object)
    scene = np.array([scene_name[s["scene_token"]] for s in nusc.sample], object)
    ts = np.array([s["timestamp"] for s in nusc.sample], np.int64)
    order = np.lexsort((ts, scene.astype(str)))
    first = np.r_[True, scene[order][1:] != scene[order][:-1]]
    start = np.maximum.accumulate(np.where(first, np.arange(len(order)), 0))
    frame = np.empty(len(order), np.int64)
    frame[order] = np.arange(len(order)) - start
    return tok, scene, frame


def _tracks(scene: str, a: dict, frame: np.ndarray, targets: np.ndarray) -> SceneTracks:
    """Dense grids of one scene from its annotation arrays (`frame` per row); targets: str tokens."""
    ids, ai = np.unique(a["agent"].astype(str), return_inverse=True)
    shape = (len(ids), int(frame.max()) + 1)
    grid = lambda values, fill: dense_grid(shape, ai, frame, values, fill)  # noqa: E731
    token = np.char.add(np.char.add(a["agent"].astype(str), "_"), a["sample"].astype(str))
    first = np.unique(ai, return_index=True)[1]
    return SceneTracks(scene_id=np.full(len(ids), scene, object), frame0=np.zeros(len(ids), np.int64),
                       agent_id=ids.astype(object),
                       agent_type=a["type"][first], xy=grid(a["xy"], 0.0), yaw=grid(a["yaw"], 0.0),
                       present=grid(np.ones(len(ai), bool), False), length=grid(a["length"], np.nan),
                       width=grid(a["width"], np.nan), target=grid(np.isin(token, targets), False),
                       sample_token=grid(token.astype(object), None))


def map_pool(root: Path, location: str, cfg: NuScenesConfig) -> LanePool:
    """All lanes and lane connectors of one map expansion as segments with adjacency."""
    NuScenesMap = devkit()[3]
    path = root / "maps" / "expansion" / f"{location}.json"
    if not path.is_file():
        raise AmdInputError(path, "map expansion file not found (pass --set lanes=false to preprocess without lanes)")
    try:
        with contextlib.redirect_stdout(io.StringIO()):
            nmap = NuScenesMap(dataroot=str(root), map_name=location)
    except Exception as exc:  # the devkit raises bare Exception for an outdated map version
        raise AmdInputError(path, f"nuscenes-devkit cannot load this map ({type(exc).__name__}: {exc})") from None
    tokens = [r["token"] for r in nmap.lane] + [r["token"] for r in nmap.lane_connector]
    kinds = ["lane_centerline"] * len(nmap.lane) + ["lane_connector"] * len(nmap.lane_connector)
    poses = nmap.discretize_lanes(tokens, min(0.5, cfg.lane_spacing_m))
    pts = [np.asarray(poses[t], float).reshape(-1, 3)[:, :2] for t in tokens]
    chain = np.repeat(np.arange(len(tokens)), [len(p) for p in pts])
    xy = np.concatenate(pts) if pts else np.zeros((0, 2))
    pool = polylines_to_pool(xy, chain, np.array(kinds, object), cfg.lane_spacing_m, cfg.nodes_per_lane)
    # lane-graph successors: last segment of a lane -> first segment of each outgoing lane
    seg_of = {}
    for g, c in enumerate(pool.chain):
        seg_of.setdefault(int(c), [g, g])[1] = g
    index = {t: i for i, t in enumerate(tokens)}
    succ = [(seg_of[i][1], seg_of[index[o]][0]) for t, i in index.items() if i in seg_of
            for o in nmap.connectivity.get(t, {}).get("outgoing", []) if index.get(o) in seg_of]
    pairs = [pool.pairs, np.array(succ, np.int64).reshape(-1, 2),
             segment_pairs(pool.node_xy, pool.node_mask, cfg.lane_touch_m),
             side_pairs(pool.node_xy, pool.node_mask, pool.chain, cfg.lane_side_m)]
    pool.pairs = np.concatenate(pairs).astype(np.int64)
    return pool


def _near(pool: LanePool, points: np.ndarray, radius: float) -> np.ndarray:
    """[G] bool: segments with a node within `radius` of any of points [S, 2]."""
    from scipy.spatial import cKDTree

    d, _ = cKDTree(points).query(pool.node_xy.reshape(-1, 2), distance_upper_bound=radius)
    return (np.isfinite(d).reshape(pool.node_mask.shape) & pool.node_mask).any(1)


def devkit_part_rows(root: Path, cfg: NuScenesConfig):
    """Yield one writer Part per prediction split present in the data set."""
    from amdcli.console import progress
    from amdcli.preprocess.writer import Part

    root = Path(root)
    get_split = devkit()[2]
    versions = [v for v in SPLITS if (root / v).is_dir()]
    if not versions:
        raise AmdInputError(root, f"no {' or '.join(SPLITS)} tables (v1.0-test has no prediction split)")
    split_file = root / "maps" / "prediction" / "prediction_scenes.json"
    if not split_file.is_file():
        raise AmdInputError(split_file, "prediction split file not found (it comes with the map expansion download)")
    pools: dict[str, LanePool] = {}
    for version in versions:
        nusc, helper = _load(root, version)
        a = _annotations(nusc)
        tok, scene_of, frame_of = _frames(nusc)
        order = np.argsort(tok.astype(str))
        row = order[np.searchsorted(tok[order].astype(str), a["sample"].astype(str))]  # annotation -> sample
        by_scene = np.argsort(scene_of[row].astype(str), kind="stable")
        names, starts = np.unique(scene_of[row][by_scene].astype(str), return_index=True)
        rows_of = dict(zip(names, np.split(by_scene, starts[1:])))               # scene -> annotation rows
        for split in SPLITS[version]:
            try:
                targets = get_split(split, dataroot=str(root))
            except (json.JSONDecodeError, AttributeError) as exc:
                raise AmdInputError(split_file, f"not a valid prediction split ({exc})") from None
            missing = [t for t in targets if tuple(t.split("_")[::-1]) not in helper.inst_sample_to_ann]
            if missing:
                raise AmdInputError(split_file, f"{len(missing)} '{split}' target(s) have no annotation in {version}, "
                                                f"e.g. {missing[0]}")
            if not targets:
                continue
            target_set = np.sort(np.array(targets, str))
            target_samples = np.array([t.split("_")[1] for t in targets], str)
            scenes = sorted(set(scene_of[np.isin(tok.astype(str), target_samples)]))
            agents, lanes = [], []
            with progress(transient=True) as bar:
                job = bar.add_task(f"nuscenes {split}", total=len(scenes), info="")
                for scene in scenes:
                    sel = rows_of[scene]
                    tracks = _tracks(scene, {k: v[sel] for k, v in a.items()}, frame_of[row[sel]], target_set)
                    rows = scene_samples(tracks, cfg)
                    agents.append(rows)
                    if cfg.lanes and rows.is_target.any():
                        first_sample = rows.sample_id[0].split("_")[1]
                        location = helper.get_map_name_from_sample_token(first_sample)
                        if location not in pools:
                            pools[location] = map_pool(root, location, cfg)
                        reach = float(lane_reach(rows, cfg)[rows.is_target].max())
                        pool = pools[location].subset(_near(pools[location], rows.origin[rows.is_target],
                                                            cfg.lane_radius_m + reach))
                        lanes.append(scene_lanes(pool, rows, cfg))
                    bar.advance(job)
            agents = concat_agents(agents)
            if agents.is_target.sum() != len(target_set):                   # e.g. a target of another category
                lost = sorted(set(target_set) - set(agents.sample_id[agents.is_target]))
                raise AmdInputError(split_file, f"{len(lost)} '{split}' target(s) are not of an agent category "
                                                f"({', '.join(p for p, _ in CATEGORIES)}), e.g. {lost[0]}")
            yield Part(split, agents, concat_lanes(lanes) if cfg.lanes else None)
