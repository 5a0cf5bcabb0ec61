"""Every ablation of Table 6 trains a few steps on a real ETH/UCY slice and its loss goes down."""

from __future__ import annotations

import math

import pytest
import torch

from amdcli.artifact.checkpoint import read_checkpoint
from amdcli.tails.config import TailConfig
from amdcli.tails.label import label_tail
from amdcli.train.config import resolve_train_config
from amdcli.train.loop import fit
from amdcli.train.metrics_log import read_metrics
from amdcli.train.pseudo_labels import INITIAL_EPOCH
from test_train_fixtures import TINY, make_eth_slice

ABLATION_NAMES = ("full", "noTA", "noMoCo", "noIC", "noDCL", "base")


@pytest.fixture(scope="module")
def eth_root(tmp_path_factory):
    return make_eth_slice(tmp_path_factory.mktemp("eth"))


@pytest.mark.real_data
@pytest.mark.parametrize("ablation", ABLATION_NAMES)
def test_every_ablation_trains_and_its_loss_goes_down(eth_root, tmp_path, ablation):
    cfg = resolve_train_config(None, TINY + ["epochs=3", f'ablation="{ablation}"'])
    result = fit(eth_root, tmp_path / "run", cfg, quiet=True)
    rows = read_metrics(tmp_path / "run" / "metrics.csv")
    assert [r["epoch"] for r in rows] == [1, 2, 3] and result.steps == 15
    first, last = rows[0], rows[-1]
    assert last["total"] < first["total"]
    assert last["reg"] < first["reg"] and last["target"] < first["target"]
    assert last["val_min_ade"] < first["val_min_ade"]          # it learns something that transfers
    state = read_checkpoint(tmp_path / "run" / "last.pt")
    history = state["label_history"]
    if ablation in ("base",):
        assert all(r["moco"] == 0 and r["dcl"] == 0 for r in rows) and history["epochs"] == []
    if ablation == "noMoCo":
        # IC: no labels before the first clustering (end of epoch 1), so L_dcl starts in epoch 2
        assert all(r["moco"] == 0 for r in rows) and rows[0]["dcl"] == 0 and all(r["dcl"] > 0 for r in rows[1:])
    if ablation == "noDCL":
        assert all(r["dcl"] == 0 for r in rows) and all(r["moco"] > 0 for r in rows)
    if ablation == "noIC":   # one static clustering, fixed for the run
        assert history["epochs"] == [INITIAL_EPOCH]
        assert torch.equal(state["pseudo_labels"], history["labels"][0].long())
    if ablation == "full":   # IC after every epoch; the first labels are the first clustering (paper: the
        assert history["epochs"] == [0, 1, 2]   # feature set filled during training), no start-up clustering
        assert rows[0]["dcl"] == 0 and all(r["dcl"] > 0 for r in rows[1:])
        assert all(not math.isnan(r["label_ari"]) for r in rows)
        assert state["pseudo_labels"].max() < 4
        assert (tmp_path / "run" / "loss_curve.png").stat().st_size > 5000


@pytest.mark.real_data
@pytest.mark.parametrize("source", ["motion", "motion+embedding"])
def test_motion_pseudo_labels_from_the_start_and_the_diagnostics_in_metrics(eth_root, tmp_path, source):
    """label_source motion*: DCL has labels from step one (the windows' motion), IC re-clusters only with
    the embedding beside it; every row carries the label, chance and gradient diagnostics."""
    cfg = resolve_train_config(None, TINY + ["epochs=2", f'contrastive.label_source="{source}"',
                                             "contrastive.diag_every=2", "contrastive.augment.query_p=0.5"])
    label_tail(eth_root / "eth" / "train", TailConfig(), overwrite=True, quiet=True)   # the tags the queue figures read
    fit(eth_root, tmp_path / "run", cfg, quiet=True)
    rows = read_metrics(tmp_path / "run" / "metrics.csv")
    assert all(r["dcl"] > 0 for r in rows)
    history = read_checkpoint(tmp_path / "run" / "last.pt")["label_history"]
    assert history["epochs"] == [INITIAL_EPOCH, 0, 1]
    labels = history["labels"]
    same = all(torch.equal(labels[0], lab) for lab in labels[1:])
    assert same == (source == "motion")
    for r in rows:
        assert 0 < r["label_min_share"] <= r["label_max_share"] < 1 and 0 < r["label_entropy"] <= 1
        assert r["moco_chance"] == pytest.approx(math.log(17)) and r["dcl_chance"] == pytest.approx(math.log(127))
        assert r["grad_ratio"] > 0 and -1 <= r["grad_cos"] <= 1
        assert 0 <= r["queue_top5"] <= 1 and 0 <= r["hard_top5_head"] <= 1 and r["dcl_pos_head"] > 0


@pytest.mark.real_data
@pytest.mark.parametrize("ablation", ["noDCL", "base"])
def test_without_dcl_the_label_settings_do_not_reach_the_weights(eth_root, tmp_path, ablation):
    """Without L_dcl the pseudo-labels feed only the diagnostics, so the label source and lambda2 leave the trained
    weights identical (what lets Table 6's base and noDCL records stand when those defaults change)."""
    runs = {}
    for name, extra in (("today", []), ("lab", ['contrastive.label_source="motion+embedding"', "loss.lambda2=0.5"])):
        cfg = resolve_train_config(None, TINY + ["epochs=2", f'ablation="{ablation}"', *extra])
        runs[name] = fit(eth_root, tmp_path / name, cfg, quiet=True).weights_hash
    assert runs["today"] == runs["lab"]
