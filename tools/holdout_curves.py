"""Hold-out learning curves of recorded nuScenes ablation runs: does a variant's lead close as training goes on?

    .venv/bin/python tools/holdout_curves.py --record RUN/metrics.csv RECORD/curves/VARIANT.csv
    .venv/bin/python tools/holdout_curves.py docs/ablations/e40 [--at 12,20,30,40]

`--record` keeps a run's per-epoch hold-out minADE_10 / minFDE_10 (metrics.csv's `val_min_ade`, `val_min_fde`)
and the run's component diagnostics (DIAGNOSTICS, where metrics.csv has them; tools/diagnostics_nuscenes.py reads
them) as a small CSV beside its record (tools/ablations_nuscenes.sh does this for each variant). Without it, the
curves under ROOT (ROOT/**/curves/VARIANT.csv, the seed from the record's schedule.json) are tabulated: each
variant's hold-out minADE_10 at the chosen epochs and at its best epoch, as the mean over its seeds.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from table6_nuscenes import setting_words  # noqa: E402
from table8_nuscenes import TABLE8_RECORDS  # noqa: E402

from amdcli.contrastive.diagnostics import DIAG_COLUMNS, LABEL_COLUMNS  # noqa: E402

COLUMNS = ("epoch", "val_min_ade", "val_min_fde")
# metrics.csv's contrastive losses and component diagnostics (docs/data-format.md), kept where the run logged them
DIAGNOSTICS = ("moco", "dcl", *LABEL_COLUMNS, *DIAG_COLUMNS)


def record_curve(metrics: Path, dest: Path) -> int:
    """Write the validated epochs of `metrics` (a run's metrics.csv) to `dest` -> the number of epochs kept."""
    with open(metrics, newline="") as f:
        reader = csv.DictReader(f)
        rows = [r for r in reader if r.get("val_min_ade")]
    columns = COLUMNS + tuple(c for c in DIAGNOSTICS if c in (reader.fieldnames or ()))
    dest.parent.mkdir(parents=True, exist_ok=True)
    tmp = dest.with_name(dest.name + ".tmp")
    with open(tmp, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(columns)
        w.writerows([r[c] for c in columns] for r in rows)
    os.replace(tmp, dest)
    return len(rows)


def recorded(root: Path, named: bool = False) -> dict[str, dict[int, list[dict]]]:
    """{variant: {seed: the rows of its recorded curve}} under `root`; Table 8's cells (records tagged table8, read
    by tools/table8_nuscenes.py) are not their variant's seeds and stay out. With `named`, a record whose settings
    differ from the others' is its own entry, "VARIANT KEY=VALUE ..." with the settings not every record shares
    (the screens of docs/ablations/e40-screens are each the full model at other settings)."""
    paths = [p for p in sorted(Path(root).rglob("curves/*.csv")) if not p.parent.parent.match(TABLE8_RECORDS)]
    schedules = [json.loads((p.parent.parent / "schedule.json").read_text()) for p in paths]
    words = [set(setting_words(s)) for s in schedules]
    common = set.intersection(*words) if words else set()
    out: dict[str, dict[int, list[dict]]] = {}
    for path, schedule, own in zip(paths, schedules, words):
        name = " ".join([path.stem, *sorted(own - common)]) if named else path.stem
        with open(path, newline="") as f:
            out.setdefault(name, {})[int(schedule["seed"])] = list(csv.DictReader(f))
    return out


def curves(root: Path) -> dict[str, dict[int, dict[int, float]]]:
    """{variant: {seed: {epoch: hold-out minADE_10}}} of every recorded curve under `root`."""
    return {variant: {seed: {int(r["epoch"]): float(r["val_min_ade"]) for r in rows} for seed, rows in seeds.items()}
            for variant, seeds in recorded(root).items()}


def table(data: dict[str, dict[int, dict[int, float]]], at: list[int]) -> str:
    """Markdown: per variant, the seeds, the seed-mean minADE_10 at each epoch of `at` (blank where a seed has
    not reached it) and the seed-mean best value with its epochs."""
    lines = ["| variant | seeds | " + " | ".join(f"epoch {e}" for e in at) + " | best (epoch) |",
             "|---" * (3 + len(at)) + "|"]
    for variant, seeds in sorted(data.items()):
        cells = []
        for e in at:
            vals = [c[e] for c in seeds.values() if e in c]
            cells.append(f"{sum(vals) / len(vals):.3f}" if len(vals) == len(seeds) else "")
        best = [min(c.values()) for c in seeds.values()]
        epochs = ", ".join(str(min(c, key=c.get)) for c in seeds.values())
        lines.append(f"| {variant} | {', '.join(map(str, seeds))} | " + " | ".join(cells)
                     + f" | {sum(best) / len(best):.3f} ({epochs}) |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("paths", nargs="+", type=Path, help="ROOT, or with --record: METRICS DEST")
    ap.add_argument("--record", action="store_true", help="write one run's curve: METRICS DEST")
    ap.add_argument("--at", default="12,20,30,40", help="epochs to show")
    args = ap.parse_args(argv)
    if args.record:
        if len(args.paths) != 2:
            ap.error("--record takes METRICS DEST")
        print(f"{args.paths[1]}: {record_curve(*args.paths)} epochs")
        return
    print(table(curves(args.paths[0]), [int(e) for e in args.at.split(",")]))


if __name__ == "__main__":
    main()
