"""Synthetic samples in the internal format, for tests and benchmarks of the stages after preprocess.

Targets follow smooth random manoeuvres (cruise, turn, accelerate, brake) so that every later stage
has something non-trivial to learn and label; neighbours are noisy copies offset sideways.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from amdcli.atomic import write_parquet
from amdcli.data.frames import heading_from_track
from amdcli.data.manifest import AGENTS, LANES, write_manifest
from amdcli.data.schema import AgentRows, LaneRows, agents_table, lanes_table


def synthetic_rows(n_samples: int = 64, n_neighbors: int = 3, history_steps: int = 8, future_steps: int = 12,
                   dt_s: float = 0.4, seed: int = 0, scene: str = "synthetic") -> AgentRows:
    rng = np.random.default_rng(seed)
    t = history_steps + future_steps
    a = 1 + n_neighbors                                                   # agents per sample
    speed = rng.uniform(0.5, 2.0, (n_samples, a))                         # [S, A] m/s
    yaw0 = rng.uniform(-np.pi, np.pi, (n_samples, 1)) + rng.normal(0, 0.2, (n_samples, a))
    yaw_rate = rng.choice([0.0, 0.0, 0.3, -0.3], (n_samples, a)) * rng.uniform(0.5, 1.5, (n_samples, a))
    accel = rng.choice([0.0, 0.0, 0.5, -0.3], (n_samples, a))
    steps = np.arange(t) * dt_s                                           # [T]
    v = np.clip(speed[..., None] + accel[..., None] * steps, 0.05, None)  # [S, A, T]
    yaw = yaw0[..., None] + yaw_rate[..., None] * steps                   # [S, A, T]
    step_xy = np.stack([np.cos(yaw), np.sin(yaw)], -1) * (v * dt_s)[..., None]
    start = rng.uniform(-50, 50, (n_samples, 1, 2)) + rng.normal(0, 4.0, (n_samples, a, 2))
    xy = start[:, :, None] + np.cumsum(step_xy, axis=2)                   # [S, A, T, 2]
    xy = xy.reshape(n_samples * a, t, 2)
    hist, fut = xy[:, :history_steps], xy[:, history_steps:]
    hmask = np.ones((n_samples * a, history_steps), bool)
    hmask[rng.random(hmask.shape) < 0.05] = False
    hmask[:, -1] = True
    fmask = np.ones((n_samples * a, future_steps), bool)
    is_target = np.tile(np.r_[True, np.zeros(n_neighbors, bool)], n_samples)
    sample = np.repeat(np.arange(n_samples), a)
    origin = hist[is_target, -1][sample]
    rotation = heading_from_track(hist[is_target], hmask[is_target])[sample]
    sample_id = np.array([f"{scene}_{i:06d}" for i in range(n_samples)], object)[sample]
    return AgentRows(sample_id=sample_id, scene_id=np.full(len(sample), scene, object),
                     frame=(sample * 10).astype(np.int64), agent_id=np.tile(np.arange(a), n_samples).astype(str),
                     is_target=is_target, agent_type=np.full(len(sample), "pedestrian", object),
                     hist_xy=hist, hist_mask=hmask, fut_xy=fut, fut_mask=fmask, origin=origin, rotation=rotation)


def synthetic_lanes(rows: AgentRows, lanes_per_sample: int = 4, nodes_per_lane: int = 10,
                    spacing_m: float = 2.0) -> LaneRows:
    """Straight lanes through each target's current position, parallel and offset by 3.5 m; chained adjacency."""
    t = rows.is_target
    sid, origin, rot = rows.sample_id[t], rows.origin[t], rows.rotation[t]
    s, l, p = len(sid), lanes_per_sample, nodes_per_lane
    along = (np.arange(p) - p // 3) * spacing_m                             # [P]
    offset = (np.arange(l) - l // 2) * 3.5                                   # [L]
    c, sn = np.cos(rot)[:, None, None], np.sin(rot)[:, None, None]
    x = origin[:, 0, None, None] + c * along - sn * offset[:, None]         # [S, L, P]
    y = origin[:, 1, None, None] + sn * along + c * offset[:, None]
    lane_index = np.tile(np.arange(l), s).astype(np.int32)
    neigh = [np.array([j for j in (i - 1, i + 1) if 0 <= j < l], np.int32) for i in range(l)] * s
    lengths = np.array([len(n) for n in neigh])
    return LaneRows(sample_id=np.repeat(sid, l), lane_index=lane_index,
                    lane_type=np.full(s * l, "lane_centerline", object),
                    node_xy=np.stack([x, y], -1).reshape(s * l, p, 2), node_mask=np.ones((s * l, p), bool),
                    adj_offsets=np.r_[0, np.cumsum(lengths)], adj_values=np.concatenate(neigh))


def write_synthetic_root(out: Path, parts: dict[str, int], lanes: bool = False, seed: int = 0, **kwargs) -> Path:
    """A preprocessed folder with the given parts ({"train": 128, "test": 32}) of synthetic samples."""
    out = Path(out)
    counts = {}
    for i, (name, n) in enumerate(parts.items()):
        rows = synthetic_rows(n, seed=seed + i, scene=f"synthetic-{name.replace('/', '-')}", **kwargs)
        dt_s = kwargs.get("dt_s", 0.4)
        write_parquet(agents_table(rows, dt_s), out / name / AGENTS)
        counts[name] = {"samples": n, "agent_rows": len(rows.sample_id)}
        if lanes:
            lr = synthetic_lanes(rows)
            write_parquet(lanes_table(lr), out / name / LANES)
            counts[name]["lane_rows"] = len(lr.sample_id)
    write_manifest(out, "synthetic", out, "synthetic", {"seed": seed, **kwargs}, counts)
    return out
