"""A training choice judged on the nuScenes scene hold-out of train, from the records tools/ablations_nuscenes.sh
writes (RECORD/**/nuscenes-seedS*/holdout.jsonl beside schedule.json): each setting's hold-out minADE_10 /
minFDE_10 (all K modes, tiers by the Kalman FDE of the hold-out) as the mean over its seeds, and the verdict of
the screens' rule (docs/experiments.md): the challenger wins if, on seed means, it is lower than the incumbent on
the Top 5 % at 2 s on both figures, lower on at least one Top 1 % figure at 2 s, and its All minADE at 6 s is at
most 1 % above the incumbent's.

    .venv/bin/python tools/holdout_choice.py docs/ablations --incumbent "" \\
        --challenger "loss.lambda1=1 loss.lambda2=0.5" [--variant full]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from table8_nuscenes import settings_of  # noqa: E402

CELLS = ((2.0, "top1"), (2.0, "top5"), (2.0, "all"), (6.0, "all"))
LABELS = ("Top 1 % @ 2 s", "Top 5 % @ 2 s", "All @ 2 s", "All @ 6 s")


def holdout_records(root: Path, variant: str = "full") -> dict[str, dict[int, dict]]:
    """{settings: {seed: {(horizon, subset): (minADE, minFDE, n)}}} of `variant`'s runs under `root`, at any depth."""
    out: dict[str, dict[int, dict]] = {}
    for path in sorted(Path(root).rglob("holdout.jsonl")):
        schedule = json.loads((path.parent / "schedule.json").read_text())
        settings = settings_of(schedule)
        for line in path.read_text().splitlines():
            rec = json.loads(line)
            if Path(rec["checkpoint"]).parent.name != variant:
                continue
            cells = out.setdefault(settings, {}).setdefault(int(schedule["seed"]), {})
            for (h, subset) in CELLS:
                if abs(rec["horizon_s"] - h) < 1e-6:
                    cells[(h, subset)] = tuple(rec[subset])
    return out


def seed_means(seeds: dict[int, dict]) -> dict[tuple[float, str], tuple[float, float]]:
    """(minADE, minFDE) means over the seeds, per cell."""
    return {c: (float(np.mean([s[c][0] for s in seeds.values()])), float(np.mean([s[c][1] for s in seeds.values()])))
            for c in CELLS}


def verdict(challenger: dict, incumbent: dict) -> tuple[bool, list[str]]:
    """The screens' rule on seed means: (wins, the reasons it does not)."""
    why = []
    c5, i5 = challenger[(2.0, "top5")], incumbent[(2.0, "top5")]
    if not (c5[0] < i5[0] and c5[1] < i5[1]):
        why.append("not lower on both Top 5 % figures at 2 s")
    c1, i1 = challenger[(2.0, "top1")], incumbent[(2.0, "top1")]
    if not (c1[0] < i1[0] or c1[1] < i1[1]):
        why.append("lower on no Top 1 % figure at 2 s")
    if challenger[(6.0, "all")][0] > 1.01 * incumbent[(6.0, "all")][0]:
        why.append("All minADE at 6 s more than 1 % above")
    return not why, why


def table(records: dict[str, dict[int, dict]], names: list[str], each_seed: bool = False) -> str:
    """Each setting's seed means (and, with `each_seed`, a row per seed under them)."""
    lines = ["| setting | seeds | " + " | ".join(LABELS) + " |", "|---" * (2 + len(LABELS)) + "|"]
    for name in names:
        seeds = records[name]
        rows = [(", ".join(map(str, sorted(seeds))), seed_means(seeds))]
        rows += [(str(s), seeds[s]) for s in sorted(seeds)] if each_seed else []
        for label, cells in rows:
            text = [f"{cells[c][0]:.3f} / {cells[c][1]:.3f}" for c in CELLS]
            lines.append(f"| {name or 'defaults'} | {label} | " + " | ".join(text) + " |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("root", type=Path, help="the folder holding the records (docs/ablations)")
    ap.add_argument("--incumbent", default="",
                    help="its settings as recorded, KEY=VALUE separated by spaces ('' = defaults)")
    ap.add_argument("--challenger", required=True, help="its settings, as --incumbent")
    ap.add_argument("--variant", default="full", help="the ablation variant the runs trained (default full)")
    ap.add_argument("--each-seed", action="store_true", help="also a row per seed (the verdict reads the means)")
    args = ap.parse_args(argv)
    records = holdout_records(args.root, args.variant)
    missing = [n for n in (args.incumbent, args.challenger) if n not in records]
    if missing:
        raise SystemExit(f"no hold-out records for {missing} under {args.root} (have {sorted(records)})")
    print(table(records, [args.incumbent, args.challenger], args.each_seed))
    inc, cha = records[args.incumbent], records[args.challenger]
    if sorted(inc) != sorted(cha):
        print(f"note: the seeds differ ({sorted(inc)} against {sorted(cha)})")
    wins, why = verdict(seed_means(cha), seed_means(inc))
    print("the challenger wins" if wins else "the incumbent stays: " + "; ".join(why))


if __name__ == "__main__":
    main()
