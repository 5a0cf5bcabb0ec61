"""loss_curve.png: every loss term per epoch, and validation minADE/minFDE where measured."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.ticker import MaxNLocator  # noqa: E402

from amdcli.atomic import atomic_path  # noqa: E402
from amdcli.train.metrics_log import LOSS_TERMS  # noqa: E402

LOSS_CURVE = "loss_curve.png"


def plot_loss_curve(rows: list[dict], path: Path, title: str = "") -> None:
    """Left: training loss terms (log scale where all positive); right: val minADE / minFDE."""
    epochs = [r["epoch"] for r in rows]
    fig, (ax_loss, ax_val) = plt.subplots(1, 2, figsize=(11, 4))
    positive = True
    for term in LOSS_TERMS:
        ys = [r.get(term, math.nan) for r in rows]
        if all(y is None or math.isnan(y) for y in ys):
            continue
        positive &= all(y > 0 for y in ys if not math.isnan(y))
        ax_loss.plot(epochs, ys, marker="o", ms=3, lw=2.5 if term == "total" else 1.2, label=term)
    if positive:
        ax_loss.set_yscale("log")
    ax_loss.set(xlabel="epoch", ylabel="training loss (epoch mean)", title="loss terms")
    ax_loss.legend(fontsize=8)
    for key, label in (("val_min_ade", "minADE"), ("val_min_fde", "minFDE")):
        ys = [r.get(key, math.nan) for r in rows]
        if not all(math.isnan(y) for y in ys):
            ax_val.plot(epochs, ys, marker="o", ms=3, label=label)
    ax_val.set(xlabel="epoch", ylabel="error (m)", title="validation minADE / minFDE (all modes)")
    if ax_val.has_data():
        ax_val.legend(fontsize=8)
    else:
        ax_val.text(0.5, 0.5, "no validation part", ha="center", va="center", transform=ax_val.transAxes)
    for ax in (ax_loss, ax_val):
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))     # epochs are whole numbers
    fig.suptitle(title)
    fig.tight_layout()
    with atomic_path(Path(path)) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)
