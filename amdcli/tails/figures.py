"""Figures like the paper's Fig. 1 (a-c): the error distribution with the Top k% cut points, the 1/TTC
distribution with the risk cut points, and the vehicle-state counts; one PNG per part."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa

from amdcli.atomic import atomic_path
from amdcli.tails.top_k import RISK_K_PERCENT, TOP_K_PERCENT
from amdcli.tails.vehicle_state import TAGS

STATE_LABELS = ("RA", "RD", "SLC", "ST", "Normal")


def _col(table: pa.Table, name: str) -> np.ndarray:
    return np.asarray(table.column(name).to_numpy(zero_copy_only=False))


def _cut_lines(ax, values: np.ndarray, flags: dict[int, np.ndarray], prefix: str) -> None:
    colors = ("#d62728", "#ff7f0e", "#bcbd22", "#2ca02c", "#17becf")
    for (k, flag), color in zip(flags.items(), colors):
        if flag.any():
            cut = float(np.min(values[flag]))
            ax.axvline(cut, color=color, linestyle="--", linewidth=1, label=f"{prefix}{k}%: {cut:.2f}")
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8)


def tails_figure(table: pa.Table, title: str, path: Path) -> None:
    """Write the three panels of one part's tails table as a PNG (atomically)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    score = _col(table, "score").astype(np.float64)
    ok = np.isfinite(score)
    ax = axes[0]
    ax.hist(score[ok], bins=60, color="#4c72b0")
    ax.set_yscale("log")
    _cut_lines(ax, score, {k: _col(table, f"top_{k}pct") for k in TOP_K_PERCENT}, "Top ")
    ax.set(title="(a) prediction error", xlabel="score (FDE, m)", ylabel="samples")

    ax = axes[1]
    inv = _col(table, "inv_ttc").astype(np.float64)
    finite = np.isfinite(inv) & (inv > 0)
    ax.hist(inv[finite], bins=60, color="#dd8452")
    ax.set_yscale("log")
    _cut_lines(ax, inv, {k: _col(table, f"risk_top_{k}pct") & finite for k in RISK_K_PERCENT}, "Risk ")
    overlap, none = int(np.isinf(inv).sum()), int((inv == 0).sum())
    ax.set(title=f"(b) risk: 1/TTC (overlapping: {overlap}, no conflict: {none})", xlabel="1/TTC (1/s)",
           ylabel="samples")

    ax = axes[2]
    counts = [int(_col(table, c).sum()) for c in (*TAGS, "normal")]
    bars = ax.bar(STATE_LABELS, counts, color=["#c44e52", "#8172b3", "#937860", "#da8bc3", "#55a868"])
    ax.bar_label(bars, labels=[f"{c}\n{100 * c / max(len(score), 1):.1f}%" for c in counts], fontsize=8)
    ax.set_yscale("log")
    ax.set(title="(c) vehicle state", ylabel="samples")
    fig.suptitle(title)
    fig.tight_layout()
    with atomic_path(Path(path)) as tmp:
        fig.savefig(tmp, dpi=100, format="png")
    plt.close(fig)
