"""The processed "nuscenes_pred" layout of AgentFormer: label/{train,val}/scene-*.txt + map_0.1/ rasters.

One space-separated row per (frame, agent), 20 columns (18 in some mini variants), 0-based:
0 frame, 1 agent id (99 = ego), 2 type, 10 width, 12 length, 13 x, 15 y, 16 yaw, 17 prediction-challenge
target flag; the other columns are not used. A sample is every flagged row of a non-ego agent. Parts:
label/train -> "train", label/val -> "val", and where mini/label/{train,val} is there too,
"mini_train", "mini_val" (with maps from mini/map_0.1/).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc

from amdcli.data.schema import AgentRows, LaneRows
from amdcli.errors import AmdInputError
from amdcli.preprocess.lane_segments import scene_lanes
from amdcli.preprocess.nuscenes import NuScenesConfig, SceneTracks, scene_samples

EGO_ID = 99
TYPES = {"Car": "car", "Bus": "bus", "Truck": "truck", "Emergency": "emergency", "Construction": "construction",
         "Pedestrian": "pedestrian"}
COLUMNS = {"frame": 0, "agent": 1, "width": 10, "length": 12, "x": 13, "y": 15, "yaw": 16, "target": 17}
WIDTHS = (18, 20)
_NUMBER = r"^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$"
_NONFINITE = r"^[+-]?(nan|inf|infinity)$"


@dataclass
class LabelRows:
    """The used columns of one label file, one entry per non-blank line."""

    line: np.ndarray      # [R] int64, 1-based line number
    values: dict          # name -> [R] float64 (COLUMNS)
    agent_type: np.ndarray  # [R] str, one of AGENT_TYPES


def read_label_file(path: Path) -> LabelRows:
    """Parse and check one label file; any problem is an AmdInputError naming the line."""
    path = Path(path)
    try:
        text = path.read_text()
    except UnicodeDecodeError:
        raise AmdInputError(path, "not a text file") from None
    lines = pa.array(text.split("\n"))
    tokens = pc.utf8_split_whitespace(pc.utf8_trim_whitespace(lines))
    width = pc.list_value_length(tokens).to_numpy()
    blank = pc.equal(pc.utf8_trim_whitespace(lines), "").to_numpy(zero_copy_only=False)
    kept = np.flatnonzero(~blank)
    if len(kept) == 0:
        raise AmdInputError(path, "is empty (expected one row per frame and agent)")
    w, line = width[kept], kept + 1
    bad = np.flatnonzero(~np.isin(w, WIDTHS) | (w != w[0]))
    if len(bad):
        i = bad[0]
        why = f"{w[i]} columns, expected 18 or 20" if w[i] not in WIDTHS else f"{w[i]} columns where line {line[0]} has {w[0]}"
        raise AmdInputError(path, f"line {line[i]}: {why}")
    flat = pc.list_flatten(tokens.take(pa.array(kept)))
    cell = lambda col: flat.take(pa.array(np.arange(len(kept)) * w[0] + col))  # noqa: E731
    values = {}
    for name, col in COLUMNS.items():
        raw = cell(col)
        ok = pc.match_substring_regex(raw, _NUMBER).to_numpy(zero_copy_only=False)
        if not ok.all():
            i = int(np.argmin(ok))
            token = raw[i].as_py()
            nonfinite = pc.match_substring_regex(pa.array([token]), _NONFINITE, ignore_case=True)[0].as_py()
            what = "NaN/inf" if nonfinite else f"non-numeric value {token!r}"
            raise AmdInputError(path, f"line {line[i]}: {what} in column {col} ({name})")
        values[name] = pc.cast(raw, pa.float64()).to_numpy()
        if not np.isfinite(values[name]).all():
            i = int(np.argmin(np.isfinite(values[name])))
            raise AmdInputError(path, f"line {line[i]}: value out of range in column {col} ({name})")
    for name, rule in (("frame", "a whole number >= 0"), ("agent", "a whole number >= 0"), ("target", "0 or 1")):
        v = values[name]
        good = (v == np.round(v)) & (v >= 0) & ((v <= 1) if name == "target" else True)
        if not good.all():
            i = int(np.argmin(good))
            raise AmdInputError(path, f"line {line[i]}: column {COLUMNS[name]} ({name}) must be {rule}, got {v[i]:g}")
    types = cell(2).to_numpy(zero_copy_only=False).astype(str)
    known = np.isin(types, list(TYPES))
    if not known.all():
        i = int(np.argmin(known))
        raise AmdInputError(path, f"line {line[i]}: unknown agent type {types[i]!r} (known: {', '.join(TYPES)})")
    key = values["frame"].astype(np.int64) * (int(values["agent"].max()) + 1) + values["agent"].astype(np.int64)
    order = np.argsort(key, kind="stable")
    dup = np.flatnonzero(key[order][1:] == key[order][:-1])
    if len(dup):
        first, again = line[order[dup[0]]], line[order[dup[0] + 1]]
        i = order[dup[0]]
        raise AmdInputError(path, f"line {again}: duplicate row for frame {values['frame'][i]:g}, agent "
                                  f"{values['agent'][i]:g} (first at line {first})")
    return LabelRows(line, values, np.vectorize(TYPES.get, otypes=[object])(types))


def label_tracks(rows: LabelRows, scene_id: str) -> SceneTracks:
    """Dense agent x frame grids of one scene; targets = flagged rows of non-ego agents."""
    v = rows.values
    frame, agent = v["frame"].astype(np.int64), v["agent"].astype(np.int64)
    ids, ai = np.unique(agent, return_inverse=True)
    f0 = frame.min()
    fi = frame - f0
    shape = (len(ids), int(fi.max()) + 1)
    grid = lambda val, fill: _scatter(shape, ai, fi, val, fill)  # noqa: E731
    first = np.unique(ai, return_index=True)[1]
    return SceneTracks(scene_id=scene_id, frame_ids=np.arange(shape[1], dtype=np.int64) + f0,
                       agent_id=ids.astype(str).astype(object), agent_type=rows.agent_type[first],
                       xy=np.stack([grid(v["x"], 0.0), grid(v["y"], 0.0)], -1), yaw=grid(v["yaw"], 0.0),
                       present=grid(np.ones(len(ai), bool), False), length=grid(v["length"], np.nan),
                       width=grid(v["width"], np.nan), target=grid((v["target"] == 1) & (agent != EGO_ID), False))


def _scatter(shape, ai, fi, values, fill):
    out = np.full(shape, fill, np.asarray(values).dtype)
    out[ai, fi] = values
    return out


@dataclass
class SceneTask:
    """What a worker needs to turn one scene file into rows (picklable)."""

    label: Path
    map_dir: Path
    cfg: NuScenesConfig


def agentformer_scene(task: SceneTask) -> tuple[AgentRows, LaneRows | None]:
    """Rows (and lane rows) of every sample of one scene file."""
    from amdcli.preprocess.raster_lanes import raster_lane_pool, read_raster_map

    scene = task.label.stem
    tracks = label_tracks(read_label_file(task.label), scene)
    if not tracks.target.any():
        raise AmdInputError(task.label, "no usable prediction target (no non-ego row has column 17 = 1)")
    rows = scene_samples(tracks, task.cfg)
    if not task.cfg.lanes:
        return rows, None
    raster = read_raster_map(task.map_dir / f"{scene}.png", task.map_dir / f"meta_{scene}.txt")
    return rows, scene_lanes(raster_lane_pool(raster, task.cfg), rows, task.cfg.lane_radius_m, task.cfg.max_lanes)


def agentformer_parts(root: Path) -> dict[str, tuple[list[Path], Path]]:
    """{part name: (scene files, map folder)} for the subsets present under `root`."""
    root = Path(root)
    found = {}
    for prefix, base in (("", root), ("mini_", root / "mini")):
        for subset in ("train", "val"):
            d = base / "label" / subset
            if d.is_dir():
                files = sorted(d.glob("scene-*.txt"))
                if not files:
                    raise AmdInputError(d, "has no scene-*.txt label files")
                found[prefix + subset] = (files, base / "map_0.1")
    if not found:
        raise AmdInputError(root / "label", "has neither train/ nor val/ (expected label/{train,val}/scene-*.txt)")
    return found


def agentformer_part_rows(root: Path, cfg: NuScenesConfig):
    """Yield one writer Part per subset (scenes read in parallel)."""
    from amdcli.preprocess.lane_segments import concat_lanes
    from amdcli.preprocess.nuscenes import concat_agents, map_scenes
    from amdcli.preprocess.writer import Part

    parts = agentformer_parts(root)
    if cfg.lanes:
        for files, map_dir in parts.values():
            if not map_dir.is_dir():
                raise AmdInputError(map_dir, "map folder not found (pass --set lanes=false to preprocess without lanes)")
    for name, (files, map_dir) in parts.items():
        done = map_scenes(agentformer_scene, [SceneTask(f, map_dir, cfg) for f in files], cfg.workers,
                          f"nuscenes {name}")
        agents = concat_agents([a for a, _ in done])
        lanes = concat_lanes([lr for _, lr in done]) if cfg.lanes else None
        del done  # only the concatenated copy stays alive while the part is written
        yield Part(name, agents, lanes)
