"""Qualitative plots in the style of the paper's Fig. 3: history, ground truth, every mode with its
probability (the mode ranked first in bold), lanes where the data has them; drawn in the target frame."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


from amdcli.atomic import atomic_path  # noqa: E402
from amdcli.data.samples import SampleSet  # noqa: E402

LABELLED_MODES = 5   # probabilities written next to at most the 5 most likely modes
LABEL_GAP = 0.09     # ... and only where the label is this far (share of the panel) from every other label


def label_modes(ends: np.ndarray, half: float, n: int = LABELLED_MODES, gap: float = LABEL_GAP) -> list[int]:
    """Modes (ends [K, 2], most likely first) whose probability is written at the end point: the most
    likely always, then each next one whose end is at least `gap` x panel width (2 x half) from those kept,
    so the numbers never pile up on each other."""
    kept: list[int] = []
    for j in range(min(n, len(ends))):
        if all(np.hypot(*(ends[j] - ends[i])) >= gap * 2 * half for i in kept):
            kept.append(j)
    return kept


def _panel(ax, samples: SampleSet, row: int, local: np.ndarray, prob: np.ndarray, title: str) -> None:
    a = samples.arrays
    lanes, lmask = a["lane_nodes"][row], a["lane_node_mask"][row]               # [L, P, 2], [L, P]
    first = True
    for lane, m in zip(lanes, lmask):
        if m.any():
            ax.plot(lane[m, 0], lane[m, 1], color="0.82", lw=1.0, zorder=1, label="lanes" if first else None)
            first = False
    first = True
    for nb, m, ok in zip(a["nbr_hist"][row], a["nbr_hist_mask"][row], a["nbr_mask"][row]):
        if ok and m.any():
            ax.plot(nb[m, 0], nb[m, 1], color="tab:purple", alpha=0.45, lw=0.8, zorder=2,
                    label="neighbours" if first else None)
            first = False
    hist, hm = a["target_hist"][row], a["target_hist_mask"][row]
    fut, fm = a["target_fut"][row], a["target_fut_mask"][row]
    ax.plot(hist[hm, 0], hist[hm, 1], "o-", color="tab:blue", ms=2.5, lw=1.5, label="history", zorder=6)
    ax.plot(fut[fm, 0], fut[fm, 1], "--", color="tab:green", lw=1.8, label="ground truth", zorder=7)
    top = prob.max()
    for j in range(len(prob))[::-1]:                                             # first ranked drawn last
        bold = j == 0
        ax.plot(local[j, :, 0], local[j, :, 1], color="tab:red", zorder=5 if bold else 3,
                lw=2.6 if bold else 1.0, alpha=1.0 if bold else 0.25 + 0.6 * prob[j] / top,
                label="ranked first" if bold else ("other modes" if j == 1 else None))
    pts = np.concatenate([hist[hm], fut[fm], local.reshape(-1, 2)])             # zoom on the target
    lo, hi = pts.min(0), pts.max(0)
    centre, half = (lo + hi) / 2, max(float((hi - lo).max()) / 2 + 1.5, 3.0)
    for j in label_modes(local[:, -1], half):
        ax.annotate(f"p={prob[j]:.2f}" if j == 0 else f"{prob[j]:.2f}", local[j, -1], xytext=(3, 3),
                    textcoords="offset points", fontsize=7 if j == 0 else 6, color="tab:red",
                    fontweight="bold" if j == 0 else "normal", zorder=8)
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_title(title, fontsize=8)
    ax.set_xlabel("x (m), target's heading", fontsize=7)
    ax.set_ylabel("y (m)", fontsize=7)
    ax.set_aspect("equal", adjustable="box")
    ax.tick_params(labelsize=6)


def plot_cases(samples: SampleSet, rows: np.ndarray, local: np.ndarray, prob: np.ndarray, titles: list[str],
               path: Path, suptitle: str) -> Path:
    """One PNG with a panel per case: rows index `samples`; local [n, K, T_f, 2], prob [n, K] sorted."""
    n = len(rows)
    ncols = min(3, max(n, 1))
    nrows = max(1, -(-n // ncols))
    fig, axes = plt.subplots(nrows, ncols, figsize=(3.6 * ncols, 3.4 * nrows), squeeze=False)
    for i, ax in enumerate(axes.flat):
        if i < n:
            _panel(ax, samples, int(rows[i]), local[i], prob[i], titles[i])
        else:
            ax.axis("off")
    handles, labels = axes.flat[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=6, fontsize=7, frameon=False)
    fig.suptitle(suptitle, fontsize=10)
    fig.tight_layout(rect=(0, 0.04, 1, 0.96))
    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    return path


def target_agents(agents_path: Path, sample_ids: np.ndarray) -> np.ndarray:
    """[S] "scene/agent" of the target of each sample id (to tell different agents from frames of one)."""
    import pyarrow.parquet as pq

    from amdcli.data.ids import positions

    t = pq.read_table(agents_path, columns=["sample_id", "scene_id", "agent_id", "is_target"])
    t = t.filter(t.column("is_target"))
    key = np.char.add(np.char.add(np.asarray(t.column("scene_id").to_pylist(), str), "/"),
                      np.asarray(t.column("agent_id").to_pylist(), str))
    pos, found = positions(np.asarray(t.column("sample_id").to_pylist(), object), np.asarray(sample_ids, object))
    return np.where(found, key[pos], np.asarray(sample_ids, str))


def case_samples(agents_path: Path, ids: np.ndarray) -> SampleSet:
    """Only the plotted samples of a part as a SampleSet (padding a whole part's lanes takes seconds)."""
    return SampleSet.from_part(Path(agents_path), sample_ids=ids)


def pick_cases(min_fde: np.ndarray, tail: np.ndarray | None, n: int, seed: int,
               agents: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(worst n samples by minFDE, a random sample of n other tail samples); indices into the arrays.

    With `agents` ([S] the target agent of each sample), the worst cases are n different agents (each at
    its worst sample) rather than consecutive frames of one agent.
    """
    finite = np.isfinite(min_fde)
    order = np.argsort(np.where(finite, -min_fde, np.inf), kind="stable")[: int(finite.sum())]
    if agents is not None:
        _, first = np.unique(np.asarray(agents)[order].astype(str), return_index=True)
        order = order[np.sort(first)]                                             # each agent's worst sample
    worst = order[:n]
    if tail is None:
        return worst, np.array([], np.int64)
    pool = np.setdiff1d(np.flatnonzero(tail & finite), worst)
    rng = np.random.default_rng(seed)
    return worst, np.sort(rng.choice(pool, size=min(n, len(pool)), replace=False)) if len(pool) else pool
