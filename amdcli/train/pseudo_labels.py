"""Pseudo-labels for DCL: seeded from `amd cluster` output or one clustering of the initial encoder,
re-estimated by iterative clustering (IC); the run keeps their history in pseudo_labels.parquet.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa

from amdcli.atomic import write_parquet
from amdcli.data.ids import positions
from amdcli.data.schema import read_checked, string_column, with_metadata
from amdcli.errors import AmdInputError

PSEUDO_LABELS = "pseudo_labels.parquet"
INITIAL_EPOCH = -1   # the history's epoch for labels in force before the first epoch's clustering


def labels_from_clusters(path: Path, sample_ids: np.ndarray, part: str | None = None) -> np.ndarray:
    """[S] int64 cluster of each training sample, read from an `amd cluster` clusters.parquet."""
    table = read_checked(Path(path), "clusters", ("sample_id", "cluster"))
    ids = string_column(table, "sample_id")
    cluster = table.column("cluster").to_numpy().astype(np.int64)
    if part is not None and "part" in table.column_names:
        keep = string_column(table, "part").astype(str) == part
        if keep.any():
            ids, cluster = ids[keep], cluster[keep]
    pos, found = positions(ids, sample_ids)
    if not found.all():
        raise AmdInputError(path, f"has no cluster for {int((~found).sum())} of the {len(sample_ids)} training "
                                  f"samples (e.g. {sample_ids[~found][0]!r}); run `amd cluster` on the train part")
    return cluster[pos]


def write_label_history(epochs: list[int], labels: np.ndarray, sample_ids: np.ndarray, path: Path) -> None:
    """pseudo_labels.parquet: one row per (clustering, sample): epoch, sample_id, label.

    epoch = the epoch after which the clustering ran; INITIAL_EPOCH for the labels the run started with.
    """
    e, s = labels.shape                                                   # [E, S]
    table = pa.table({"epoch": pa.array(np.repeat(np.asarray(epochs, np.int32), s), pa.int32()),
                      "sample_id": pa.array(np.tile(sample_ids.astype(str), e), pa.string()),
                      "label": pa.array(labels.reshape(-1).astype(np.int32), pa.int32())})
    write_parquet(with_metadata(table, "pseudo_labels", "train", clusterings=e), Path(path))
