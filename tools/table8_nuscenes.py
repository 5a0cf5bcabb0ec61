"""Paper Table 8 on nuScenes from the recorded runs (docs/ablations/nuscenes-seedS-table8-*/, written by
tools/ablations_nuscenes.sh --set ... --record --tag table8-...): minADE/minFDE over all K modes on val at 2 s
(Top 1 %, Top 5 %, All) and 6 s (All) for each setting, mean ± std over its seeds, beside the full model's
Table 6 seeds; under it, each cell's figures that differ from full's by more than two standard errors.

    .venv/bin/python tools/table8_nuscenes.py docs/ablations
    .venv/bin/python tools/table8_nuscenes.py docs/ablations/e40-lr --epochs 40 --settings optim.lr=2e-3

--epochs and --settings read the records of another schedule and of the extra `amd train` settings that full and
every cell share (as KEY=VALUE words); a cell is named by its settings beyond those.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))
from table6_nuscenes import TABLE6_EPOCHS, _mean_std, cell_effects, seed_records, setting_words, val_cells  # noqa: E402

TABLE8_RECORDS = "nuscenes-seed*-table8-*"   # Table 8's cells (tools/ablations_nuscenes.sh --tag table8-...)
CELLS = ((2.0, "top_1pct"), (2.0, "top_5pct"), (2.0, "all"), (6.0, "all"))
LABELS = ("Top 1 % @ 2 s", "Top 5 % @ 2 s", "All @ 2 s", "All @ 6 s")


def settings_of(schedule: dict) -> str:
    """A record's extra `amd train` settings as KEY=VALUE words ("" for none), led by epochs=N where its schedule
    is not Table 6's (so a longer run is never pooled with the 12-epoch ones)."""
    words = setting_words(schedule)
    epochs = int(schedule.get("epochs", TABLE6_EPOCHS))
    return " ".join(([f"epochs={epochs}"] if epochs != TABLE6_EPOCHS else []) + words)


def at_schedule(records: dict[str, object], epochs: int) -> dict[str, object]:
    """The entries of `records` (keyed by settings_of) at `epochs`, keyed by their other settings."""
    lead = "" if epochs == TABLE6_EPOCHS else f"epochs={epochs}"
    out = {}
    for name, value in records.items():
        first, _, rest = name.partition(" ")
        if lead and first == lead:
            out[rest] = value
        elif not lead and not first.startswith("epochs="):
            out[name] = value
    return out


def setting_records(root: Path, pattern: str = TABLE8_RECORDS,
                    variant: str = "full") -> list[tuple[str, int, dict]]:
    """(settings, seed, {(horizon, subset): record}) of `variant` in every record under `root` named `pattern`."""
    out = []
    for d in sorted(Path(root).glob(pattern)):
        cells = val_cells(json.loads((d / "report" / "report.json").read_text())).get(variant)
        if cells:
            schedule = json.loads((d / "schedule.json").read_text())
            out.append((settings_of(schedule), int(schedule["seed"]), cells))
    return out


def table(root: Path, epochs: int = TABLE6_EPOCHS, settings: str = "") -> str:
    """One row per setting: mean ± std over its seeds (the value itself for one seed)."""
    lines = ["| setting | seeds | " + " | ".join(LABELS) + " |", "|---" * (2 + len(LABELS)) + "|"]
    full = {seed: s["full"] for seed, s in seed_records(root, epochs, settings).items() if "full" in s}
    if full:
        lines.append(f"| full (lambda1 = 1, lambda2 = 0.1), Table 6 | {', '.join(map(str, sorted(full)))} | "
                     + _cells(list(full.values())) + " |")
    for cell, seeds in cells(root, epochs, settings).items():
        lines.append(f"| {cell} | {', '.join(map(str, sorted(seeds)))} | "
                     + _cells([seeds[k] for k in sorted(seeds)]) + " |")
    return "\n".join(lines) + "\n"


def cells(root: Path, epochs: int = TABLE6_EPOCHS, settings: str = "") -> dict[str, dict[int, dict]]:
    """{cell: {seed: record}} of the Table 8 cells under `root` at `epochs` that share `settings`, a cell named by
    what it sets beyond them."""
    named: dict[str, dict[int, dict]] = {}
    for name, seed, rec in setting_records(root):
        named.setdefault(name, {})[seed] = rec
    by_setting: dict[str, dict[int, dict]] = {}
    for name, seeds in at_schedule(named, epochs).items():
        if cell := beyond(name, settings):
            by_setting.setdefault(cell, {}).update(seeds)
    return by_setting


def beyond(name: str, shared: str) -> str:
    """A cell's settings beyond the `shared` ones ("" where it lacks one of them, or sets nothing more)."""
    words, common = name.split(), shared.split()
    return " ".join(w for w in words if w not in common) if set(common) <= set(words) else ""


def departures(root: Path, epochs: int = TABLE6_EPOCHS, settings: str = "") -> list[str]:
    """One line per cell naming its figures that differ from full's seeds by more than two standard errors of the
    difference (the cell's own sample std from 2 seeds on, full's for one seed, which has no spread of its own)."""
    full = [s["full"] for s in seed_records(root, epochs, settings).values() if "full" in s]
    if len(full) < 2:
        return []
    lines = []
    for cell, seeds in cells(root, epochs, settings).items():
        runs = [seeds[k] for k in sorted(seeds)]
        found = [f"{label} {m} {d:+.3f} ± {se2:.3f} ({'worse' if d > 0 else 'better'})"
                 for c, label in zip(CELLS, LABELS)
                 for m, (d, se2) in zip(("minADE", "minFDE"), cell_effects(runs, full, c, borrow_sd=True))
                 if abs(d) > se2]
        lines.append(f"- {cell}: " + ("; ".join(found) if found else "within two standard errors on every figure"))
    return lines


def _cells(records: list[dict]) -> str:
    return " | ".join(f"{_mean_std([r[c]['minADE'] for r in records])} / {_mean_std([r[c]['minFDE'] for r in records])}"
                      for c in CELLS)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("root", type=Path, help="the folder holding nuscenes-seedS-table8-* records (docs/ablations)")
    ap.add_argument("--epochs", type=int, default=TABLE6_EPOCHS, help="only the records of this schedule")
    ap.add_argument("--settings", default="", help="the extra settings full and every cell share ('' = none)")
    args = ap.parse_args(argv)
    print(table(args.root, args.epochs, args.settings))
    print("\n".join(departures(args.root, args.epochs, args.settings)))


if __name__ == "__main__":
    main()
