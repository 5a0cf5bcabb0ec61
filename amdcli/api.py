"""The Python API: load a model and predict a table of tracks in a few lines, as `amd predict` does.

    import amdcli.api as amd
    model = amd.load("eth-ucy-zara1")                  # a shipped model, a run folder, a checkpoint, or "cv"
    predictions = model.predict(tracks)                 # pandas / polars DataFrame or pyarrow Table of raw tracks
    predictions = model.predict("data/eth-ucy/zara1/test")   # or a preprocessed part, or a track file

`tracks` has one row per (time, agent): `timestamp` (s) or `frame` (with `fps=`), `agent_id`, `x`, `y`, and
optionally `agent_type`, `heading`, `length`, `width`. The result is the pyarrow Table that `amd predict`
writes to Parquet (the same columns and metadata, docs/data-format.md), `.to_pandas()` away from a DataFrame.
Options are `amd predict`'s config keys (`ranking=`, `mirror=`, `aggregate=`, `speed_norm=`, `batch_size=`,
`device=`); what is not given follows the model's own recorded settings, as on the command line.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pyarrow as pa

from amdcli.errors import AmdInputError

BASELINES = ("cv", "kalman")


class Predictor:
    """A loaded model and its prediction settings; `predict` maps tracks (or a part) to predictions."""

    def __init__(self, model: str | Path | list, **options: Any):
        from amdcli.predict.run import PredictConfig, make_predictor

        self.cfg = PredictConfig(**{"model": model if model in BASELINES else "amd", **options})
        checkpoint = None if model in BASELINES else _checkpoint(model)
        self.model = make_predictor(self.cfg, checkpoint)               # None for a baseline

    def predict(self, tracks, fps: float | None = None, scene: str = "tracks") -> pa.Table:
        """Predictions for raw tracks (a DataFrame, a pyarrow Table, a CSV or Parquet track file) or for a
        preprocessed part (a part folder or an agents.parquet). `scene` names tracks given in memory (the
        sample ids are `scene/time/agent`, as a track file's use its name)."""
        from amdcli.preprocess.raw_tracks import is_raw_tracks, read_tracks, tracks_from_table
        from amdcli.predict.run import load_samples, predictions_for
        from amdcli.predict.scene_run import predict_tracks

        if isinstance(tracks, (str, Path)):
            path = Path(tracks)
            if not is_raw_tracks(path):
                return predictions_for(load_samples(path, self.model), self.cfg, self.model)[0]
            raw = read_tracks(path, fps)
        else:
            raw = tracks_from_table(_arrow(tracks), Path(scene), fps)
        return predict_tracks(raw, self.cfg, self.model)[0]


def load(model: str | Path | list = "cv", **options: Any) -> Predictor:
    """A Predictor for `model`: a shipped model's name (`amd models`), a run folder (its best.pt), a checkpoint
    or shipped file, a list of them (an ensemble), or a baseline ("cv", "kalman")."""
    return Predictor(model, **options)


def _checkpoint(model) -> Path | list[Path]:
    from amdcli.artifact.index import resolve_checkpoint

    if isinstance(model, (list, tuple)):
        return [_checkpoint(m) for m in model]
    path = Path(model)
    if path.is_dir():
        best = path / "best.pt"
        if not best.is_file():
            raise AmdInputError(path, "is a folder without best.pt (give a run folder, a checkpoint or a model name)")
        return best
    return resolve_checkpoint(model)


def _arrow(tracks) -> pa.Table:
    """A pyarrow Table of a DataFrame (pandas, polars, anything with the dataframe interchange protocol)."""
    if isinstance(tracks, pa.Table):
        return tracks
    if hasattr(tracks, "to_arrow"):                                  # polars
        return tracks.to_arrow()
    if type(tracks).__module__.startswith("pandas"):
        return pa.Table.from_pandas(tracks, preserve_index=False)
    if hasattr(tracks, "__dataframe__"):                             # any other dataframe library
        from pyarrow.interchange import from_dataframe

        return from_dataframe(tracks)
    raise TypeError(f"tracks must be a pandas or polars DataFrame, a pyarrow Table or a path, not {type(tracks)}")
