"""predictions.parquet: one row per (sample, mode), the hand-off from `amd predict` to `amd evaluate`.

Columns (docs/evaluate.md): `sample_id` str, `mode` int32 (0 = ranked first), `prob` float64 (the model's own
mode probability, sums to 1 per sample), `pred_x`/`pred_y` [T_f] global frame, `local_x`/`local_y` [T_f] target
frame, `scale_x`/`scale_y` [T_f] Laplace scales (metres); with the coverage or miss ranking also `rank_weight`
float64 (sums to 1), the weight that orders the modes (predict/mode_ranking.py). Modes are numbered in ranking
order: by `rank_weight` where the file has it, else by `prob`. Files of earlier versions held the ranking weight
in `prob` and the model's probability in `model_prob`; they are read as before.
Metadata kind="predictions", stage="predict", extras `model`, `future_steps`, `dt_s`, `checkpoint`, `ranking`,
`mirror`, `aggregate` (and `miss_cost_m`, `miss_radius_m` with the miss ranking).
Plain Parquet: pandas reads it without amdcli.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa

from amdcli.data.schema import fixed_to_numpy, read_checked, string_column, table_metadata, with_metadata
from amdcli.errors import AmdInputError

KIND = "predictions"
PREDICTION_COLUMNS = ("sample_id", "mode", "prob", "pred_x", "pred_y", "local_x", "local_y", "scale_x", "scale_y")
PROB_TOLERANCE = 1e-6


@dataclass
class Predictions:
    """A predictions file as dense arrays, modes in ranking order (`prob` non-increasing)."""

    sample_id: np.ndarray   # [S] object
    prob: np.ndarray        # [S, K] float64, what ranks the modes (the file's `rank_weight`, else its `prob`)
    xy: np.ndarray          # [S, K, T_f, 2] float64, global frame
    local: np.ndarray       # [S, K, T_f, 2] float64, target frame
    scale: np.ndarray       # [S, K, T_f, 2] float64, Laplace scales
    meta: dict
    model_prob: np.ndarray | None = None  # [S, K] the model's mode probabilities where a ranking weight orders them

    @property
    def mode_prob(self) -> np.ndarray:
        """[S, K] the model's own mode probabilities (`prob` where the file holds no `model_prob`)."""
        return self.prob if self.model_prob is None else self.model_prob

    @property
    def model(self) -> str:
        return str(self.meta.get("model", "?"))

    @property
    def num_modes(self) -> int:
        return self.prob.shape[1]

    def take(self, idx: np.ndarray) -> "Predictions":
        return Predictions(self.sample_id[idx], self.prob[idx], self.xy[idx], self.local[idx], self.scale[idx],
                           self.meta, None if self.model_prob is None else self.model_prob[idx])


def sort_modes(prob: np.ndarray, *arrays: np.ndarray) -> tuple[np.ndarray, ...]:
    """Reorder modes by descending probability (stable): prob [S, K], arrays [S, K, ...]."""
    order = np.argsort(-prob, axis=1, kind="stable")                        # [S, K]
    out = [np.take_along_axis(prob, order, axis=1)]
    for a in arrays:
        idx = order.reshape(order.shape + (1,) * (a.ndim - 2))
        out.append(np.take_along_axis(a, idx, axis=1))
    return tuple(out)


def _fixed(values: np.ndarray) -> pa.FixedSizeListArray:
    width = values.shape[-1]
    return pa.FixedSizeListArray.from_arrays(pa.array(np.ascontiguousarray(values, np.float64).reshape(-1)), width)


def predictions_table(sample_id: np.ndarray, prob: np.ndarray, xy: np.ndarray, local: np.ndarray,
                      scale: np.ndarray, *, model: str, dt_s: float, checkpoint: str = "",
                      rank_weight: np.ndarray | None = None, **extra) -> pa.Table:
    """Dense arrays -> the predictions table; modes are sorted here by `rank_weight` where given, else by `prob`
    (stable: ties keep their order); each must sum to 1.

    sample_id [S], prob [S, K] (the model's), xy/local/scale [S, K, T_f, 2], rank_weight [S, K] or None.
    """
    prob = np.asarray(prob, np.float64)
    s, k = prob.shape
    t_f = xy.shape[2]
    weights = [prob] if rank_weight is None else [prob, np.asarray(rank_weight, np.float64)]
    for w in weights:
        if not np.allclose(w.sum(1), 1.0, atol=PROB_TOLERANCE) or (w < 0).any():
            raise ValueError("mode probabilities and ranking weights must be non-negative and sum to 1 per sample")
    order, *rest = sort_modes(weights[-1], xy, local, scale, *weights[:-1])
    xy, local, scale = rest[:3]
    prob = rest[3] if rank_weight is not None else order
    cols = {
        "sample_id": pa.array(np.repeat(np.asarray(sample_id, object).astype(str), k), pa.string()),
        "mode": pa.array(np.tile(np.arange(k, dtype=np.int32), s), pa.int32()),
        "prob": pa.array(prob.reshape(-1), pa.float64()),
    }
    if rank_weight is not None:
        cols["rank_weight"] = pa.array(order.reshape(-1), pa.float64())
    for name, arr in (("pred", xy), ("local", local), ("scale", scale)):
        flat = np.asarray(arr, np.float64).reshape(s * k, t_f, 2)
        cols[f"{name}_x"], cols[f"{name}_y"] = _fixed(flat[..., 0]), _fixed(flat[..., 1])
    return with_metadata(pa.table(cols), KIND, "predict", model=model, future_steps=t_f, dt_s=float(dt_s),
                         num_modes=k, checkpoint=str(checkpoint), **extra)


def read_predictions(path: Path) -> tuple[pa.Table, dict]:
    """Read predictions.parquet, refusing a file of another kind or schema version."""
    table = read_checked(Path(path), KIND, PREDICTION_COLUMNS)
    meta = table_metadata(table)
    if "future_steps" not in meta:
        raise AmdInputError(path, "predictions metadata lacks 'future_steps'")
    return table, meta


def load_predictions(path: Path) -> Predictions:
    """read_predictions + dense arrays; every sample must have the same modes 0..K-1 exactly once."""
    path = Path(path)
    table, meta = read_predictions(path)
    if table.num_rows == 0:
        raise AmdInputError(path, "has no rows")
    t_f = int(meta["future_steps"])
    sid = string_column(table, "sample_id")
    mode = table.column("mode").to_numpy().astype(np.int64)
    uniq, first, inv = np.unique(sid.astype(str), return_index=True, return_inverse=True)
    counts = np.bincount(inv)
    k = int(counts.max())
    if (counts != k).any():
        odd = int(np.flatnonzero(counts != np.bincount(counts).argmax())[0])
        raise AmdInputError(path, f"samples have {counts.min()} to {k} mode rows (sample {uniq[odd]} has "
                                  f"{counts[odd]}): every sample needs the same K modes, numbered 0..K-1 once each")
    if (mode < 0).any() or (mode >= k).any():
        raise AmdInputError(path, f"mode ids run from {mode.min()} to {mode.max()}, but {k} rows per sample need "
                                  f"ids 0..{k - 1}, each once")
    slot = inv * k + mode                                                     # [R] flat (sample, mode)
    if len(np.unique(slot)) != len(slot):
        raise AmdInputError(path, "a (sample_id, mode) pair appears twice")
    order = np.argsort(first, kind="stable")                                  # keep file order of samples
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    rows = np.empty(len(slot), np.int64)
    rows[rank[inv] * k + mode] = np.arange(len(slot))                         # row holding each (sample, mode)

    def dense(name: str) -> np.ndarray:
        return fixed_to_numpy(table.column(name), t_f)[rows].reshape(len(uniq), k, t_f)

    def weights(name: str) -> np.ndarray:
        values = table.column(name).to_numpy(zero_copy_only=False)[rows].reshape(len(uniq), k)
        if not np.all(np.isfinite(values)) or not np.allclose(values.sum(1), 1.0, atol=1e-4) or (values < 0).any():
            bad = ~np.isfinite(values).all(1) | ~np.isclose(values.sum(1), 1.0, atol=1e-4) | (values < 0).any(1)
            raise AmdInputError(path, f"`{name}` must be non-negative and sum to 1 per sample "
                                      f"(not so for {int(bad.sum())} samples, first {ids[np.argmax(bad)]!r})")
        return values

    ids = uniq[order]
    cols = set(table.column_names)
    # (what ranks the modes, the model's probabilities where those differ); `model_prob` is the earlier layout
    ranked_by, mode_prob = (("rank_weight", "prob") if "rank_weight" in cols else
                            ("prob", "model_prob") if "model_prob" in cols else ("prob", None))
    prob = weights(ranked_by)
    xy = np.stack([dense("pred_x"), dense("pred_y")], -1)
    local = np.stack([dense("local_x"), dense("local_y")], -1)
    scale = np.stack([dense("scale_x"), dense("scale_y")], -1)
    for name, values in (("pred_x/pred_y", xy), ("local_x/local_y", local), ("scale_x/scale_y", scale)):
        bad = ~np.isfinite(values).reshape(len(uniq), -1).all(1)
        if name.startswith("scale"):
            bad |= (values < 0).reshape(len(uniq), -1).any(1)
        if bad.any():
            raise AmdInputError(path, f"{name} holds NaN, inf{' or negative scales' if name.startswith('scale') else ''}"
                                      f" for {int(bad.sum())} samples (first {ids[np.argmax(bad)]!r})")
    extra = () if mode_prob is None else (weights(mode_prob),)
    prob, xy, local, scale, *model_prob = sort_modes(prob, xy, local, scale, *extra)
    return Predictions(uniq[order].astype(object), prob, xy, local, scale, meta,
                       model_prob[0] if model_prob else None)
