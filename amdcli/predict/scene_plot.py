"""`amd predict SCENE --plot`: the scene's tracks with every predicted agent's modes, as one PNG."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from amdcli.atomic import atomic_path  # noqa: E402
from amdcli.preprocess.raw_tracks import RawTracks  # noqa: E402


def plot_scene(tracks: RawTracks, xy: np.ndarray, prob: np.ndarray, agent_ids: np.ndarray, path: Path,
               model: str) -> None:
    """Observed tracks (grey, the predicted agents dark) and modes xy [S, K, T_f, 2], line width by probability."""
    fig, ax = plt.subplots(figsize=(9, 7))
    predicted = set(agent_ids.astype(str))
    starts = np.flatnonzero(np.r_[True, tracks.agent[1:] != tracks.agent[:-1]])
    for rows in np.split(np.arange(len(tracks.agent)), starts[1:]):
        name = str(tracks.agent_names[tracks.agent[rows[0]]])
        ax.plot(*tracks.xy[rows].T, color="0.2" if name in predicted else "0.75", lw=1.2)
        ax.plot(*tracks.xy[rows[-1]], "o", color="0.2" if name in predicted else "0.75", ms=3)
    colours = plt.cm.tab10(np.arange(len(agent_ids)) % 10)
    for s in range(len(agent_ids)):
        for k in range(prob.shape[1]):
            ax.plot(*xy[s, k].T, color=colours[s], lw=0.5 + 3.0 * prob[s, k], alpha=0.4 + 0.6 * prob[s, k],
                    label=f"{agent_ids[s]}: {prob.shape[1]} modes" if k == 0 else None)
        ax.annotate(str(agent_ids[s]), xy[s, :, 0].mean(0), xytext=(-4, 6), textcoords="offset points",
                    fontsize=8, color=colours[s], ha="right")
    ax.plot([], [], color="0.2", lw=1.2, label="observed (predicted agents)")
    ax.plot([], [], color="0.75", lw=1.2, label="observed (others)")
    handles, labels = ax.get_legend_handles_labels()
    shown = list(range(min(len(agent_ids), 12))) + [len(labels) - 2, len(labels) - 1]   # the first 12 agents
    ax.legend([handles[i] for i in shown], [labels[i] for i in shown], fontsize=7, loc="upper left",
              bbox_to_anchor=(1.01, 1.0), title="line width: probability", title_fontsize=7)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"{tracks.source.name}: {len(agent_ids)} agents, {prob.shape[1]} modes ({model})")
    fig.tight_layout()
    with atomic_path(Path(path)) as tmp:
        fig.savefig(tmp, dpi=120, format="png")
    plt.close(fig)
