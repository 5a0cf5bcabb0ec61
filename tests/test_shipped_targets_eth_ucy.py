"""The five shipped leave-one-out ETH/UCY models on their test scenes, scored from the Parquet files alone: `amd
predict` with no options but the model's name, then minADE_20 / minFDE_20 at 4.8 s computed with numpy (tests/parquet_scores.py) from
predictions.parquet and agents.parquet (not amdcli.evaluate), against the recorded metrics of each model and, as
the mean over the five scenes (the paper's convention), against the targets of the model's issue. The Top 1 %
target is checked on the recorded `amd evaluate` figures (its subsets come from `amd label-tail`'s ranking).
About two minutes on 2 cores."""

from __future__ import annotations

import numpy as np
import pytest
from typer.testing import CliRunner

from amdcli.cli import app
from amdcli.zoo.check import CHECK_TOLERANCE_M
from amdcli.zoo.index import PACKAGE_ZOO, ZOO_ENV, get
from parquet_scores import parquet_scores

SCENES = ("eth", "hotel", "univ", "zara1", "zara2")
TARGET_ALL = {"minADE": 0.20, "minFDE": 0.32}       # m, mean of the five scenes, best of 20
TARGET_TOP1 = {"minADE": 1.00, "minFDE": 2.00}


def test_shipped_eth_ucy_models_meet_their_targets_on_test(eth_ucy_raw, tmp_path, monkeypatch):
    monkeypatch.setenv(ZOO_ENV, str(PACKAGE_ZOO))
    runner = CliRunner()
    res = runner.invoke(app, ["preprocess", "eth-ucy", str(eth_ucy_raw), "--out", str(tmp_path / "eth")])
    assert res.exit_code == 0, res.output
    got, top1 = {}, {}
    for scene in SCENES:
        test, preds, name = tmp_path / "eth" / scene / "test", tmp_path / f"{scene}.parquet", f"eth-ucy-{scene}"
        res = runner.invoke(app, ["predict", str(test), "--checkpoint", name, "--out", str(preds)])
        assert res.exit_code == 0, res.output
        got[scene] = {m: v for (m, _), v in parquet_scores(preds, test / "agents.parquet", [(m, 20) for m in TARGET_ALL]).items()}
        records = {(r["subset"], r["k"]): r for r in get(name).metrics["records"] if r["part"] == f"{scene}/test"}
        for metric in TARGET_ALL:
            assert got[scene][metric] == pytest.approx(records["all", 20][metric], abs=CHECK_TOLERANCE_M), scene
        top1[scene] = records["top_1pct", 20]
    for metric, target in TARGET_ALL.items():
        assert np.mean([got[s][metric] for s in SCENES]) <= target, metric
        assert np.mean([top1[s][metric] for s in SCENES]) <= TARGET_TOP1[metric], metric
