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
from amdcli.preprocess.lane_segments import concat_lanes, lane_reach, select_lanes
from amdcli.preprocess.nuscenes_config import NuScenesConfig
from amdcli.preprocess.nuscenes_samples import SceneTracks, concat_agents, dense_grid, scene_samples

EGO_ID = 99
MAX_FRAMES = 10_000  # guard for the dense grids: nuScenes scenes have ~40 keyframes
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
    return read_label_files([path])[0]


def read_label_files(paths: list[Path]) -> list[LabelRows]:
    """Parse and check several label files in one vectorised pass (per-call overhead, not rows, dominates
    on files of ~200 rows); any problem is an AmdInputError naming the file and line."""
    paths = [Path(p) for p in paths]
    texts = []
    for p in paths:
        try:
            texts.append(p.read_text())
        except UnicodeDecodeError:
            raise AmdInputError(p, "not a text file") from None
    n_lines = np.array([t.count("\n") + 1 for t in texts])
    lines = pc.utf8_trim_whitespace(pa.array("\n".join(texts).split("\n")))
    file_of = np.repeat(np.arange(len(paths)), n_lines)                      # [N] per physical line
    line_no = np.arange(len(file_of)) - np.repeat(np.cumsum(n_lines) - n_lines, n_lines) + 1
    kept = np.flatnonzero(pc.not_equal(lines, "").to_numpy(zero_copy_only=False))
    f, line = file_of[kept], line_no[kept]                                   # [R]
    empty = np.setdiff1d(np.arange(len(paths)), f)
    if len(empty):
        raise AmdInputError(paths[empty[0]], "is empty (expected one row per frame and agent)")
    err = lambda i, msg: AmdInputError(paths[f[i]], f"line {line[i]}: {msg}")  # noqa: E731
    tokens = pc.utf8_split_whitespace(lines.take(pa.array(kept)))
    w = pc.list_value_length(tokens).to_numpy()
    start = np.flatnonzero(np.r_[True, f[1:] != f[:-1]])                    # first row of each file
    w0 = w[start][np.cumsum(np.r_[0, f[1:] != f[:-1]])]                      # [R] width of the file's first row
    bad = np.flatnonzero(~np.isin(w, WIDTHS) | (w != w0))
    if len(bad):
        i = bad[0]
        raise err(i, f"{w[i]} columns, expected 18 or 20" if w[i] not in WIDTHS
                  else f"{w[i]} columns where line {line[start][f[i] == f[start]][0]} has {w0[i]}")
    flat, offsets = pc.list_flatten(tokens), tokens.offsets.to_numpy()[:-1]
    cell = lambda col: flat.take(pa.array(offsets + col))  # noqa: E731
    cols = np.array(list(COLUMNS.values()))
    raw = flat.take(pa.array((offsets[None, :] + cols[:, None]).reshape(-1)))   # [C*R] numeric cells, column-major
    try:                                                                     # the fast path: all parse
        num = pc.cast(raw, pa.float64()).to_numpy().reshape(len(cols), -1)   # [C, R]
    except pa.ArrowInvalid:                                                  # find the first bad cell
        ok = pc.match_substring_regex(raw, _NUMBER).to_numpy(zero_copy_only=False)
        ok |= pc.match_substring_regex(raw, _NONFINITE, ignore_case=True).to_numpy(zero_copy_only=False)
        c, i = divmod(int(np.argmin(ok)), len(kept))
        raise err(i, f"non-numeric value {raw[c * len(kept) + i].as_py()!r} in column {cols[c]} "
                     f"({list(COLUMNS)[c]})") from None
    if not np.isfinite(num).all():
        c, i = divmod(int(np.argmin(np.isfinite(num))), len(kept))
        token = raw[c * len(kept) + i].as_py()
        nonfinite = pc.match_substring_regex(pa.array([token]), _NONFINITE, ignore_case=True)[0].as_py()
        raise err(i, f"{'NaN/inf' if nonfinite else 'value out of range'} in column {cols[c]} ({list(COLUMNS)[c]})")
    values = dict(zip(COLUMNS, num))
    for name, rule in (("frame", "a whole number >= 0"), ("agent", "a whole number >= 0"), ("target", "0 or 1")):
        v = values[name]
        good = (v == np.round(v)) & (v >= 0) & ((v <= 1) if name == "target" else True)
        if not good.all():
            i = int(np.argmin(good))
            raise err(i, f"column {COLUMNS[name]} ({name}) must be {rule}, got {v[i]:g}")
    types = cell(2).to_numpy(zero_copy_only=False).astype(str)
    known = np.isin(types, list(TYPES))
    if not known.all():
        i = int(np.argmin(known))
        raise err(i, f"unknown agent type {types[i]!r} (known: {', '.join(TYPES)})")
    order = np.lexsort((line, values["agent"], values["frame"], f))
    same = (np.diff(f[order]) == 0) & (np.diff(values["frame"][order]) == 0) & (np.diff(values["agent"][order]) == 0)
    if same.any():
        k = int(np.argmax(same))
        i, again = order[k], order[k + 1]
        raise err(again, f"duplicate row for frame {values['frame'][i]:g}, agent {values['agent'][i]:g} "
                         f"(first at line {line[i]})")
    agent_type = np.vectorize(TYPES.get, otypes=[object])(types)
    cuts = start[1:]
    split = lambda a: np.split(a, cuts)  # noqa: E731
    columns = {k: split(v) for k, v in values.items()}
    return [LabelRows(ln, {k: columns[k][n] for k in values}, t)
            for n, (ln, t) in enumerate(zip(split(line), split(agent_type)))]


def label_tracks(labels: LabelRows | list[LabelRows], scenes: str | list[str]) -> SceneTracks:
    """Dense agent x frame grids of one or more scenes (one LabelRows per scene); targets = flagged rows of
    non-ego agents. Column 0 of each scene is its first frame."""
    labels = [labels] if isinstance(labels, LabelRows) else labels
    scenes = [scenes] if isinstance(scenes, str) else scenes
    file = np.repeat(np.arange(len(labels)), [len(r.line) for r in labels])
    v = {k: np.concatenate([r.values[k] for r in labels]) for k in COLUMNS}
    frame, agent = v["frame"].astype(np.int64), v["agent"].astype(np.int64)
    f0 = np.array([r.values["frame"].min() for r in labels], np.int64)       # [n_files]
    fi = frame - f0[file]
    keys, ai = np.unique(np.stack([file, agent], 1), axis=0, return_inverse=True)
    ai = ai.reshape(-1)
    shape = (len(keys), int(fi.max()) + 1)
    grid = lambda val, fill: dense_grid(shape, ai, fi, val, fill)  # noqa: E731
    first = np.unique(ai, return_index=True)[1]
    return SceneTracks(scene_id=np.asarray(scenes, object)[keys[:, 0]], frame0=f0[keys[:, 0]],
                       agent_id=keys[:, 1].astype(str).astype(object),
                       agent_type=np.concatenate([r.agent_type for r in labels])[first],
                       xy=grid(np.stack([v["x"], v["y"]], -1), 0.0), yaw=grid(v["yaw"], 0.0),
                       present=grid(np.ones(len(ai), bool), False), length=grid(v["length"], np.nan),
                       width=grid(v["width"], np.nan), target=grid((v["target"] == 1) & (agent != EGO_ID), False))


@dataclass
class ChunkTask:
    """A few scene files for one worker call (picklable); batching amortises the per-call overhead."""

    labels: list[Path]
    map_dir: Path
    cfg: NuScenesConfig


def agentformer_chunk(task: ChunkTask) -> tuple[AgentRows, LaneRows | None]:
    """Rows (and lane rows) of every sample of a few scene files."""
    cfg = task.cfg
    labels = read_label_files(task.labels)
    scenes = [p.stem for p in task.labels]
    for path, label in zip(task.labels, labels):
        if not ((label.values["target"] == 1) & (label.values["agent"] != EGO_ID)).any():
            raise AmdInputError(path, "no usable prediction target (no non-ego row has column 17 = 1)")
        span = label.values["frame"].max() - label.values["frame"].min()
        if span > MAX_FRAMES:
            raise AmdInputError(path, f"frame numbers span {span:g} frames (a scene has at most {MAX_FRAMES})")
    rows = scene_samples(label_tracks(labels, scenes), cfg)                  # all scenes of the chunk at once
    if not cfg.lanes:
        return rows, None
    from amdcli.preprocess.raster_lanes import raster_lane_pool, read_raster_map

    lanes = []
    t = np.flatnonzero(rows.is_target)
    reach = lane_reach(rows, cfg)                                            # [R] reach corridor, metres
    for scene in scenes:                                                     # rasters are per scene
        mine = t[rows.scene_id[t] == scene]
        raster = read_raster_map(task.map_dir / f"{scene}.png", task.map_dir / f"meta_{scene}.txt")
        lanes.append(select_lanes(raster_lane_pool(raster, cfg), rows.sample_id[mine], rows.origin[mine],
                                  cfg.lane_radius_m, cfg.max_lanes, rows.rotation[mine], reach[mine],
                                  cfg.lane_boundary_penalty_m))
    return rows, concat_lanes(lanes)


def agentformer_parts(root: Path) -> dict[str, tuple[list[Path], Path]]:
    """{part name: (scene files, map folder)} for the subsets present under `root`."""
    root = Path(root)
    found = {}
    for prefix, base in (("", root), ("mini_", root / "mini")):
        have = [s for s in ("train", "val") if (base / "label" / s).is_dir()]
        if len(have) == 1:                   # not a silent train-only (or val-only) output
            missing = base / "label" / ("val" if have == ["train"] else "train")
            raise AmdInputError(missing, "folder not found (the AgentFormer layout has label/train/ and label/val/)")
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


def agentformer_part_rows(root: Path, cfg: NuScenesConfig, chunk: int = 16):
    """Yield one writer Part per subset; scenes go to the workers `chunk` files at a time."""
    from amdcli.preprocess.workers import map_tasks, worker_pool
    from amdcli.preprocess.writer import Part

    parts = agentformer_parts(root)
    if cfg.lanes:
        for files, map_dir in parts.values():
            if not map_dir.is_dir():
                raise AmdInputError(map_dir, "map folder not found (pass --set lanes=false to preprocess without lanes)")
    with worker_pool(cfg.workers) as pool:                   # forked once, before any part is held in memory
        for name, (files, map_dir) in parts.items():
            tasks = [ChunkTask(files[i:i + chunk], map_dir, cfg) for i in range(0, len(files), chunk)]
            done = map_tasks(agentformer_chunk, tasks, pool, f"nuscenes {name}", [len(t.labels) for t in tasks])
            agents = concat_agents([a for a, _ in done], release=True)
            lanes = concat_lanes([lr for _, lr in done], release=True) if cfg.lanes else None
            del done
            yield Part(name, agents, lanes)
