"""The shipped nuScenes model on all of val, scored from the Parquet files alone: `amd predict` with no options
but the model's name, then minADE_5 / minADE_10 / minFDE_1 / MR_5 at 6 s computed with numpy (tests/parquet_scores.py) from
predictions.parquet and agents.parquet (not amdcli.evaluate), against the targets of the model's issue and
against the metrics the zoo records for it. About two minutes on 2 cores (preprocess, then 9,041 targets
through the three runs and both mirror views)."""

from __future__ import annotations

import pytest
from typer.testing import CliRunner

from amdcli.cli import app
from amdcli.zoo.check import CHECK_TOLERANCE_M
from amdcli.artifact.index import PACKAGE_ZOO, ZOO_ENV, get
from parquet_scores import parquet_scores

TARGETS = {("minADE", 5): 1.45, ("minADE", 10): 1.05, ("minFDE", 1): 7.5, ("MR", 5): 0.52}   # m, m, m, rate
MR_TOLERANCE = 5e-4       # a few of the 9,041 targets: float32 forward passes differ slightly between CPUs


def test_shipped_nuscenes_model_meets_its_targets_on_val(nuscenes_pred_raw, tmp_path, monkeypatch):
    monkeypatch.setenv(ZOO_ENV, str(PACKAGE_ZOO))
    runner = CliRunner()
    res = runner.invoke(app, ["preprocess", "nuscenes", str(nuscenes_pred_raw), "--out", str(tmp_path / "nus")])
    assert res.exit_code == 0, res.output
    val, preds = tmp_path / "nus" / "val", tmp_path / "val.parquet"
    res = runner.invoke(app, ["predict", str(val), "--checkpoint", "nuscenes", "--out", str(preds)])
    assert res.exit_code == 0, res.output
    got = parquet_scores(preds, val / "agents.parquet", TARGETS)
    recorded = {(r["k"], r["part"]): r for r in get("nuscenes").metrics["records"]
                if r["subset"] == "all" and r["horizon_s"] == 6.0}
    for (metric, k), target in TARGETS.items():
        tolerance = MR_TOLERANCE if metric == "MR" else CHECK_TOLERANCE_M
        assert got[metric, k] == pytest.approx(recorded[k, "val"][metric], abs=tolerance), (metric, k)
        assert got[metric, k] <= target, (metric, k, got[metric, k])
