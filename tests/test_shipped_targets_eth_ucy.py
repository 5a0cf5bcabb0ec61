"""The five shipped leave-one-out ETH/UCY models on their test scenes, scored from the Parquet files alone: `amd
predict` with no options but the model's name, then minADE_20 / minFDE_20 at 4.8 s computed with numpy (tests/parquet_scores.py) from
predictions.parquet and agents.parquet (not amdcli.evaluate), against the recorded metrics of each model, and the
mean over the five scenes (the paper's convention) against the figure README shows. The figures are what the
selection protocol gives (docs/results.md "How these figures were chosen"), wherever they land; the paper's
0.18/0.27 stays a goal for better methods. About two minutes on 2 cores."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from amdcli.cli import app
from amdcli.zoo.check import CHECK_TOLERANCE_M
from amdcli.artifact.index import PACKAGE_ZOO, ZOO_ENV, get
from parquet_scores import parquet_scores

SCENES = ("eth", "hotel", "univ", "zara1", "zara2")
METRICS = ("minADE", "minFDE")                      # m, best of 20 at 4.8 s


def test_shipped_eth_ucy_models_score_as_recorded_and_as_readme_says(eth_ucy_raw, tmp_path, monkeypatch):
    monkeypatch.setenv(ZOO_ENV, str(PACKAGE_ZOO))
    runner = CliRunner()
    res = runner.invoke(app, ["preprocess", "eth-ucy", str(eth_ucy_raw), "--out", str(tmp_path / "eth")])
    assert res.exit_code == 0, res.output
    got = {}
    for scene in SCENES:
        test, preds, name = tmp_path / "eth" / scene / "test", tmp_path / f"{scene}.parquet", f"eth-ucy-{scene}"
        res = runner.invoke(app, ["predict", str(test), "--checkpoint", name, "--out", str(preds)])
        assert res.exit_code == 0, res.output
        got[scene] = {m: v for (m, _), v in parquet_scores(preds, test / "agents.parquet", [(m, 20) for m in METRICS]).items()}
        records = {(r["subset"], r["k"]): r for r in get(name).metrics["records"] if r["part"] == f"{scene}/test"}
        for metric in METRICS:
            assert got[scene][metric] == pytest.approx(records["all", 20][metric], abs=CHECK_TOLERANCE_M), scene
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    mean = "/".join(f"{np.mean([got[s][m] for s in SCENES]):.2f}" for m in METRICS)
    assert f"| ETH/UCY average minADE20/minFDE20 (m) | {mean} |" in readme
