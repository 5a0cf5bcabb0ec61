"""The data contract, defined once: columns and metadata of agents.parquet and lanes.parquet.

agents.parquet: one row per (sample, agent), the rows of a sample contiguous, target row first.
lanes.parquet: one row per (sample, lane polyline) near the target. Coordinates are global (metres,
float64); each row carries its sample's target frame (`origin_x`, `origin_y`, `rotation`), see
`amdcli.data.frames`. Invalid steps hold 0.0 and a False mask. docs/data-format.md documents it.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from amdcli.data.frames import headings_from_motion
from amdcli.errors import AmdInputError

SCHEMA_VERSION = 1
METADATA_KEY = b"amdcli"

# Vocabularies: the index of a name is the integer the model sees.
AGENT_TYPES = ("unknown", "pedestrian", "car", "truck", "bus", "emergency", "construction",
               "bicycle", "motorcycle", "vehicle")
LANE_TYPES = ("unknown", "lane_centerline", "lane_connector", "lane_divider", "road_divider",
              "drivable_boundary")

AGENT_COLUMNS = ("sample_id", "scene_id", "frame", "agent_id", "is_target", "agent_type",
                 "hist_x", "hist_y", "hist_mask", "hist_heading", "fut_x", "fut_y", "fut_mask",
                 "length", "width", "origin_x", "origin_y", "rotation")
LANE_COLUMNS = ("sample_id", "lane_index", "lane_type", "node_x", "node_y", "node_mask", "adjacent")


@dataclass
class AgentRows:
    """Dense arrays that every raw adapter fills, R rows in the global frame (see module docstring)."""

    sample_id: np.ndarray     # [R] str
    scene_id: np.ndarray      # [R] str
    frame: np.ndarray         # [R] int64, the current (last observed) frame id of the source
    agent_id: np.ndarray      # [R] str
    is_target: np.ndarray     # [R] bool
    agent_type: np.ndarray    # [R] str, one of AGENT_TYPES
    hist_xy: np.ndarray       # [R, T_h, 2] float64, oldest first, last = current frame
    hist_mask: np.ndarray     # [R, T_h] bool
    fut_xy: np.ndarray        # [R, T_f, 2] float64
    fut_mask: np.ndarray      # [R, T_f] bool
    origin: np.ndarray        # [R, 2] float64, the sample's target frame origin
    rotation: np.ndarray      # [R] float64, the sample's target frame heading (rad)
    hist_heading: np.ndarray | None = None  # [R, T_h] float64 yaw; None: derived from motion on write
    length: np.ndarray | None = None        # [R] float64 metres, NaN where unknown
    width: np.ndarray | None = None         # [R] float64 metres, NaN where unknown


@dataclass
class LaneRows:
    """Q lane polylines of P nodes each, in the global frame, with lane-to-lane adjacency."""

    sample_id: np.ndarray     # [Q] str
    lane_index: np.ndarray    # [Q] int32, 0..L_s-1 within each sample
    lane_type: np.ndarray     # [Q] str, one of LANE_TYPES
    node_xy: np.ndarray       # [Q, P, 2] float64
    node_mask: np.ndarray     # [Q, P] bool
    adj_offsets: np.ndarray   # [Q+1] int64: row q's adjacent lane indices are adj_values[o[q]:o[q+1]]
    adj_values: np.ndarray    # [E] int32


def _fixed(values: np.ndarray, width: int, dtype: pa.DataType) -> pa.FixedSizeListArray:
    return pa.FixedSizeListArray.from_arrays(pa.array(np.ascontiguousarray(values).reshape(-1), dtype), width)


def _strings(values: np.ndarray) -> pa.Array:
    """A string column from an object or unicode array, without an intermediate numpy copy."""
    return pa.array(values if values.dtype == object else values.astype(object), pa.string())


def _metadata(kind: str, stage: str, extra: dict) -> dict[bytes, bytes]:
    meta = {"kind": kind, "stage": stage, "schema_version": SCHEMA_VERSION, **extra}
    return {METADATA_KEY: json.dumps(meta).encode()}


def _nullable(values: np.ndarray | None, n: int) -> pa.Array:
    if values is None:
        return pa.nulls(n, pa.float64())
    values = np.asarray(values, np.float64)
    return pa.array(values, pa.float64(), mask=~np.isfinite(values))


def agents_table(rows: AgentRows, dt_s: float) -> pa.Table:
    """Build the agents.parquet table (with its metadata) from dense arrays."""
    n, t_h = rows.hist_mask.shape
    t_f = rows.fut_mask.shape[1]
    annotated = rows.hist_heading is not None
    raw_heading = rows.hist_heading if annotated else headings_from_motion(rows.hist_xy, rows.hist_mask)
    heading = _fixed(np.where(rows.hist_mask, raw_heading, 0.0), t_h, pa.float64())
    hist = np.where(rows.hist_mask[..., None], rows.hist_xy, 0.0)
    fut = np.where(rows.fut_mask[..., None], rows.fut_xy, 0.0)
    cols = {
        "sample_id": _strings(rows.sample_id),
        "scene_id": _strings(rows.scene_id).dictionary_encode(),
        "frame": pa.array(rows.frame, pa.int64()),
        "agent_id": _strings(rows.agent_id),
        "is_target": pa.array(rows.is_target, pa.bool_()),
        "agent_type": _strings(rows.agent_type).dictionary_encode(),
        "hist_x": _fixed(hist[..., 0], t_h, pa.float64()),
        "hist_y": _fixed(hist[..., 1], t_h, pa.float64()),
        "hist_mask": _fixed(rows.hist_mask, t_h, pa.bool_()),
        "hist_heading": heading,
        "fut_x": _fixed(fut[..., 0], t_f, pa.float64()),
        "fut_y": _fixed(fut[..., 1], t_f, pa.float64()),
        "fut_mask": _fixed(rows.fut_mask, t_f, pa.bool_()),
        "length": _nullable(rows.length, n),
        "width": _nullable(rows.width, n),
        "origin_x": pa.array(rows.origin[:, 0], pa.float64()),
        "origin_y": pa.array(rows.origin[:, 1], pa.float64()),
        "rotation": pa.array(rows.rotation, pa.float64()),
    }
    extra = {"history_steps": t_h, "future_steps": t_f, "dt_s": dt_s,
             "heading": "annotated" if annotated else "from_motion"}
    return pa.table(cols).replace_schema_metadata(_metadata("agents", "preprocess", extra))


def lanes_table(rows: LaneRows) -> pa.Table:
    """Build the lanes.parquet table from dense arrays."""
    p = rows.node_mask.shape[1]
    xy = np.where(rows.node_mask[..., None], rows.node_xy, 0.0)
    adjacent = pa.ListArray.from_arrays(pa.array(rows.adj_offsets, pa.int32()),
                                        pa.array(rows.adj_values, pa.int32()))
    cols = {
        "sample_id": _strings(rows.sample_id),
        "lane_index": pa.array(rows.lane_index, pa.int32()),
        "lane_type": _strings(rows.lane_type).dictionary_encode(),
        "node_x": _fixed(xy[..., 0], p, pa.float64()),
        "node_y": _fixed(xy[..., 1], p, pa.float64()),
        "node_mask": _fixed(rows.node_mask, p, pa.bool_()),
        "adjacent": adjacent,
    }
    return pa.table(cols).replace_schema_metadata(_metadata("lanes", "preprocess", {"nodes_per_lane": p}))


def table_metadata(table_or_schema: pa.Table | pa.Schema) -> dict:
    meta = (table_or_schema.schema if isinstance(table_or_schema, pa.Table) else table_or_schema).metadata or {}
    raw = meta.get(METADATA_KEY)
    return json.loads(raw) if raw else {}


# Metadata keys each kind must carry, and {column: metadata key giving its list width}.
REQUIRED_METADATA = {"agents": ("history_steps", "future_steps", "dt_s"), "lanes": ("nodes_per_lane",),
                     "predictions": ("future_steps",)}
LIST_WIDTHS = {"agents": {**{c: "history_steps" for c in ("hist_x", "hist_y", "hist_mask", "hist_heading")},
                          **{c: "future_steps" for c in ("fut_x", "fut_y", "fut_mask")}},
               "lanes": {c: "nodes_per_lane" for c in ("node_x", "node_y", "node_mask")},
               "predictions": {c: "future_steps" for c in ("pred_x", "pred_y", "local_x", "local_y",
                                                           "scale_x", "scale_y")}}


def _check_layout(path: Path, kind: str, meta: dict, schema: pa.Schema) -> None:
    """Refuse metadata without the keys of its kind, or list columns whose width disagrees with it."""
    missing = [k for k in REQUIRED_METADATA.get(kind, ()) if k not in meta]
    if missing:
        raise AmdInputError(path, f"amdcli metadata lacks {', '.join(missing)}; re-run the stage that wrote it")
    for col, key in LIST_WIDTHS.get(kind, {}).items():
        if col not in schema.names:
            continue
        field = schema.field(col)
        try:
            width = int(meta[key])
        except (TypeError, ValueError):
            raise AmdInputError(path, f"metadata {key}={meta[key]!r} is not an integer") from None
        if not pa.types.is_fixed_size_list(field.type) or field.type.list_size != width:
            raise AmdInputError(path, f"column {col} is {field.type}, but the metadata says {key}={width}")
def with_metadata(table: pa.Table, kind: str, stage: str, **extra) -> pa.Table:
    """Stamp a table of any later stage (tails, predictions, clusters) with its kind and schema version."""
    return table.replace_schema_metadata(_metadata(kind, stage, extra))


def read_checked(path: Path, kind: str, columns: tuple[str, ...] = ()) -> pa.Table:
    """Read a Parquet file of ours, refusing a missing file, a foreign file, another kind or version."""
    path = Path(path)
    if not path.is_file():
        raise AmdInputError(path, f"file not found (expected a {kind}.parquet written by amdcli)")
    try:
        schema = pq.read_schema(path)
    except Exception as exc:  # pyarrow raises several types for a non-Parquet file
        raise AmdInputError(path, f"not a Parquet file ({type(exc).__name__})") from None
    try:
        meta = table_metadata(schema)
    except ValueError:
        raise AmdInputError(path, "amdcli metadata is not valid JSON") from None
    if not isinstance(meta, dict):
        raise AmdInputError(path, "amdcli metadata is not a JSON object")
    if not meta:
        raise AmdInputError(path, f"not an amdcli {kind} table (no amdcli metadata)")
    if meta.get("kind") != kind:
        raise AmdInputError(path, f"is a '{meta.get('kind')}' table from stage '{meta.get('stage')}', "
                                  f"expected '{kind}'")
    version = meta.get("schema_version")
    if type(version) is not int or version != SCHEMA_VERSION:
        raise AmdInputError(path, f"schema version {version!r} is not supported "
                                  f"(this amdcli reads version {SCHEMA_VERSION}); re-run the stage that wrote it")
    missing = [c for c in columns if c not in schema.names]
    if missing:
        raise AmdInputError(path, f"missing columns: {', '.join(missing)}")
    _check_layout(path, kind, meta, schema)
    try:
        return pq.read_table(path)
    except Exception as exc:  # corrupt pages behind a valid footer: OSError, ArrowInvalid, ...
        raise AmdInputError(path, f"unreadable Parquet content ({type(exc).__name__}: "
                                  f"{str(exc).splitlines()[0] if str(exc) else 'no detail'})") from None


def fixed_to_numpy(col: pa.ChunkedArray | pa.Array, width: int, dtype=np.float64) -> np.ndarray:
    """A fixed-size-list column -> [N, width] numpy array (nulls -> 0)."""
    arr = col.combine_chunks() if isinstance(col, pa.ChunkedArray) else col
    if arr.null_count == len(arr):
        return np.zeros((len(arr), width), dtype)
    if arr.null_count:
        arr = arr.fill_null(pa.scalar([0] * width, arr.type))
    return arr.flatten().to_numpy(zero_copy_only=False).astype(dtype, copy=False).reshape(-1, width)


def string_column(table: pa.Table, name: str) -> np.ndarray:
    """A (possibly dictionary-encoded) string column -> numpy object array."""
    col = table.column(name).combine_chunks()
    if pa.types.is_dictionary(col.type):
        col = col.cast(pa.string())
    return np.asarray(col.to_numpy(zero_copy_only=False), dtype=object)


def vocab_index(names: np.ndarray, vocab: tuple[str, ...]) -> np.ndarray:
    """Map names to their index in `vocab` (0 = unknown for names not in it)."""
    lookup = {n: i for i, n in enumerate(vocab)}
    uniq, inv = np.unique(names.astype(str), return_inverse=True)
    return np.array([lookup.get(u, 0) for u in uniq], np.int64)[inv]
