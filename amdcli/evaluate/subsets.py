"""Evaluation subsets from tails.parquet (written by `amd label-tail`), aligned to the evaluated samples.

The paper's three long-tail views: prediction error Top 1-5% / Rest (Table 1, 6), risk Top 1-3% by lowest
TTC (Table 2), and vehicle states RA / RD / SLC / ST / Normal (Table 3); "All" is every evaluated sample.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa

from amdcli.data.manifest import TAILS
from amdcli.data.schema import read_checked, string_column
from amdcli.errors import AmdInputError
from amdcli.data.ids import positions

ALL = "all"

# (label shown in the tables, tails.parquet column)
ERROR_SUBSETS = (("Top 1%", "top_1pct"), ("Top 2%", "top_2pct"), ("Top 3%", "top_3pct"), ("Top 4%", "top_4pct"),
                 ("Top 5%", "top_5pct"), ("Rest", "rest"), ("All", ALL))
RISK_SUBSETS = (("Top 1%", "risk_top_1pct"), ("Top 2%", "risk_top_2pct"), ("Top 3%", "risk_top_3pct"), ("All", ALL))
STATE_SUBSETS = (("RA", "rapid_acceleration"), ("RD", "rapid_deceleration"), ("SLC", "sharp_lane_change"),
                 ("ST", "sharp_turn"), ("Normal", "normal"), ("All", ALL))
SUBSET_COLUMNS = tuple(dict.fromkeys(c for group in (ERROR_SUBSETS, RISK_SUBSETS, STATE_SUBSETS)
                                     for _, c in group if c != ALL))


def find_tails(part_dir: Path, part_name: str, tails: Path | None) -> Path | None:
    """tails.parquet for a part: `--tails FILE`, `--tails DIR/<part>/tails.parquet`, or beside agents.parquet."""
    if tails is None:
        path = Path(part_dir) / TAILS
        return path if path.is_file() else None
    tails = Path(tails)
    if tails.is_file():
        return tails
    for path in (tails / part_name / TAILS, tails / TAILS):
        if path.is_file():
            return path
    raise AmdInputError(tails, f"no {TAILS} for part '{part_name}' here (looked for {part_name}/{TAILS})")


def read_tails(path: Path) -> pa.Table:
    return read_checked(Path(path), "tails", ("sample_id",))


def subset_masks(tails: pa.Table | None, sample_id: np.ndarray, source: Path | None = None) -> dict[str, np.ndarray]:
    """{column: [S] bool} for every subset column tails.parquet has, plus "all"; rows aligned to `sample_id`.

    Every evaluated sample must have a tails row (a tails file from another part is refused).
    """
    s = len(sample_id)
    masks = {ALL: np.ones(s, bool)}
    if tails is None:
        return masks
    if tails.num_rows == 0:
        raise AmdInputError(source, "has no rows")
    want = np.asarray(sample_id).astype(str)
    rows, found = positions(string_column(tails, "sample_id"), want)          # [S] tails row per sample
    if not found.all():
        raise AmdInputError(source, f"has no row for {int((~found).sum())} of the {s} evaluated samples "
                                    f"(e.g. {want[~found][0]!r}); is it from another part?")
    for col in SUBSET_COLUMNS:
        if col in tails.column_names:
            masks[col] = np.asarray(tails.column(col).to_numpy(zero_copy_only=False), bool)[rows]
    return masks
