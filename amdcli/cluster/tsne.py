"""The paper's Fig. 4: t-SNE of the contrastive features, coloured by cluster and by long-tail tag."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from sklearn.manifold import TSNE  # noqa: E402

from amdcli.atomic import atomic_path  # noqa: E402
from amdcli.tails.top_k import TOP_K_PERCENT  # noqa: E402

TAIL_TIERS = tuple(f"top_{k}pct" for k in TOP_K_PERCENT)   # the error tiers of `amd label-tail`
LEGEND_CLUSTERS = 40                                          # clusters named in the legend (the largest)


def subsample(n: int, at_most: int) -> np.ndarray:
    """Evenly spaced indices, at most `at_most` of range(n) (deterministic, covers every scene)."""
    if n <= at_most:
        return np.arange(n)
    return np.unique(np.linspace(0, n - 1, at_most).round().astype(np.int64))


def embed_2d(features: np.ndarray, seed: int, perplexity: float = 30.0) -> np.ndarray:
    """[S, D] -> [S, 2] t-SNE (PCA initialisation; perplexity capped for small S)."""
    perplexity = float(min(perplexity, max((len(features) - 1) / 3.0, 1.0)))
    return TSNE(n_components=2, init="pca", perplexity=perplexity, random_state=seed,
                learning_rate="auto").fit_transform(features.astype(np.float64))


def tail_tier(tags: dict[str, np.ndarray]) -> tuple[np.ndarray, list[str]]:
    """[S] index of each sample's tightest Top-k% tier (0 = Top 1% ... 4 = Top 5%, 5 = rest)."""
    tiers = [t for t in TAIL_TIERS if t in tags]
    out = np.full(len(next(iter(tags.values()))), len(tiers), np.int64)
    for i, t in reversed(list(enumerate(tiers))):
        out[tags[t]] = i
    return out, [f"Top {t.split('_')[1][:-3]}%" for t in tiers] + ["rest"]


def tier_scatter(ax, xy: np.ndarray, tier: np.ndarray, names: list[str]) -> None:
    """xy [S, 2] on `ax`, grey for the rest and a colour per Top k % tier (tail_tier), the tightest on top."""
    rest = tier == len(names) - 1
    ax.scatter(xy[rest, 0], xy[rest, 1], s=5, c="#c8c8c8", linewidths=0, label=f"rest ({int(rest.sum())})")
    colors = plt.get_cmap("autumn")(np.linspace(0, 0.85, max(len(names) - 1, 1)))
    for i in reversed(range(len(names) - 1)):
        m = tier == i
        if m.any():
            ax.scatter(xy[m, 0], xy[m, 1], s=14, color=colors[i], linewidths=0, label=f"{names[i]} ({int(m.sum())})")


def tsne_figure(xy: np.ndarray, labels: np.ndarray, tags: dict[str, np.ndarray] | None, path: Path,
                title: str) -> None:
    panels = 2 if tags else 1
    fig, axes = plt.subplots(1, panels, figsize=(7.4 * panels, 5.6), squeeze=False)
    ax = axes[0, 0]
    cmap = plt.get_cmap("tab20")
    k = int(labels.max()) + 1 if len(labels) else 0
    sizes = np.bincount(labels, minlength=k)
    shown = np.argsort(-sizes, kind="stable")[:LEGEND_CLUSTERS]               # the largest clusters
    for c in range(k):
        m = labels == c
        ax.scatter(xy[m, 0], xy[m, 1], color=cmap(c % 20), s=6, linewidths=0,
                   label=f"{c} ({int(sizes[c])})" if c in shown else None)
    ax.set(title=f"coloured by cluster ({k} clusters)", xticks=[], yticks=[],
           xlabel="t-SNE 1 (no unit)", ylabel="t-SNE 2")
    if k:
        more = f", {len(shown)} largest" if k > len(shown) else ""
        ax.legend(title=f"cluster (samples){more}", fontsize=6, title_fontsize=7, markerscale=2,
                  ncol=max(1, -(-len(shown) // 20)), loc="upper left", bbox_to_anchor=(1.0, 1.0), frameon=False)
    if tags:
        ax = axes[0, 1]
        tier_scatter(ax, xy, *tail_tier(tags))
        ax.set(title="coloured by tightest long-tail tier (Top k%)", xticks=[], yticks=[],
               xlabel="t-SNE 1 (no unit)", ylabel="t-SNE 2")
        ax.legend(fontsize=8, markerscale=1.5, loc="best")
    fig.suptitle(title)
    fig.tight_layout()
    with atomic_path(Path(path)) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)
