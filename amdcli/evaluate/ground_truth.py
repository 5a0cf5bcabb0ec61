"""Ground truth for evaluation: each sample's target future in the global frame, from agents.parquet."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow.compute as pc
import pyarrow.parquet as pq

from amdcli.data.ids import positions
from amdcli.data.manifest import AGENTS
from amdcli.data.schema import (
    fixed_to_numpy,
    read_checked,
    string_column,
    table_metadata,
)
from amdcli.data.samples import refuse_duplicates, refuse_non_finite
from amdcli.errors import AmdInputError


@dataclass
class GroundTruth:
    """The target rows of one part: futures (global frame) and the frame each sample is centred on."""

    part: str
    path: Path
    sample_id: np.ndarray    # [S] str
    fut: np.ndarray          # [S, T_f, 2] float64 global
    fut_mask: np.ndarray     # [S, T_f] bool
    dt_s: float
    meta: dict

    @property
    def future_steps(self) -> int:
        return self.fut.shape[1]

    def index_of(self, ids: np.ndarray, source: Path) -> np.ndarray:
        """Row of each id in this part; an id the part lacks is an error naming `source`."""
        want = np.asarray(ids).astype(str)
        rows, found = positions(self.sample_id, want)
        missing = ~found
        if missing.any():
            raise AmdInputError(source, f"{int(missing.sum())} of its {len(want)} samples are not in part "
                                        f"'{self.part}' ({self.path}), e.g. {want[missing][0]!r}")
        return rows


def target_ids(part_dir: Path) -> np.ndarray:
    """Sample ids of a part (cheap: two columns only), to match prediction files to parts."""
    path = Path(part_dir) / AGENTS
    read_checked(path, "agents", ("sample_id", "is_target"))
    t = pq.read_table(path, columns=["sample_id", "is_target"])
    return string_column(t.filter(t.column("is_target")), "sample_id").astype(str)


def load_ground_truth(part: str, part_dir: Path) -> GroundTruth:
    path = Path(part_dir) / AGENTS
    read_checked(path, "agents", ("sample_id", "is_target", "fut_x", "fut_y", "fut_mask"))
    table = pq.read_table(path, columns=["sample_id", "is_target", "fut_x", "fut_y", "fut_mask"])
    meta = table_metadata(pq.read_schema(path))
    t_f = int(meta["future_steps"])
    table = table.filter(pc.equal(table.column("is_target"), True))
    if table.num_rows == 0:
        raise AmdInputError(path, "has no target rows")
    fut = np.stack([fixed_to_numpy(table.column("fut_x"), t_f), fixed_to_numpy(table.column("fut_y"), t_f)], -1)
    sid = string_column(table, "sample_id").astype(str)
    mask = fixed_to_numpy(table.column("fut_mask"), t_f, bool)
    refuse_duplicates(sid, path)
    refuse_non_finite(path, sid, ("fut_x/fut_y", fut, mask))
    return GroundTruth(part, path, sid, fut, mask, float(meta["dt_s"]), meta)
