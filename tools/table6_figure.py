"""Table 6 on nuScenes as a figure: on the cells the component claims rest on (val Top 1 % and Top 5 % at 2 s, All
at 6 s), each variant's seeds as dots and their mean with two standard errors of the mean, all as % above the full
model's mean, beside the paper's Table 6 figures as % above its own full model (open diamonds), so that the two
patterns compare on one axis although their scales differ.

    .venv/bin/python tools/table6_figure.py docs/ablations/e40-lr --epochs 40 --settings optim.lr=2e-3 \
        --out docs/figures/table6-nuscenes-e40.png
"""

from __future__ import annotations

import argparse
import functools
import json
import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from results_inputs import mean_sd  # noqa: E402
from table6_nuscenes import ORDER, seed_records  # noqa: E402

# (cell, metric, panel title, index of the paper's subset in paper_tables.json's table6 rows or None)
PANELS = (((2.0, "top_1pct"), "minADE", "Top 1 % @ 2 s, minADE_10", 0),
          ((2.0, "top_1pct"), "minFDE", "Top 1 % @ 2 s, minFDE_10", 0),
          ((2.0, "top_5pct"), "minFDE", "Top 5 % @ 2 s, minFDE_10", 4),
          ((6.0, "all"), "minFDE", "All @ 6 s, minFDE_10", None))
PAPER = Path(__file__).resolve().parent / "paper_tables.json"


def points(seeds: dict[int, dict[str, dict]]) -> list[dict[str, dict]]:
    """Per panel {variant: {"seeds": [% above full's mean, per seed], "mean": that of the mean, "two_se": two
    standard errors of the variant's mean in the same unit (0 for one seed)}}; empty where full has no seed."""
    out = []
    for cell, metric, _, _ in PANELS:
        full = [s["full"][cell][metric] for s in seeds.values() if "full" in s]
        ref = mean_sd(full)[0] if full else None
        panel = {}
        for _, ab in ORDER:
            xs = [100 * (s[ab][cell][metric] / ref - 1) for s in seeds.values() if ab in s and ref]
            if xs:
                m, sd = mean_sd(xs)
                panel[ab] = {"seeds": xs, "mean": m, "two_se": 2 * sd / math.sqrt(len(xs))}
        out.append(panel)
    return out


@functools.cache
def _paper_table6() -> dict:
    return json.loads(PAPER.read_text())["table6"]


def paper_points(sub: int, metric: str) -> dict[str, float]:
    """{variant: % above the paper's full model} of the paper's Table 6 on one subset."""
    rows = _paper_table6()
    col = metric == "minFDE"
    return {ab: 100 * (rows[letter][sub][col] / rows["F"][sub][col] - 1) for letter, ab in ORDER}


def draw(panels: list[dict[str, dict]], path: Path, title: str) -> None:
    """The figure at `path` (PNG), written to a temporary name first."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    letters = dict((ab, letter) for letter, ab in ORDER)
    fig, axes = plt.subplots(1, len(PANELS), figsize=(3.1 * len(PANELS), 3.4))
    for ax, panel, (_, metric, name, sub) in zip(axes, panels, PANELS):
        names = list(panel)
        for i, ab in enumerate(names):
            p = panel[ab]
            ax.scatter([i] * len(p["seeds"]), p["seeds"], s=12, color="0.55", zorder=2)
            ax.errorbar(i, p["mean"], yerr=p["two_se"], fmt="o", color="tab:blue", capsize=4, zorder=3)
        if sub is not None:
            paper = paper_points(sub, metric)
            ax.scatter(range(len(names)), [paper[ab] for ab in names], marker="D", facecolors="none",
                       edgecolors="tab:red", s=24, zorder=4)
        ax.axhline(0.0, color="0.3", lw=0.8, ls="--", zorder=1)
        ax.set_xticks(range(len(names)), [f"{letters[ab]}\n{ab}" for ab in names], fontsize=7)
        ax.set_title(name, fontsize=8)
        ax.tick_params(axis="y", labelsize=7)
        ax.grid(axis="y", alpha=0.3)
    axes[0].set_ylabel("% above the full model", fontsize=8)
    fig.suptitle(title, fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.stem + ".tmp.png")
    fig.savefig(tmp, dpi=120)
    plt.close(fig)
    tmp.replace(path)


def figure_title(seeds: dict[int, dict[str, dict]]) -> str:
    n = {ab: sum(ab in s for s in seeds.values()) for _, ab in ORDER}
    return ("Table 6 on nuScenes val, % above the full model: grey dots the seeds, blue their mean ± two standard "
            "errors; red diamonds the paper's Table 6\n" + ", ".join(f"{ab} {k}" for ab, k in n.items() if k)
            + " seeds")


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("root", type=Path, help="the folder holding nuscenes-seedS/ records")
    ap.add_argument("--out", type=Path, required=True, help="the PNG to write")
    ap.add_argument("--epochs", type=int, default=None, help="only the records of this schedule")
    ap.add_argument("--settings", default="", help="only the records with these extra settings ('' = none)")
    args = ap.parse_args(argv)
    seeds = seed_records(args.root, args.epochs, args.settings)
    if not seeds:
        raise SystemExit(f"error: {args.root}: no nuscenes-seed* record at these epochs and settings")
    draw(points(seeds), args.out, figure_title(seeds))
    print(args.out)


if __name__ == "__main__":
    main()
