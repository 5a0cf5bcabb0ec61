"""A tiny nuScenes data set in the official layout: v1.0-*/ JSON tables, maps/expansion/*.json (map version
1.3), maps/<token>.png (a blank 8x8 semantic prior), maps/prediction/prediction_scenes.json. Minimal but real
in schema: nuscenes-devkit itself loads it.

Each scene has 20 keyframes at 2 Hz on a straight two-lane road along +x (lanes at y = 0 and y = 3.5, both
eastbound, 80 m long, each followed by a left-turn lane connector) and five agents: car "lead" (y = 0, 10 m/s),
truck "side" (y = 3.5, 8 m/s, missing at keyframes 0-2 and 9), pedestrian "walker" (y = -6, 1.2 m/s), car "far" (200 m away),
a traffic cone (not an agent: refused by category), plus the ego (LIDAR_TOP ego poses, y = -3.5). The
prediction-challenge targets are "lead" at keyframes 4, 5, 6 and "side" at keyframe 7.
"""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path

import numpy as np
from PIL import Image

SCENES = {  # version -> [(scene name, map location)], names chosen inside the devkit's official splits
    "v1.0-mini": [("scene-0061", "singapore-onenorth"), ("scene-0103", "boston-seaport")],
    "v1.0-trainval": [("scene-0301", "singapore-onenorth"), ("scene-0001", "singapore-onenorth"),
                      ("scene-0003", "boston-seaport")],
}
FRAMES = 20
DT_US = 500_000
AGENTS = {  # name: (category, size [w, l, h], y, speed m/s, x at frame 0, frames present)
    "lead": ("vehicle.car", [1.9, 4.6, 1.6], 0.0, 10.0, 20.0, range(FRAMES)),
    "side": ("vehicle.truck", [2.5, 8.0, 3.0], 3.5, 8.0, 10.0, [f for f in range(3, FRAMES) if f != 9]),
    "walker": ("human.pedestrian.adult", [0.6, 0.7, 1.8], -6.0, 1.2, 40.0, range(FRAMES)),
    "far": ("vehicle.car", [1.9, 4.4, 1.5], 200.0, 5.0, 20.0, range(FRAMES)),
    "cone": ("movable_object.trafficcone", [0.4, 0.4, 0.8], -2.0, 0.0, 60.0, range(FRAMES)),
}
TARGETS = [("lead", 4), ("lead", 5), ("lead", 6), ("side", 7)]
EGO_Y, EGO_SPEED, EGO_X0 = -3.5, 9.0, 0.0
LANE_M = 80.0  # lane length; the connectors start at x = LANE_M


def token(*parts) -> str:
    return hashlib.md5("/".join(map(str, parts)).encode()).hexdigest()


def quaternion(yaw: float) -> list[float]:
    """[w, x, y, z] of a rotation by `yaw` about +z."""
    return [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]


def agent_xy(name: str, frame: int, offset: tuple[float, float]) -> tuple[float, float]:
    _, _, y, speed, x0, _ = AGENTS[name]
    return offset[0] + x0 + speed * frame * DT_US / 1e6, offset[1] + y


def _chain(records: list[dict]) -> None:
    for i, r in enumerate(records):
        r["prev"] = records[i - 1]["token"] if i else ""
        r["next"] = records[i + 1]["token"] if i + 1 < len(records) else ""


def scene_offset(i: int) -> tuple[float, float]:
    return 300.0 + 1000.0 * i, 600.0


def write_tables(root: Path, version: str) -> None:
    cats = sorted({a[0] for a in AGENTS.values()})
    t = {"category": [{"token": token("cat", c), "name": c, "description": c} for c in cats],
         "attribute": [{"token": token("attr", "moving"), "name": "vehicle.moving", "description": "moving"}],
         "visibility": [{"token": "4", "level": "v80-100", "description": "visibility of whole object is 80-100%"}],
         "sensor": [{"token": token("sensor", "LIDAR_TOP"), "channel": "LIDAR_TOP", "modality": "lidar"}],
         "calibrated_sensor": [], "ego_pose": [], "log": [], "scene": [], "sample": [], "sample_data": [],
         "sample_annotation": [], "instance": [], "map": []}
    maps = {}
    for i, (scene, location) in enumerate(SCENES[version]):
        off = scene_offset(i)
        log = token("log", scene)
        t["log"].append({"token": log, "logfile": f"log-{scene}", "vehicle": "n015", "date_captured": "2018-07-24",
                         "location": location})
        maps.setdefault(location, []).append(log)
        cs = token("cs", scene)
        t["calibrated_sensor"].append({"token": cs, "sensor_token": token("sensor", "LIDAR_TOP"),
                                       "translation": [0.9, 0.0, 1.8], "rotation": quaternion(0.0),
                                       "camera_intrinsic": []})
        samples = [{"token": token("sample", scene, f), "timestamp": 1532402927647951 + f * DT_US,
                    "scene_token": token("scene", scene)} for f in range(FRAMES)]
        _chain(samples)
        t["sample"] += samples
        sds = []
        for f, s in enumerate(samples):
            pose = token("ego", scene, f)
            t["ego_pose"].append({"token": pose, "timestamp": s["timestamp"], "rotation": quaternion(0.0),
                                  "translation": [off[0] + EGO_X0 + EGO_SPEED * f / 2, off[1] + EGO_Y, 0.0]})
            sds.append({"token": token("sd", scene, f), "sample_token": s["token"], "ego_pose_token": pose,
                        "calibrated_sensor_token": cs, "timestamp": s["timestamp"], "fileformat": "pcd",
                        "is_key_frame": True, "height": 0, "width": 0,
                        "filename": f"samples/LIDAR_TOP/{scene}-{f}.pcd.bin"})
        _chain(sds)
        t["sample_data"] += sds
        t["scene"].append({"token": token("scene", scene), "log_token": log, "nbr_samples": FRAMES,
                           "first_sample_token": samples[0]["token"], "last_sample_token": samples[-1]["token"],
                           "name": scene, "description": "fixture"})
        for name, (cat, size, _, speed, _, frames) in AGENTS.items():
            inst = token("inst", scene, name)
            anns = [{"token": token("ann", scene, name, f), "sample_token": samples[f]["token"],
                     "instance_token": inst, "visibility_token": "4", "attribute_tokens": [],
                     "translation": [*agent_xy(name, f, off), 1.0], "size": size, "rotation": quaternion(0.0),
                     "num_lidar_pts": 10, "num_radar_pts": 0} for f in frames]
            _chain(anns)
            t["sample_annotation"] += anns
            t["instance"].append({"token": inst, "category_token": token("cat", cat), "nbr_annotations": len(anns),
                                  "first_annotation_token": anns[0]["token"], "last_annotation_token": anns[-1]["token"]})
    t["map"] = [{"token": token("map", loc), "log_tokens": logs, "category": "semantic_prior",
                 "filename": f"maps/{token('map', loc)}.png"} for loc, logs in maps.items()]
    (root / version).mkdir(parents=True, exist_ok=True)
    for rec in t["map"]:  # the devkit checks the semantic prior mask exists (it reads it only to render)
        (root / rec["filename"]).parent.mkdir(parents=True, exist_ok=True)
        Image.fromarray(np.zeros((8, 8), np.uint8)).save(root / rec["filename"])
    for name, records in t.items():
        (root / version / f"{name}.json").write_text(json.dumps(records, indent=0))


def straight(x0: float, y0: float, length: float) -> dict:
    return {"start_pose": [x0, y0, 0.0], "end_pose": [x0 + length, y0, 0.0], "shape": "LSL", "radius": 999.0,
            "segment_length": [0.0, length, 0.0]}


def left_turn(x0: float, y0: float, radius: float) -> dict:
    return {"start_pose": [x0, y0, 0.0], "end_pose": [x0 + radius, y0 + radius, math.pi / 2], "shape": "LSL",
            "radius": radius, "segment_length": [radius * math.pi / 2, 0.0, 0.0]}


def write_map(root: Path, location: str, offsets: list[tuple[float, float]]) -> None:
    """Per scene offset: two eastbound lanes 0..LANE_M at y = 0 and 3.5, each ending in a left-turn connector."""
    m = {k: [] for k in ("polygon", "line", "node", "drivable_area", "road_segment", "road_block", "lane",
                         "ped_crossing", "walkway", "stop_line", "carpark_area", "road_divider", "lane_divider",
                         "traffic_light", "lane_connector")}
    m.update(version="1.3", canvas_edge=[4000.0, 4000.0], arcline_path_3={}, connectivity={})

    def polygon(name, x0, y0, x1, y1):
        nodes = []
        for k, (x, y) in enumerate([(x0, y0), (x1, y0), (x1, y1), (x0, y1)]):
            nodes.append(token("node", location, name, k))
            m["node"].append({"token": nodes[-1], "x": x, "y": y})
        m["polygon"].append({"token": token("poly", location, name), "exterior_node_tokens": nodes, "holes": []})
        return token("poly", location, name)

    for i, (ox, oy) in enumerate(offsets):
        for j, y in enumerate((0.0, 3.5)):
            lane, conn = token("lane", location, i, j), token("conn", location, i, j)
            m["lane"].append({"token": lane, "polygon_token": polygon(f"lane{i}{j}", ox, oy + y - 1.75, ox + LANE_M,
                                                                      oy + y + 1.75),
                              "lane_type": "CAR", "from_edge_line_token": None, "to_edge_line_token": None,
                              "left_lane_divider_segments": [], "right_lane_divider_segments": []})
            m["lane_connector"].append({"token": conn, "polygon_token": polygon(f"conn{i}{j}", ox + LANE_M, oy + y - 1.75,
                                                                               ox + LANE_M + 12 + j * 3.5, oy + y + 12)})
            m["arcline_path_3"][lane] = [straight(ox, oy + y, LANE_M)]
            m["arcline_path_3"][conn] = [left_turn(ox + LANE_M, oy + y, 10.0 + j * 3.5)]
            m["connectivity"][lane] = {"incoming": [], "outgoing": [conn]}
            m["connectivity"][conn] = {"incoming": [lane], "outgoing": []}
        m["drivable_area"].append({"token": token("drivable", location, i),
                                   "polygon_tokens": [polygon(f"drivable{i}", ox, oy - 2, ox + LANE_M + 20, oy + 20)]})
    (root / "maps" / "expansion").mkdir(parents=True, exist_ok=True)
    (root / "maps" / "expansion" / f"{location}.json").write_text(json.dumps(m))


def write_official_fixture(root: Path, version: str = "v1.0-mini") -> Path:
    """Write the fixture under `root` (tables of `version`, maps, prediction split); returns `root`."""
    root = Path(root)
    write_tables(root, version)
    by_location: dict[str, list] = {}
    for i, (scene, location) in enumerate(SCENES[version]):
        by_location.setdefault(location, []).append(scene_offset(i))
    for location, offsets in by_location.items():
        write_map(root, location, offsets)
    split = {scene: [f"{token('inst', scene, a)}_{token('sample', scene, f)}" for a, f in TARGETS]
             for scene, _ in SCENES[version]}
    (root / "maps" / "prediction").mkdir(parents=True, exist_ok=True)
    (root / "maps" / "prediction" / "prediction_scenes.json").write_text(json.dumps(split))
    return root
