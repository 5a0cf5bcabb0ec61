"""Tensors for the model: one part (agents.parquet [+ lanes.parquet]) as padded arrays in the target frame.

Legend used in shape comments everywhere: S samples in the set, B batch, N neighbours, L lanes,
P nodes per lane, T_h / T_f history / future steps, K modes, D feature size.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import torch

from amdcli.data.frames import to_local
from amdcli.data.ids import positions
from amdcli.data.manifest import AGENTS, LANES, lanes_listed
from amdcli.data.schema import (
    AGENT_COLUMNS,
    AGENT_TYPES,
    LANE_COLUMNS,
    LANE_TYPES,
    fixed_to_numpy,
    read_checked,
    string_column,
    table_metadata,
    vocab_index,
)
from amdcli.errors import AmdInputError


@dataclass
class AgentBatch:
    """A batch of samples as torch tensors, all positions in each sample's target frame."""

    target_hist: torch.Tensor       # [B, T_h, 2]
    target_hist_mask: torch.Tensor  # [B, T_h] bool
    target_fut: torch.Tensor        # [B, T_f, 2]
    target_fut_mask: torch.Tensor   # [B, T_f] bool
    target_type: torch.Tensor       # [B] long, index into AGENT_TYPES
    target_size: torch.Tensor       # [B, 2] (length, width) metres, NaN where unknown
    nbr_hist: torch.Tensor          # [B, N, T_h, 2]
    nbr_hist_mask: torch.Tensor     # [B, N, T_h] bool
    nbr_mask: torch.Tensor          # [B, N] bool, True where a neighbour exists
    nbr_type: torch.Tensor          # [B, N] long
    nbr_size: torch.Tensor          # [B, N, 2] (length, width) metres, NaN where unknown
    lane_nodes: torch.Tensor        # [B, L, P, 2]
    lane_node_mask: torch.Tensor    # [B, L, P] bool
    lane_mask: torch.Tensor         # [B, L] bool
    lane_adj: torch.Tensor          # [B, L, L] bool
    lane_type: torch.Tensor         # [B, L] long, index into LANE_TYPES
    origin: torch.Tensor            # [B, 2] float64, target frame origin (global)
    rotation: torch.Tensor          # [B] float64, target frame heading (global)
    index: torch.Tensor             # [B] long, position of each sample in its SampleSet

    def to(self, device: torch.device | str) -> "AgentBatch":
        return AgentBatch(**{f.name: getattr(self, f.name).to(device) for f in fields(self)})

    def __len__(self) -> int:
        return self.target_hist.shape[0]


class SampleSet:
    """All samples of one part, padded once at load time; `batch(idx)` slices without copying rows."""

    def __init__(self, arrays: dict[str, np.ndarray], sample_id: np.ndarray, scene_id: np.ndarray,
                 frame: np.ndarray, dt_s: float, source: Path, target_agent_id: np.ndarray):
        self.arrays = arrays
        self.sample_id = sample_id    # [S] object
        self.scene_id = scene_id      # [S] object
        self.frame = frame            # [S] int64
        self.target_agent_id = target_agent_id  # [S] object
        self.dt_s = dt_s
        self.source = source

    def __len__(self) -> int:
        return len(self.sample_id)

    @property
    def history_steps(self) -> int:
        return self.arrays["target_hist"].shape[1]

    @property
    def future_steps(self) -> int:
        return self.arrays["target_fut"].shape[1]

    def batch(self, idx: np.ndarray | torch.Tensor, device: torch.device | str = "cpu") -> AgentBatch:
        idx = torch.as_tensor(np.asarray(idx), dtype=torch.long)
        out = {k: torch.from_numpy(v)[idx] for k, v in self.arrays.items()}
        return AgentBatch(index=idx, **out).to(device)

    def subset(self, idx: np.ndarray) -> "SampleSet":
        """A new set holding the samples at `idx` (e.g. a slice of a part for a quick test)."""
        return SampleSet({k: v[idx] for k, v in self.arrays.items()}, self.sample_id[idx],
                         self.scene_id[idx], self.frame[idx], self.dt_s, self.source, self.target_agent_id[idx])

    def track_groups(self) -> np.ndarray:
        """[S] int64: one id per target track (scene, target agent), shared by its overlapping windows."""
        track = np.char.add(np.char.add(self.scene_id.astype(str), "\x00"), self.target_agent_id.astype(str))
        return np.unique(track, return_inverse=True)[1].astype(np.int64)

    @classmethod
    def from_part(cls, part_dir: Path, max_neighbors: int | None = None, max_lanes: int | None = None,
                  lanes: bool = True, sample_ids=None) -> "SampleSet":
        """Load `part_dir/agents.parquet` (and `lanes.parquet` where present, unless `lanes` is False);
        with `sample_ids`, only those samples (in file order), so a few samples cost little to pad."""
        part_dir = Path(part_dir)
        path = part_dir / AGENTS if part_dir.is_dir() else part_dir
        table = read_checked(path, "agents", AGENT_COLUMNS)
        if sample_ids is not None:
            want = pa.array(sorted({str(i) for i in sample_ids}), pa.string())
            table = table.filter(pc.is_in(table.column("sample_id"), value_set=want))
        lanes_path = path.with_name(LANES)
        if lanes and not lanes_path.is_file() and lanes_listed(path):
            raise AmdInputError(lanes_path, "missing, but manifest.json lists lanes for this part "
                                            "(re-run `amd preprocess`, or restore the file)")
        lane_table = read_checked(lanes_path, "lanes", LANE_COLUMNS) if lanes and lanes_path.is_file() else None
        return cls.from_tables(table, lane_table, path, max_neighbors, max_lanes)

    @classmethod
    def from_tables(cls, table: pa.Table, lane_table: pa.Table | None, source: Path,
                    max_neighbors: int | None = None, max_lanes: int | None = None) -> "SampleSet":
        """The samples of an agents table (and lanes table) in memory, as `amd preprocess` or a raw scene makes
        them; `source` names them in messages."""
        path = Path(source)
        arrays, ids, scenes, frames, agents = _agent_arrays(table, path, max_neighbors)
        if lane_table is not None:
            arrays.update(_lane_arrays(lane_table, ids, arrays["origin"], arrays["rotation"], max_lanes,
                                       path.with_name(LANES)))
        else:
            s = len(ids)
            arrays.update(lane_nodes=np.zeros((s, 1, 1, 2), np.float32), lane_node_mask=np.zeros((s, 1, 1), bool),
                          lane_mask=np.zeros((s, 1), bool), lane_adj=np.zeros((s, 1, 1), bool),
                          lane_type=np.zeros((s, 1), np.int64))
        return cls(arrays, ids, scenes, frames, float(table_metadata(table)["dt_s"]), path, agents)


def _agent_arrays(table: pa.Table, path: Path, max_neighbors: int | None):
    meta = table_metadata(table)
    t_h, t_f = int(meta["history_steps"]), int(meta["future_steps"])
    if table.num_rows == 0:
        raise AmdInputError(path, "has no rows (an empty part)")
    sid = string_column(table, "sample_id")
    is_target = table.column("is_target").to_numpy(zero_copy_only=False).astype(bool)
    refuse_duplicates(sid[is_target], path)
    starts = np.flatnonzero(np.r_[True, sid[1:] != sid[:-1]])              # [S] first row of each sample
    if not is_target[starts].all() or is_target.sum() != len(starts):
        raise AmdInputError(path, "each sample must be contiguous rows with exactly one target row, first")
    counts = np.diff(np.r_[starts, len(sid)])                                 # [S]
    row_sample = np.repeat(np.arange(len(starts)), counts)                    # [R]
    rank = np.arange(len(sid)) - starts[row_sample]                           # [R], 0 = target
    origin = np.stack([table.column("origin_x").to_numpy(), table.column("origin_y").to_numpy()], -1)
    rotation = table.column("rotation").to_numpy()
    hist = np.stack([fixed_to_numpy(table.column("hist_x"), t_h), fixed_to_numpy(table.column("hist_y"), t_h)], -1)
    fut = np.stack([fixed_to_numpy(table.column("fut_x"), t_f), fixed_to_numpy(table.column("fut_y"), t_f)], -1)
    hmask = fixed_to_numpy(table.column("hist_mask"), t_h, bool)
    fmask = fixed_to_numpy(table.column("fut_mask"), t_f, bool)
    hist_l = np.where(hmask[..., None], to_local(hist, origin[:, None], rotation[:, None]), 0.0).astype(np.float32)
    fut_l = np.where(fmask[..., None], to_local(fut, origin[:, None], rotation[:, None]), 0.0).astype(np.float32)
    atype = vocab_index(string_column(table, "agent_type"), AGENT_TYPES)
    size = np.stack([table.column(c).to_numpy(zero_copy_only=False) for c in ("length", "width")], -1)
    size = np.asarray(size, np.float32)                                       # [R, 2], NaN = unknown
    refuse_non_finite(path, sid, ("hist_x/hist_y", hist, hmask), ("fut_x/fut_y", fut, fmask),
                      ("origin_x/origin_y", origin, None), ("rotation", rotation, None),
                      ("length/width", np.where(np.isnan(size), 0.0, size), None))

    n = max(int(counts.max()) - 1, 1) if max_neighbors is None else max_neighbors
    s = len(starts)
    t, nb = rank == 0, (rank > 0) & (rank <= n)
    nbr_hist = np.zeros((s, n, t_h, 2), np.float32)
    nbr_hmask = np.zeros((s, n, t_h), bool)
    nbr_mask = np.zeros((s, n), bool)
    nbr_type = np.zeros((s, n), np.int64)
    nbr_size = np.full((s, n, 2), np.nan, np.float32)
    si, ni = row_sample[nb], rank[nb] - 1
    nbr_hist[si, ni], nbr_hmask[si, ni], nbr_mask[si, ni] = hist_l[nb], hmask[nb], True
    nbr_type[si, ni], nbr_size[si, ni] = atype[nb], size[nb]
    arrays = dict(target_hist=hist_l[t], target_hist_mask=hmask[t], target_fut=fut_l[t], target_fut_mask=fmask[t],
                  target_type=atype[t], target_size=size[t], nbr_hist=nbr_hist, nbr_hist_mask=nbr_hmask,
                  nbr_mask=nbr_mask, nbr_type=nbr_type, nbr_size=nbr_size, origin=origin[t], rotation=rotation[t])
    return (arrays, sid[starts], string_column(table, "scene_id")[starts], table.column("frame").to_numpy()[starts],
            string_column(table, "agent_id")[starts])


def _lane_arrays(table: pa.Table, ids: np.ndarray, origin: np.ndarray, rotation: np.ndarray,
                 max_lanes: int | None, path: Path) -> dict[str, np.ndarray]:
    p = int(table_metadata(table)["nodes_per_lane"])
    s = len(ids)
    rows, known = positions(ids, string_column(table, "sample_id"))  # a scene file keeps only its own lanes
    if table.num_rows and not known.any():
        raise AmdInputError(path, f"holds no lane of the {s} samples beside it (e.g. {ids[0]!r}); "
                                  "is it the lanes file of another part?")
    table = table.filter(pa.array(known))
    si = rows[known]                                                          # [Q] sample of each lane row
    li = table.column("lane_index").to_numpy().astype(np.int64)               # [Q]
    n_l = max(int(li.max()) + 1 if len(li) else 1, 1) if max_lanes is None else max_lanes
    keep = li < n_l
    nodes = np.stack([fixed_to_numpy(table.column("node_x"), p), fixed_to_numpy(table.column("node_y"), p)], -1)
    nmask = fixed_to_numpy(table.column("node_mask"), p, bool)
    refuse_non_finite(path, string_column(table, "sample_id"), ("node_x/node_y", nodes, nmask))
    nodes = to_local(nodes, origin[si][:, None], rotation[si][:, None])       # [Q, P, 2] target frame
    nodes = np.where(nmask[..., None], nodes, 0.0).astype(np.float32)
    lane_nodes = np.zeros((s, n_l, p, 2), np.float32)
    lane_node_mask = np.zeros((s, n_l, p), bool)
    lane_mask = np.zeros((s, n_l), bool)
    lane_type = np.zeros((s, n_l), np.int64)
    lane_nodes[si[keep], li[keep]] = nodes[keep]
    lane_node_mask[si[keep], li[keep]] = nmask[keep]
    lane_mask[si[keep], li[keep]] = True
    lane_type[si[keep], li[keep]] = vocab_index(string_column(table, "lane_type"), LANE_TYPES)[keep]
    adj = table.column("adjacent").combine_chunks()
    offsets = adj.offsets.to_numpy()
    values = adj.values.to_numpy().astype(np.int64)
    row = np.repeat(np.arange(len(li)), np.diff(offsets))                    # [E] owning lane row
    ok = keep[row] & (values < n_l)
    lane_adj = np.zeros((s, n_l, n_l), bool)
    lane_adj[si[row[ok]], li[row[ok]], values[ok]] = True
    return dict(lane_nodes=lane_nodes, lane_node_mask=lane_node_mask, lane_mask=lane_mask,
                lane_adj=lane_adj, lane_type=lane_type)


def refuse_duplicates(target_ids: np.ndarray, path: Path) -> None:
    """Refuse a table in which two samples share a sample_id (every later stage keys on it)."""
    uniq, counts = np.unique(np.asarray(target_ids).astype(str), return_counts=True)
    if (counts > 1).any():
        raise AmdInputError(path, f"sample_id {uniq[counts > 1][0]!r} appears {counts[counts > 1][0]} times "
                                  f"({int((counts > 1).sum())} duplicated ids); sample ids must be unique")


def refuse_non_finite(path: Path, row_ids: np.ndarray, *columns: tuple[str, np.ndarray, np.ndarray | None]) -> None:
    """Refuse NaN/inf in (name, values [R, ...], valid mask [R, ...] or None) at valid entries, naming the row."""
    for name, values, mask in columns:
        bad = ~np.isfinite(values)
        if mask is not None:
            bad &= mask.reshape(mask.shape + (1,) * (bad.ndim - mask.ndim))
        rows = bad.reshape(len(bad), -1).any(1)
        if rows.any():
            raise AmdInputError(path, f"{name} holds NaN or inf in {int(rows.sum())} rows (first: sample "
                                      f"{row_ids[np.argmax(rows)]!r}); re-run the stage that wrote it")


def sample_limits(max_neighbors: int, max_lanes: int) -> dict[str, int | None]:
    """SampleSet.from_part's max_neighbors / max_lanes from a run's data config (-1 = as many as the data has)."""
    return {"max_neighbors": None if max_neighbors < 0 else max_neighbors,
            "max_lanes": None if max_lanes < 0 else max_lanes}
