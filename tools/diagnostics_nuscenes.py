"""What AMD's components did in the recorded nuScenes runs: the diagnostics of each variant's metrics.csv (kept in
its record's curves/VARIANT.csv by tools/holdout_curves.py --record), mean over the seeds at chosen epochs.

    .venv/bin/python tools/diagnostics_nuscenes.py docs/ablations/e40-lr [--at 12,40]

Per variant and epoch: L_moco and L_dcl against their chance values (a loss near chance has learnt nothing to
tell its pairs apart), the contrastive-to-task gradient norm ratio and cosine on the shared trunk, how the
pseudo-labels' clusters hold the tail (NMI with the Top 5 % tag; the Top 1 % share of the smallest clusters, which
hold about 10 % of the windows), the Top 5 % share of the MoCo-DT queue and of the hard negatives of Top 5 %
queries (the base rate is 0.05), and DCL's positives |P_i| of tail and head anchors (mean count). The base,
which has none of them, has no row. docs/data-format.md defines each column.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))
from holdout_curves import recorded  # noqa: E402
from table6_nuscenes import ORDER  # noqa: E402

# (heading, columns shown as "a / b", decimals)
FIGURES = (("L_moco / chance", ("moco", "moco_chance"), 2),
           ("L_dcl / chance", ("dcl", "dcl_chance"), 2),
           ("grad ratio / cos", ("grad_ratio", "grad_cos"), 3),
           ("clusters: NMI Top 5 %", ("label_nmi_top5",), 4),
           ("smallest clusters: windows / Top 1 %", ("label_small_share", "label_small_top1"), 3),
           ("queue Top 5 %", ("queue_top5",), 3),
           ("hard negatives Top 5 %: tail / head queries", ("hard_top5_tail", "hard_top5_head"), 3),
           ("DCL positives: tail / head", ("dcl_pos_tail", "dcl_pos_head"), 0))
LOSSES = ("moco", "dcl")


def _mean(rows: list[dict], column: str) -> float | None:
    """The mean of `column` over `rows`, None where any row lacks it (a component that is off logs nothing)."""
    vals = [r.get(column) or "" for r in rows]
    if not vals or any(v == "" for v in vals):
        return None
    return sum(float(v) for v in vals) / len(vals)


def table(root: Path, at: list[int]) -> str:
    """Markdown: one row per (variant, epoch of `at` every seed reached), each figure the mean over the seeds; a
    variant recorded at other settings than the rest is named with them."""
    lines = ["| variant | epoch | seeds | " + " | ".join(f[0] for f in FIGURES) + " |",
             "|---" * (3 + len(FIGURES)) + "|"]
    data = recorded(root, named=True)
    rank = {variant: i for i, (_, variant) in enumerate(ORDER)}
    for name in sorted(data, key=lambda n: (rank.get(n.split()[0], len(rank)), n)):
        seeds = data[name]
        for epoch in at:
            rows = [r for curve in seeds.values() for r in curve if int(r["epoch"]) == epoch]
            if len(rows) != len(seeds):
                continue
            cells = []
            for _, columns, decimals in FIGURES:
                means = [_mean(rows, c) for c in columns]
                if columns[0] in LOSSES and means[0] == 0.0:
                    cells.append("off")                         # the term is not trained (yet, or in this variant)
                else:
                    cells.append("" if None in means else " / ".join(f"{m:.{decimals}f}" for m in means))
            if any(c not in ("", "off") for c in cells):           # the base trains no contrastive part
                lines.append(f"| {name} | {epoch} | {', '.join(map(str, sorted(seeds)))} | " + " | ".join(cells)
                             + " |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("root", type=Path, help="a folder of nuscenes-seedS-* records (docs/ablations/e40-lr)")
    ap.add_argument("--at", default="12,40", help="epochs to show")
    args = ap.parse_args(argv)
    print(table(args.root, [int(e) for e in args.at.split(",")]))


if __name__ == "__main__":
    main()
