"""--resume continues an interrupted run exactly: same weights, same metrics as an uninterrupted run."""

from __future__ import annotations

import pytest
import torch

from amdcli.artifact.checkpoint import read_checkpoint
from amdcli.train.config import resolve_train_config
from amdcli.train.loop import fit, weights_hash
from amdcli.train.metrics_log import read_metrics
from test_train_fixtures import TINY, make_eth_slice

# 5 steps per epoch (160 samples / 32), 2 epochs, a step checkpoint every 2 steps; dropout on, so the
# torch RNG matters, and the full model, so augmentation, MoCo queue, feature bank and IC all matter.
RESUME = TINY + ["epochs=2", "checkpoint_every=2", "model.dropout=0.1", 'ablation="full"']
LOSSES = ("total", "target", "reg", "cls", "moco", "dcl", "val_min_ade", "val_min_fde", "label_ari")


@pytest.fixture(scope="module")
def eth_root(tmp_path_factory):
    return make_eth_slice(tmp_path_factory.mktemp("eth"))


@pytest.fixture(scope="module")
def uninterrupted(eth_root, tmp_path_factory):
    out = tmp_path_factory.mktemp("straight") / "run"
    return fit(eth_root, out, resolve_train_config(None, RESUME), quiet=True), out


def _interrupt_at(step: int):
    def hook(s: int) -> None:
        if s == step:
            raise KeyboardInterrupt
    return hook


@pytest.mark.real_data
@pytest.mark.parametrize("stop", [3, 5, 7])   # mid-epoch, at the last step of epoch 1, mid-epoch 2
def test_interrupted_and_resumed_equals_uninterrupted(eth_root, uninterrupted, tmp_path, stop):
    straight, straight_dir = uninterrupted
    out = tmp_path / "run"
    cfg = resolve_train_config(None, RESUME)
    with pytest.raises(KeyboardInterrupt):
        fit(eth_root, out, cfg, quiet=True, on_step=_interrupt_at(stop))
    saved = read_checkpoint(out / "last.pt")
    assert saved["step"] == stop - 1 and saved["step"] % 2 == 0     # lost at most checkpoint_every steps
    resumed = fit(eth_root, out, cfg, resume=True, quiet=True)
    assert resumed.steps == straight.steps == 10
    assert resumed.weights_hash == straight.weights_hash
    a, b = read_metrics(straight_dir / "metrics.csv"), read_metrics(out / "metrics.csv")
    assert [[r[k] for k in LOSSES] for r in a] == [[r[k] for k in LOSSES] for r in b]
    sa, sb = read_checkpoint(straight_dir / "last.pt"), read_checkpoint(out / "last.pt")
    for key in ("queue", "queue_index", "queue_ptr"):
        assert torch.equal(sa["moco"][key], sb["moco"][key])
    assert torch.equal(sa["label_history"]["labels"], sb["label_history"]["labels"])
    assert (out / "pseudo_labels.parquet").read_bytes() == (straight_dir / "pseudo_labels.parquet").read_bytes()


@pytest.mark.real_data
def test_seeded_runs_are_reproducible_and_seeds_differ(eth_root, uninterrupted, tmp_path):
    straight, _ = uninterrupted
    again = fit(eth_root, tmp_path / "again", resolve_train_config(None, RESUME), quiet=True)
    assert again.weights_hash == straight.weights_hash
    other = fit(eth_root, tmp_path / "other", resolve_train_config(None, RESUME + ["seed=1", "epochs=1"]),
                quiet=True)
    assert other.weights_hash != straight.weights_hash


@pytest.mark.real_data
def test_best_and_last_checkpoints_hold_the_run(uninterrupted):
    from amdcli.artifact.load import load_model

    straight, out = uninterrupted
    model, meta = load_model(out / "last.pt")
    assert weights_hash(model) == straight.weights_hash and meta["epoch"] == 2 and meta["ablation"] == "full"
    assert (meta["history_steps"], meta["future_steps"], meta["dt_s"]) == (8, 12, 0.4)
    best = read_checkpoint(out / "best.pt")
    assert best["best_score"] == pytest.approx(min(r["val_min_ade"] for r in read_metrics(out / "metrics.csv")), rel=1e-6)
    assert not model.training
