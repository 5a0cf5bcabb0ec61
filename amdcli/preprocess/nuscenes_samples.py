"""The prediction samples of nuScenes scenes, made the same way for both input layouts.

A reader turns scenes into `SceneTracks` (dense agent x frame grids, global frame); `scene_samples` makes
the agents rows of every prediction target:
- history T_h = 5 steps (4 past frames + current, 2 s), future T_f = 12 steps (6 s) at 2 Hz, masked where
  the agent is not annotated;
- target frame: origin = the target's current position, rotation = its current (annotated) yaw;
- neighbours: agents present at the current frame within `neighbor_radius_m`, nearest first, at most
  `max_neighbors`.
Lanes are selected by `lane_segments.select_lanes` (the `max_lanes` segments nearest to the target).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc

from amdcli.data.schema import AgentRows
from amdcli.preprocess.nuscenes_config import NuScenesConfig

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
