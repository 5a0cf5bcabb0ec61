"""Raw tracks in: a Parquet or CSV file of one row per (time, agent) -> the internal agents rows `amd predict` runs on.

Columns: `timestamp` (seconds) or `frame` (with --fps), `agent_id`, `x`, `y` (metres); optional `agent_type`
(pedestrian / vehicle / cyclist, or any name of schema.AGENT_TYPES), `heading` (rad), `length`, `width` (m).

Windowing, as the data sets': the model's history grid ends at the file's last time stamp and steps back by the
model's dt_s (the input is linearly interpolated onto it where its rate differs; an input coarser than the
model's step is refused). A target is every agent present at the last time stamp and observed at every step
of the grid; its frame is the data sets' (origin = current position, rotation = current heading, annotated or
from motion). Neighbours: the other agents observed in the history, the nearest `max_neighbors` at their last
observed step (ETH/UCY, Social-GAN); with `current_only` (nuScenes) only those present at the current step
within `radius_m`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.csv as pcsv
import pyarrow.parquet as pq

from amdcli.data.frames import heading_from_track, headings_from_motion
from amdcli.data.schema import AGENT_TYPES, AgentRows, table_metadata
from amdcli.errors import AmdInputError

TRACK_TYPES = {"pedestrian": "pedestrian", "vehicle": "car", "cyclist": "bicycle", **{t: t for t in AGENT_TYPES}}
VEHICLE_TYPES = frozenset(("car", "truck", "bus", "emergency", "construction", "motorcycle", "vehicle"))
STEP_TOLERANCE = 0.1        # share of a time step within which two time stamps are the same instant (logs jitter)


@dataclass
class SceneWindow:
    """The model's window: steps, time step, neighbour rule (see module docstring)."""

    history_steps: int
    future_steps: int
    dt_s: float
    max_neighbors: int
    current_only: bool = False
    radius_m: float = np.inf


def _dataset_windows() -> dict[str, SceneWindow]:
    """dataset -> its window and neighbour rule: the defaults `amd preprocess` windows the data sets with."""
    from amdcli.preprocess.eth_ucy import ETH_UCY_DT_S, EthUcyConfig
    from amdcli.preprocess.nuscenes_config import DT_S, NuScenesConfig

    eth, nus = EthUcyConfig(), NuScenesConfig()
    return {"eth-ucy": SceneWindow(eth.history_steps, eth.future_steps, ETH_UCY_DT_S, eth.max_neighbors),
            "nuscenes": SceneWindow(nus.history_steps, nus.future_steps, DT_S, nus.max_neighbors, current_only=True,
                                    radius_m=nus.neighbor_radius_m)}


DATASET_WINDOWS = _dataset_windows()


@dataclass
class RawTracks:
    """A track file as rows sorted by (agent, time)."""

    source: Path
    time_s: np.ndarray              # [R] float64
    agent: np.ndarray               # [R] int64, index into agent_names
    agent_names: np.ndarray         # [A] object
    xy: np.ndarray                  # [R, 2] float64
    agent_type: np.ndarray          # [A] object, internal names (AGENT_TYPES), from each agent's last row
    heading: np.ndarray | None      # [R] float64 rad
    size: np.ndarray                # [A, 2] (length, width) metres, NaN where unknown
    frame: np.ndarray | None        # [R] int64 where the file gave frames
    notes: list[str] = field(default_factory=list)   # what was repaired on reading, one line each

    @property
    def dataset(self) -> str:
        """The data set whose models suit these agents: nuScenes where vehicles are most, else ETH/UCY."""
        vehicles = np.isin(self.agent_type.astype(str), list(VEHICLE_TYPES)).mean()
        return "nuscenes" if vehicles > 0.5 else "eth-ucy"

    @property
    def step_s(self) -> float:
        """The input's time step: the median gap between an agent's consecutive time stamps."""
        same = self.agent[1:] == self.agent[:-1]
        gaps = np.diff(self.time_s)[same]
        if not len(gaps):
            raise AmdInputError(self.source, "needs at least two time stamps of one agent")
        return float(np.median(gaps))


def is_raw_tracks(path: Path) -> bool:
    """A CSV, or a Parquet file that is not an amdcli table (an agents.parquet goes the part way, and a table
    of another stage is refused there)."""
    path = Path(path)
    if path.is_dir() or path.suffix.lower() not in (".csv", ".parquet", ".pq"):
        return False
    if path.suffix.lower() == ".csv":
        return True
    try:
        return not table_metadata(pq.read_schema(path))
    except Exception:  # pyarrow raises several types for a non-Parquet file; read_tracks reports it
        return True


def _read_table(path: Path) -> pa.Table:
    if not path.is_file():
        raise AmdInputError(path, "file not found")
    try:
        if path.suffix.lower() == ".csv":   # ids as the text the file holds: 001 stays 001, 1 and 01 are two agents
            return pcsv.read_csv(path, convert_options=pcsv.ConvertOptions(column_types={"agent_id": pa.string()}))
        return pq.read_table(path)
    except (pa.ArrowInvalid, OSError) as exc:
        raise AmdInputError(path, f"cannot be read as {'CSV' if path.suffix.lower() == '.csv' else 'Parquet'} "
                                  f"({str(exc).splitlines()[0][:120]})") from None


def _floats(table: pa.Table, name: str, path: Path) -> np.ndarray:
    column = table.column(name)
    try:
        if pa.types.is_integer(column.type):          # e.g. nanosecond stamps: beyond 2^53, not exact in float64
            column = column.cast(pa.float64(), safe=False)
        values = column.cast(pa.float64()).to_numpy(zero_copy_only=False)
    except (pa.ArrowInvalid, pa.ArrowNotImplementedError):
        raise AmdInputError(path, f"column '{name}' is not numeric") from None
    return np.asarray(values, np.float64)


def read_tracks(path: Path, fps: float | None = None) -> RawTracks:
    """Read and check a track file (see module docstring); rows come back sorted by (agent, time)."""
    path = Path(path)
    return tracks_from_table(_read_table(path), path, fps)


def tracks_from_table(table: pa.Table, path: Path, fps: float | None = None) -> RawTracks:
    """Check a table of raw tracks (see module docstring; `path` names it in messages); rows sorted by
    (agent, time)."""
    path = Path(path)
    names = set(table.column_names)
    missing = [c for c in ("agent_id", "x", "y") if c not in names]
    if "timestamp" not in names and "frame" not in names:
        missing.append("timestamp (or frame with --fps)")
    if missing:
        raise AmdInputError(path, f"missing columns: {', '.join(missing)} (one row per (time, agent): timestamp "
                                  "or frame, agent_id, x, y; optional agent_type, heading, length, width)")
    if table.num_rows < 2:
        raise AmdInputError(path, "has fewer than two rows")
    frame = None
    if fps is not None and not (np.isfinite(fps) and fps > 0):
        raise AmdInputError(path, f"--fps must be a positive number of frames per second, got {fps:g}")
    if "timestamp" in names:
        if fps is not None:
            raise AmdInputError(path, "has timestamps (seconds); --fps is only for a file with frames")
        time_s = _floats(table, "timestamp", path)
    else:
        if fps is None:
            raise AmdInputError(path, "has frames but no timestamps: give the frame rate with --fps")
        frame = _floats(table, "frame", path)
        time_s = frame / fps
    xy = np.stack([_floats(table, "x", path), _floats(table, "y", path)], -1)
    if not (np.isfinite(time_s).all() and np.isfinite(xy).all()):
        raise AmdInputError(path, "has empty or non-finite timestamp/frame, x or y values")
    ids = table.column("agent_id").cast(pa.string())
    if ids.null_count:
        raise AmdInputError(path, "has rows without an agent_id")
    agent_names, agent = np.unique(np.asarray(ids.to_numpy(zero_copy_only=False), object), return_inverse=True)
    order = np.lexsort((time_s, agent))
    agent, time_s, xy = agent[order], time_s[order], xy[order]
    step = np.diff(time_s)[agent[1:] == agent[:-1]]
    if (step <= 0).any():
        raise AmdInputError(path, "an agent has two rows at the same time stamp")
    last = np.r_[np.flatnonzero(agent[1:] != agent[:-1]), len(agent) - 1]      # [A] each agent's last row
    kinds = _agent_types(table, path, order)[last]
    size = np.full((len(agent_names), 2), np.nan)
    for j, col in enumerate(("length", "width")):
        if col in names:
            size[:, j] = _floats(table, col, path)[order][last]
    heading = _floats(table, "heading", path)[order] if "heading" in names else None
    notes = []
    if heading is not None and not np.isfinite(heading).all():
        bad = ~np.isfinite(heading)
        who = agent_names[np.unique(agent[bad])].astype(str)
        notes.append(f"{int(bad.sum())} rows without a heading (agents {_first(who)}): those steps take the "
                     "direction of motion")
    return RawTracks(path, time_s, agent.astype(np.int64), agent_names, xy, kinds, heading, size,
                     None if frame is None else frame[order].astype(np.int64), notes)


def _first(names, n: int = 5) -> str:
    """'a, b, c' or 'a, b, c, ... (12 in all)'."""
    names = list(names)
    return ", ".join(names[:n]) + (f", ... ({len(names)} in all)" if len(names) > n else "")


def _agent_types(table: pa.Table, path: Path, order: np.ndarray) -> np.ndarray:
    if "agent_type" not in table.column_names:
        return np.full(table.num_rows, "pedestrian", object)
    raw = pc.utf8_lower(table.column("agent_type").cast(pa.string())).fill_null("unknown")
    values = np.asarray(raw.to_numpy(zero_copy_only=False), object)[order]
    uniq, inv = np.unique(values.astype(str), return_inverse=True)
    unknown = [u for u in uniq if u not in TRACK_TYPES]
    if unknown:
        raise AmdInputError(path, f"unknown agent_type {', '.join(unknown[:3])} (use pedestrian, vehicle, cyclist "
                                  f"or one of {', '.join(AGENT_TYPES)})")
    return np.array([TRACK_TYPES[u] for u in uniq], object)[inv]


def resample(tracks: RawTracks, grid_s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Every agent's position (and heading) at the times `grid_s` [T]: ([A, T, 2], mask [A, T], heading [A, T]).

    A grid time is an exact time stamp of the agent (within STEP_TOLERANCE of a step) or lies between two
    consecutive ones at most 1.5 input steps apart (linear interpolation; heading through sin/cos)."""
    step = tracks.step_s
    eps = STEP_TOLERANCE * step
    t0 = tracks.time_s.min()
    span = tracks.time_s.max() - t0 + 1.0
    key = (tracks.time_s - t0) + tracks.agent * span                          # [R] increasing
    a = np.arange(len(tracks.agent_names))
    query = (grid_s - t0)[None, :] + a[:, None] * span                       # [A, T]
    right = np.searchsorted(key, query - eps)                                 # first row at or after
    r = np.minimum(right, len(key) - 1)
    l = np.maximum(right - 1, 0)
    exact = (right < len(key)) & (tracks.agent[r] == a[:, None]) & (np.abs(key[r] - query) <= eps)
    between = ((right > 0) & (right < len(key)) & (tracks.agent[l] == a[:, None]) & (tracks.agent[r] == a[:, None])
               & (key[r] - key[l] <= 1.5 * step + eps))
    w = np.where(exact, 1.0, np.clip((query - key[l]) / np.maximum(key[r] - key[l], eps), 0.0, 1.0))
    w = np.where(exact | between, w, 0.0)[..., None]                          # [A, T, 1]
    xy = (1.0 - w) * tracks.xy[l] + w * tracks.xy[r]                          # [A, T, 2]
    mask = exact | between
    heading = None
    if tracks.heading is not None:
        cs = lambda f: (1.0 - w[..., 0]) * f(tracks.heading[l]) + w[..., 0] * f(tracks.heading[r])  # noqa: E731
        heading = np.arctan2(cs(np.sin), cs(np.cos))                          # [A, T]
    return np.where(mask[..., None], xy, 0.0), mask, heading


def scene_rows(tracks: RawTracks, window: SceneWindow, scene: str) -> tuple[AgentRows, float]:
    """The samples of every agent predictable at the last time stamp, as agents rows; and that time (s)."""
    step = tracks.step_s
    if step > window.dt_s * (1.0 + STEP_TOLERANCE):
        raise AmdInputError(tracks.source, f"is sampled every {step:g} s, coarser than the model's {window.dt_s:g} s "
                                           f"step: it cannot be resampled (give tracks at {1 / window.dt_s:g} Hz "
                                           f"or faster){_unit_hint(step, window.dt_s)}")
    t_h = window.history_steps
    now = float(tracks.time_s.max())
    grid = now - window.dt_s * np.arange(t_h - 1, -1, -1)                     # [T_h] oldest first
    xy, mask, heading = resample(tracks, grid)                                # [A, T_h, 2], [A, T_h]
    targets = np.flatnonzero(mask.all(1))                                     # [S]
    if not len(targets):
        observed = mask[:, -1] * np.cumprod(mask[:, ::-1], 1).sum(1)          # steps back from now, unbroken
        raise AmdInputError(tracks.source, f"no agent present at the last time stamp ({now:g} s) has "
                                           f"{t_h} observed steps of {window.dt_s:g} s ({t_h * window.dt_s:g} s "
                                           f"of history); the longest has {int(observed.max())}")
    dropped = _dropped(tracks, mask, now, t_h, window.dt_s)
    if dropped:
        tracks.notes.append(dropped)
    tgt, nbr = _neighbours(xy, mask, targets, window)                         # [M] pairs, nearest first
    counts = np.bincount(tgt, minlength=len(targets)) + 1                     # [S] rows per sample
    row_sample = np.repeat(np.arange(len(targets)), counts)                   # [R]
    row_agent = np.empty(len(row_sample), np.int64)
    first = np.cumsum(counts) - counts
    row_agent[first] = targets
    rank = np.arange(len(tgt)) - (np.cumsum(counts - 1) - (counts - 1))[tgt]
    row_agent[first[tgt] + 1 + rank] = nbr
    hist, hmask = xy[row_agent], mask[row_agent]
    if heading is not None:                                                   # missing headings: from motion
        heading = np.where(np.isfinite(heading), heading, headings_from_motion(xy, mask))
        rot = heading[targets, -1]
    else:
        rot = heading_from_track(xy[targets], mask[targets])
    names = tracks.agent_names.astype(str)
    frame_now = int(tracks.frame.max()) if tracks.frame is not None else int(round(now * 1000))
    sample_id = np.char.add(f"{scene}/{now:g}/", names[targets]).astype(object)
    n, t_f = len(row_agent), window.future_steps
    rows = AgentRows(sample_id=sample_id[row_sample], scene_id=np.full(n, scene, object),
                     frame=np.full(n, frame_now, np.int64), agent_id=names[row_agent].astype(object),
                     is_target=np.isin(np.arange(n), first), agent_type=tracks.agent_type[row_agent],
                     hist_xy=hist, hist_mask=hmask, fut_xy=np.zeros((n, t_f, 2)), fut_mask=np.zeros((n, t_f), bool),
                     origin=xy[targets, -1][row_sample], rotation=rot[row_sample],
                     hist_heading=None if heading is None else np.where(hmask, heading[row_agent], 0.0),
                     length=tracks.size[row_agent, 0], width=tracks.size[row_agent, 1])
    return rows, now


def _unit_hint(step: float, dt_s: float) -> str:
    """'; timestamps look like milliseconds ...' where the step is a power of 1000 times a plausible one."""
    for unit, factor in (("milliseconds", 1e3), ("microseconds", 1e6), ("nanoseconds", 1e9)):
        if 0.01 <= step / factor <= 10 * dt_s:
            return f"; the timestamps look like {unit}: give seconds (divide by {factor:g})"
    return ""


def _dropped(tracks: RawTracks, mask: np.ndarray, now: float, t_h: int, dt_s: float) -> str | None:
    """One line naming the agents that are not predicted, with why; None where every agent is."""
    present = mask[:, -1]
    unbroken = np.cumprod(mask[:, ::-1], 1).sum(1)                           # [A] steps back from now
    names = tracks.agent_names.astype(str)
    gone, short = names[~present], names[present & (unbroken < t_h)]
    parts = []
    if len(gone):
        parts.append(f"{len(gone)} not present at the last time stamp {now:g} s ({_first(gone)})")
    if len(short):
        parts.append(f"{len(short)} without {t_h} unbroken steps of {dt_s:g} s of history ({_first(short)})")
    return ("not predicted: " + "; ".join(parts)) if parts else None


def _neighbours(xy: np.ndarray, mask: np.ndarray, targets: np.ndarray,
                window: SceneWindow) -> tuple[np.ndarray, np.ndarray]:
    """(target index in `targets`, neighbour agent) pairs, sorted by target then distance, capped per target."""
    t_h = mask.shape[1]
    observed = mask.any(1)                                                    # [A]
    last = t_h - 1 - np.argmax(mask[:, ::-1], axis=1)                         # [A] last observed step
    at_last = xy[np.arange(len(last)), last]                                  # [A, 2]
    d = xy[targets][:, last] - at_last[None]                                  # [S, A, 2] target at the same step
    dist = np.hypot(d[..., 0], d[..., 1])                                     # [S, A]
    ok = observed[None] & (np.arange(len(last))[None] != targets[:, None])
    if window.current_only:
        ok &= mask[None, :, -1] & (dist <= window.radius_m)
    dist = np.where(ok, dist, np.inf)
    order = np.argsort(dist, axis=1, kind="stable")[:, :window.max_neighbors]  # [S, N]
    keep = np.isfinite(np.take_along_axis(dist, order, axis=1))
    tgt = np.broadcast_to(np.arange(len(targets))[:, None], order.shape)
    return tgt[keep], order[keep]
