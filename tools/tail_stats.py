"""The per-subset figures of docs/long-tail.md ("Measured on the real data") from the tails.parquet files of
`amd label-tail`: the mean Kalman FDE of every subset, the share of samples with a finite TTC and with an overlap
(TTC 0), and the Risk 1/2/3% cut points (the largest TTC inside each risk subset). `amd label-tail` itself prints
the counts and shares of every tag.

    .venv/bin/python tools/tail_stats.py /tmp/nusc_tails
    .venv/bin/python tools/tail_stats.py /tmp/ethucy_tails
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from amdcli.data.schema import read_checked

SUBSETS = ("top_1pct", "top_5pct", "rest", "risk_top_3pct", "rapid_acceleration", "rapid_deceleration",
           "sharp_lane_change", "sharp_turn", "normal")
RISK = ("risk_top_1pct", "risk_top_2pct", "risk_top_3pct")


def part_stats(path: Path) -> str:
    """One line of figures for one tails.parquet."""
    t = read_checked(path, "tails", ("kalman_fde", "min_ttc_s", *SUBSETS, *RISK))
    fde = t.column("kalman_fde").to_numpy(zero_copy_only=False).astype(float)  # [S]
    ttc = t.column("min_ttc_s").to_numpy(zero_copy_only=False).astype(float)  # [S]
    flags = {c: t.column(c).to_numpy(zero_copy_only=False).astype(bool) for c in (*SUBSETS, *RISK)}  # [S] each
    fdes = " ".join(f"{c} {np.nanmean(fde[flags[c]]):.2f}" if flags[c].any() else f"{c} -" for c in SUBSETS)
    cuts = " / ".join(f"{ttc[flags[c]].max():.2f}" if flags[c].any() else "-" for c in RISK)
    return (f"samples {len(fde)}; mean Kalman FDE (m): all {np.nanmean(fde):.2f} {fdes}; "
            f"finite TTC {100 * np.isfinite(ttc).mean():.1f}%, overlapping (TTC 0) {100 * (ttc == 0).mean():.2f}%; "
            f"Risk 1/2/3% cut points (s): {cuts}")


def main(roots: list[str]) -> None:
    for root in roots:
        for path in sorted(Path(root).glob("**/tails.parquet")):
            print(f"{path.parent.relative_to(root)}: {part_stats(path)}")


if __name__ == "__main__":
    main(sys.argv[1:])
