"""Figures people can read: mode probabilities that do not pile up, worst cases of different agents,
integer epoch ticks, a legend for the t-SNE clusters."""

from __future__ import annotations

import numpy as np
import pytest

from amdcli.evaluate.figures import label_modes, pick_cases


def test_probability_labels_keep_apart():
    ends = np.array([[5.0, 0.0], [5.05, 0.02], [5.1, -0.03], [0.0, 4.0], [0.02, 4.01], [-3.0, -3.0]])
    kept = label_modes(ends, half=5.0)
    assert kept[0] == 0 and kept == [0, 3]            # only the first 5 modes; near-duplicates dropped
    assert label_modes(ends, half=5.0, n=6) == [0, 3, 5]


def test_worst_cases_are_different_agents():
    fde = np.array([9.0, 8.5, 8.0, 7.0, 1.0, 6.0])
    agents = np.array(["s/a", "s/a", "s/a", "s/b", "s/c", "s/d"])
    worst, _ = pick_cases(fde, None, 3, 0, agents)
    assert worst.tolist() == [0, 3, 5]                # a's worst frame, then b, then d
    assert pick_cases(fde, None, 3, 0)[0].tolist() == [0, 1, 2]


def test_loss_curve_epoch_ticks_are_integers(tmp_path, monkeypatch):
    import matplotlib.pyplot as plt

    from amdcli.train import plots

    figs = []
    monkeypatch.setattr(plots.plt, "close", lambda fig: figs.append(fig))
    rows = [{"epoch": e, "total": 3.0 / e, "val_min_ade": 1.0 / e, "val_min_fde": 2.0 / e} for e in (1, 2, 3)]
    plots.plot_loss_curve(rows, tmp_path / "loss.png")
    for ax in figs[0].axes:
        ticks = [t for t in ax.get_xticks() if ax.get_xlim()[0] <= t <= ax.get_xlim()[1]]
        assert ticks and all(float(t).is_integer() for t in ticks)
    assert figs[0].axes[1].get_ylabel() == "error (m)"
    plt.close(figs[0])


def test_tsne_has_a_cluster_legend(tmp_path, monkeypatch):
    import matplotlib.pyplot as plt

    from amdcli.cluster import tsne

    figs = []
    monkeypatch.setattr(tsne.plt, "close", lambda fig: figs.append(fig))
    labels = np.repeat(np.arange(5), 4)
    tsne.tsne_figure(np.random.default_rng(0).normal(size=(20, 2)), labels, None, tmp_path / "t.png", "t")
    legend = figs[0].axes[0].get_legend()
    assert legend is not None and [t.get_text() for t in legend.get_texts()] == [f"{c} (4)" for c in range(5)]
    assert (tmp_path / "t.png").stat().st_size > 1000
    plt.close(figs[0])
