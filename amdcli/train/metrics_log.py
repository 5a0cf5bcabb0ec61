"""metrics.csv of a run: one row per epoch with every loss term, validation minADE/minFDE, lr, speed, time.

The rows live in the checkpoint too, so a resumed run rewrites the file from its own history and never
keeps a row of an epoch that the checkpoint it continues from had not reached.
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

from amdcli.atomic import write_text
from amdcli.contrastive.diagnostics import DIAG_COLUMNS, LABEL_COLUMNS

METRICS = "metrics.csv"
LOSS_TERMS = ("total", "target", "reg", "cls", "moco", "dcl")
COLUMNS = ("epoch", "step", *LOSS_TERMS, "val_min_ade", "val_min_fde", "val_fde1", "val_top1", "val_top_prob",
           "lr", "momentum", "samples_per_s", "epoch_s", "wall_s", "label_ari", *LABEL_COLUMNS, *DIAG_COLUMNS)


def write_metrics(rows: list[dict], path: Path) -> None:
    """Write every row (missing values empty) atomically; columns in COLUMNS order."""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=COLUMNS, extrasaction="ignore", lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: _fmt(row.get(k)) for k in COLUMNS})
    write_text(buf.getvalue(), Path(path))


def read_metrics(path: Path) -> list[dict]:
    """Rows of a metrics.csv as dicts of floats (NaN where empty)."""
    with open(path, newline="") as f:
        return [{k: (float(v) if v not in ("", None) else math.nan) for k, v in row.items()}
                for row in csv.DictReader(f)]


def _fmt(v) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return ""
    if isinstance(v, float):
        return f"{v:.9g}"
    return str(v)
