"""nuScenes, both input layouts: layout detection, and the logic both readers share.

A reader turns scenes into `SceneTracks` (dense agent x frame grids, global frame) and a `LanePool` per scene
(its lane polylines cut into segments of P nodes, `lane_segments.py`); `scene_samples` and
`lane_segments.select_lanes` then make the rows of every prediction target the same way for both layouts:
- history T_h = 5 steps (4 past frames + current, 2 s), future T_f = 12 steps (6 s) at 2 Hz, masked where
  the agent is not annotated;
- target frame: origin = the target's current position, rotation = its current (annotated) yaw;
- neighbours: agents present at the current frame within `neighbor_radius_m`, nearest first, at most
  `max_neighbors`;
- lanes: the `max_lanes` segments nearest to the target (closest node) within `lane_radius_m`, nearest first,
  with the adjacency among the kept segments.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc

from amdcli.data.schema import AgentRows
from amdcli.errors import AmdInputError

DT_S = 0.5  # nuScenes keyframes are 2 Hz


@dataclass
class NuScenesConfig:
    """Parameters of `amd preprocess nuscenes` (TOML / --set keys); docs/data-format.md justifies the defaults."""

    history_steps: int = 5          # 4 past frames + current = 2 s
    future_steps: int = 12          # 6 s
    neighbor_radius_m: float = 50.0
    max_neighbors: int = 32
    lanes: bool = True              # false: write no lanes.parquet (and need no map files)
    lane_radius_m: float = 50.0
    max_lanes: int = 48
    nodes_per_lane: int = 10        # P
    lane_spacing_m: float = 2.0     # distance between consecutive nodes
    lane_min_length_m: float = 4.0  # shorter raster polylines are dropped as noise
    lane_touch_m: float = 1.0       # segments with nodes this close are adjacent
    lane_side_m: float = 4.0        # devkit centrelines: side-by-side neighbours (middle nodes this close)
    workers: int = 2                # processes over scenes (1 = in-process)

    def check(self) -> None:
        """Refuse out-of-range values, naming every one."""
        bad = [k for k, ok in (("history_steps", self.history_steps >= 1), ("future_steps", self.future_steps >= 1),
                               ("max_neighbors", self.max_neighbors >= 0), ("max_lanes", self.max_lanes >= 1),
                               ("nodes_per_lane", self.nodes_per_lane >= 2),
                               ("lane_spacing_m", self.lane_spacing_m > 0),
                               ("neighbor_radius_m", self.neighbor_radius_m >= 0),
                               ("lane_radius_m", self.lane_radius_m > 0), ("workers", self.workers >= 1)) if not ok]
        if bad:
            raise AmdInputError(None, f"config: {', '.join(bad)} out of range (see docs/data-format.md#nuscenes)")


@dataclass
class SceneTracks:
    """One or more scenes as dense grids over A agents x F frames; column f of an agent is the f-th keyframe
    of its scene. Neighbours are only ever taken from the target's own scene."""

    scene_id: np.ndarray      # [A] str, each agent's scene
    frame0: np.ndarray        # [A] int64, the source frame number of column 0 in that agent's scene
    agent_id: np.ndarray      # [A] str
    agent_type: np.ndarray    # [A] str, one of AGENT_TYPES
    xy: np.ndarray            # [A, F, 2] float64 global
    yaw: np.ndarray           # [A, F] float64
    present: np.ndarray       # [A, F] bool
    length: np.ndarray        # [A, F] float64
    width: np.ndarray         # [A, F] float64
    target: np.ndarray        # [A, F] bool: a prediction sample at (agent, frame)
    sample_token: np.ndarray | None = None  # [A, F] object: sample ids to use (default scene_frame_agent)


def dense_grid(shape: tuple[int, int], agent: np.ndarray, frame: np.ndarray, values: np.ndarray, fill) -> np.ndarray:
    """[A, F, ...] grid holding values [R, ...] at (agent [R], frame [R]) and `fill` elsewhere (both readers)."""
    out = np.full(tuple(shape) + np.shape(values)[1:], fill, np.asarray(values).dtype)
    out[agent, frame] = values
    return out


def detect_layout(root: Path) -> str:
    """'agentformer' (label/ or mini/label/) or 'devkit' (v1.0-*/ tables); anything else is refused."""
    root = Path(root)
    if not root.exists():
        raise AmdInputError(root, "no such folder")
    if not root.is_dir():
        raise AmdInputError(root, "is a file; give the data set's root folder")
    if (root / "label").is_dir() or (root / "mini" / "label").is_dir():
        return "agentformer"
    if any(p.is_dir() for p in root.glob("v1.0-*")):
        return "devkit"
    raise AmdInputError(root, "unknown nuScenes layout: expected label/{train,val}/scene-*.txt (AgentFormer "
                              "'nuscenes_pred') or v1.0-*/*.json tables with maps/ (official devkit layout)")


def scene_samples(tracks: SceneTracks, cfg: NuScenesConfig) -> AgentRows:
    """The agents rows of every target: target row first, then neighbours nearest first; samples ordered
    by (scene, frame, agent)."""
    t_h, t_f = cfg.history_steps, cfg.future_steps
    _, scene = np.unique(tracks.scene_id.astype(str), return_inverse=True)   # [A] scene code
    ta, tf = np.nonzero(tracks.target)                                       # [S] agent, frame
    order = np.lexsort((ta, tf, scene[ta]))
    ta, tf = ta[order], tf[order]
    a_n = len(scene)
    pad = ((0, 0), (t_h - 1, t_f))
    xy = np.pad(tracks.xy, pad + ((0, 0),))                                 # [A, F+T-1, 2]
    yaw, present = np.pad(tracks.yaw, pad), np.pad(tracks.present, pad)
    win = tf[:, None] + np.arange(t_h + t_f)                                 # [S, T] padded frame index

    here = tracks.xy[ta, tf]                                                 # [S, 2] target positions
    dist = np.hypot(tracks.xy[:, tf, 0].T - here[:, :1], tracks.xy[:, tf, 1].T - here[:, 1:])  # [S, A]
    cand = tracks.present[:, tf].T & (np.arange(a_n) != ta[:, None]) & (scene[None, :] == scene[ta][:, None])
    key = np.where(cand & (dist <= cfg.neighbor_radius_m), dist, np.inf)
    nbr = np.argsort(key, axis=1, kind="stable")[:, :cfg.max_neighbors]     # [S, N]
    nbr_ok = np.isfinite(np.take_along_axis(key, nbr, 1))
    sel = np.concatenate([ta[:, None], nbr], 1)                              # [S, 1+N]
    ok = np.concatenate([np.ones((len(ta), 1), bool), nbr_ok], 1)
    rs, rc = np.nonzero(ok)                                                  # rows, sample-major, target first
    ra, rw = sel[rs, rc], win[rs]                                            # [R] agent, [R, T] frames

    pos = xy[ra[:, None], rw]                                                # [R, T, 2]
    mask = present[ra[:, None], rw]                                          # [R, T]
    frame = tracks.frame0[ta] + tf                                           # [S] source frame number
    if tracks.sample_token is not None:
        sid = tracks.sample_token[ta, tf].astype(object)
    else:                                                                    # scene_frame_agent, frame 3 digits
        sid = pc.binary_join_element_wise(pa.array(tracks.scene_id[ta].astype(str)),
                                          pc.utf8_lpad(pa.array(frame).cast(pa.string()), 3, "0"),
                                          pa.array(tracks.agent_id[ta].astype(str)), "_")
        sid = sid.to_numpy(zero_copy_only=False)
    return AgentRows(sample_id=sid[rs], scene_id=tracks.scene_id[ta][rs].astype(object),
                     frame=frame[rs].astype(np.int64), agent_id=tracks.agent_id[ra].astype(object),
                     is_target=rc == 0, agent_type=tracks.agent_type[ra].astype(object),
                     hist_xy=pos[:, :t_h], hist_mask=mask[:, :t_h], fut_xy=pos[:, t_h:], fut_mask=mask[:, t_h:],
                     origin=tracks.xy[ta, tf][rs], rotation=tracks.yaw[ta, tf][rs],
                     hist_heading=yaw[ra[:, None], rw[:, :t_h]],
                     length=tracks.length[ra, tf[rs]], width=tracks.width[ra, tf[rs]])


def concat_agents(parts: list[AgentRows], release: bool = False) -> AgentRows:
    """Concatenate the rows of several scenes (in order); `release` drops each input field once copied,
    so a whole part is held about once rather than twice."""
    out = {}
    for n in AgentRows.__dataclass_fields__:
        out[n] = np.concatenate([getattr(r, n) for r in parts])
        if release:
            for r in parts:
                setattr(r, n, None)
    return AgentRows(**out)


def preprocess_nuscenes(root: Path, out: Path, cfg: NuScenesConfig, overwrite: bool = False,
                        quiet: bool = False) -> dict:
    """`amd preprocess nuscenes`: detect the layout, read every part, write OUT. Returns the manifest's parts."""
    from amdcli.config import to_dict
    from amdcli.preprocess.writer import write_preprocessed

    root = Path(root)
    layout = detect_layout(root)
    if Path(out).exists() and not overwrite:
        raise AmdInputError(out, "output folder already exists; pass --overwrite to replace it")
    cfg.check()
    if layout == "agentformer":
        from amdcli.preprocess.nuscenes_agentformer import agentformer_part_rows as part_rows
    else:
        from amdcli.preprocess.nuscenes_devkit import devkit_part_rows as part_rows
    params = {**to_dict(cfg), "dt_s": DT_S}
    return write_preprocessed(out, part_rows(root, cfg), dataset="nuscenes", source=root, layout=layout,
                              params=params, dt_s=DT_S, config=cfg, overwrite=overwrite, quiet=quiet)
