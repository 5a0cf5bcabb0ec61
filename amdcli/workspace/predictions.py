"""Prediction files of the working folder: preds/*.parquet (`amd predict` on a part), for `amd evaluate`."""

from __future__ import annotations

from pathlib import Path

import pyarrow.parquet as pq

from amdcli.data.manifest import find_root
from amdcli.data.schema import table_metadata
from amdcli.errors import AmdInputError
from amdcli.workspace.data_sets import default_data

PREDS_DIR = Path("preds")


def _source_root(path: Path) -> str:
    """The preprocessed root a predictions file was made on ("" where unknown)."""
    try:
        source = table_metadata(pq.read_schema(path)).get("source", "")
        return str(find_root(Path(source).parent)) if source else ""
    except (AmdInputError, OSError, ValueError):
        return ""
    except Exception:  # pyarrow raises several types for a non-Parquet file; evaluate reports it
        return ""


def default_predictions(preds: Path = PREDS_DIR) -> list[Path]:
    """The newest predictions file in preds/ and every other one made on the same preprocessed root."""
    files = sorted(Path(preds).glob("*.parquet"), key=lambda p: p.stat().st_mtime, reverse=True) \
        if Path(preds).is_dir() else []
    if not files:
        raise AmdInputError(None, f"no predictions in {preds}/: run `amd predict` on a part first "
                                  "(e.g. amd predict data/nuscenes/val), or give PRED.parquet")
    root = _source_root(files[0])
    return sorted(f for f in files if _source_root(f) == root)


def predictions_data(path: Path) -> Path:
    """The preprocessed root a predictions file was made on, where it exists; else the one data set in data/."""
    root = _source_root(Path(path))
    return Path(root) if root else default_data()
