"""Paper Table 6 on nuScenes from the recorded seeds (docs/ablations/nuscenes-seedS/report/report.json, written by
tools/ablations_nuscenes.sh --record): minADE/minFDE over all K modes on val at 2 s (Top 1-5 %, All) and 6 s (All),
mean ± std over the seeds, and each variant's difference from the full model with two standard errors (Welch).

    .venv/bin/python tools/table6_nuscenes.py docs/ablations [--seed S] [--out docs/ablations/nuscenes-table6.md]
    .venv/bin/python tools/table6_nuscenes.py docs/ablations/e40-lr --epochs 40 --settings optim.lr=2e-3

--seed gives one seed's figures alone; --epochs and --settings read the records of another schedule and of the
extra `amd train` settings every variant shared (as KEY=VALUE words).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))
from results_inputs import mean_sd, seed_effect  # noqa: E402

ORDER = (("A", "base"), ("B", "noTA"), ("C", "noMoCo"), ("D", "noIC"), ("E", "noDCL"), ("F", "full"))
CELLS = ((2.0, "top_1pct"), (2.0, "top_2pct"), (2.0, "top_3pct"), (2.0, "top_5pct"), (2.0, "all"), (6.0, "all"))
LABELS = ("Top 1 % @ 2 s", "Top 2 % @ 2 s", "Top 3 % @ 2 s", "Top 5 % @ 2 s", "All @ 2 s", "All @ 6 s")


TABLE6_EPOCHS = 12   # the schedule of Table 6 and Table 8 on nuScenes


def seed_records(root: Path, epochs: int | None = None, settings: str = "") -> dict[int, dict[str, dict]]:
    """{seed: {ablation: {(horizon, subset): record}}} of every nuscenes-seedS[-TAG] record under `root` (a seed's
    records merged; one recorded with other extra settings than `settings` belongs to another table and is
    skipped, and so is one at another schedule than `epochs` where given)."""
    out = {}
    for d in sorted(Path(root).glob("nuscenes-seed*")):
        schedule = json.loads((d / "schedule.json").read_text())
        if (sorted(setting_words(schedule)) != sorted(settings.split())
                or (epochs is not None and int(schedule.get("epochs", TABLE6_EPOCHS)) != epochs)):
            continue
        report = json.loads((d / "report" / "report.json").read_text())
        out.setdefault(schedule["seed"], {}).update(val_cells(report))
    return out


def setting_words(schedule: dict) -> list[str]:
    """A record's extra `amd train` settings as KEY=VALUE words (schedule.json's "--set K=V ...")."""
    return schedule.get("settings", "").replace("--set ", "").split()


def val_cells(report: dict) -> dict[str, dict]:
    """{ablation: {(horizon, subset): record}} of one `amd evaluate` report: val, all K modes."""
    names = {i["model"]: (i.get("meta") or {}).get("ablation") or "full" for i in report["inputs"]}
    k = max(r["k"] for r in report["records"])
    by: dict[str, dict] = {}
    for r in report["records"]:
        if r["k"] == k and r["part"] == "val" and r["model"] in names:
            by.setdefault(names[r["model"]], {})[(float(r["horizon_s"]), r["subset"])] = r
    return by


def cell_effects(a: list[dict], b: list[dict], c: tuple[float, str],
                 borrow_sd: bool = False) -> list[tuple[float, float]]:
    """[(mean of a minus mean of b, two standard errors)] on minADE and minFDE of cell `c`, Welch over the seeds
    (`borrow_sd`: see seed_effect)."""
    return [seed_effect([r[c][m] for r in a], [r[c][m] for r in b], borrow_sd) for m in ("minADE", "minFDE")]


def _mean_std(xs: list[float]) -> str:
    m, s = mean_sd(xs)
    return f"{m:.3f}±{s:.3f}" if len(xs) > 1 else f"{m:.3f}"


def table(seeds: dict[int, dict[str, dict]], against: str = "full") -> str:
    lines = ["| model | seeds | " + " | ".join(LABELS) + " |", "|---" * (2 + len(LABELS)) + "|"]
    for letter, ab in ORDER:
        runs = [s[ab] for s in seeds.values() if ab in s]
        if not runs:
            continue
        cells = [f"{_mean_std([r[c]['minADE'] for r in runs])} / {_mean_std([r[c]['minFDE'] for r in runs])}"
                 for c in CELLS]
        lines.append(f"| {letter} {ab} | {len(runs)} | " + " | ".join(cells) + " |")
    effects = []
    full = [s[against] for s in seeds.values() if against in s]          # the reference the differences are from
    for letter, ab in ORDER:
        if ab == against:
            continue
        runs = [s[ab] for s in seeds.values() if ab in s]
        if len(runs) < 2 or len(full) < 2:
            continue
        cells = [" / ".join(f"{d:+.3f} ± {se2:.3f}{' **yes**' if abs(d) > se2 else ''}"
                            for d, se2 in cell_effects(runs, full, c))
                 for c in ((2.0, "top_1pct"), (2.0, "top_5pct"), (2.0, "all"), (6.0, "all"))]
        effects.append(f"| {letter} {ab} | " + " | ".join(cells) + " |")
    if effects:                               # a difference needs two seeds of the variant and of full
        worse = "the removed part helps" if against == "full" else f"the variant is worse than {against}"
        lines += ["", f"Difference from the {against} model (variant minus {against}, m; positive: {worse}), "
                  "± two standard errors (Welch); **yes** where it exceeds them:", "",
                  "| variant | Δ Top 1 % minADE / minFDE @ 2 s | Δ Top 5 % @ 2 s | Δ All @ 2 s | Δ All @ 6 s |",
                  "|---|---|---|---|---|", *effects]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("root", type=Path, help="the folder holding nuscenes-seedS/ records (docs/ablations)")
    ap.add_argument("--out", type=Path, default=None, help="also write the table here (Markdown)")
    ap.add_argument("--seed", type=int, default=None, help="only this seed's records")
    ap.add_argument("--epochs", type=int, default=None, help="only the records of this schedule")
    ap.add_argument("--settings", default="", help="only the records with these extra settings ('' = none)")
    ap.add_argument("--against", default="full", choices=[ab for _, ab in ORDER],
                    help="the variant the differences are taken from")
    args = ap.parse_args(argv)
    seeds = seed_records(args.root, args.epochs, args.settings)
    if args.seed is not None:
        seeds = {args.seed: seeds[args.seed]} if args.seed in seeds else {}
    text = table(seeds, args.against)
    print(text)
    if args.out:
        args.out.write_text(text)


if __name__ == "__main__":
    main()
