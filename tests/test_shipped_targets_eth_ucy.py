"""The five shipped leave-one-out ETH/UCY models on their test scenes, scored from the Parquet files alone: `amd
predict` with no options but the model's name, then minADE_20 / minFDE_20 at 4.8 s computed here with numpy from
predictions.parquet and agents.parquet (not amdcli.evaluate), against the recorded metrics of each model and, as
the mean over the five scenes (the paper's convention), against the targets of the model's issue. The Top 1 %
target is checked on the recorded `amd evaluate` figures (its subsets come from `amd label-tail`'s ranking).
About two minutes on 2 cores."""

from __future__ import annotations

import numpy as np
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from amdcli.cli import app
from amdcli.zoo.check import CHECK_TOLERANCE_M
from amdcli.zoo.index import PACKAGE_ZOO, ZOO_ENV, get

SCENES = ("eth", "hotel", "univ", "zara1", "zara2")
TARGET_ALL = {"minADE": 0.20, "minFDE": 0.32}       # m, mean of the five scenes, best of 20
TARGET_TOP1 = {"minADE": 1.00, "minFDE": 2.00}


def _best_of_k(pred_path, agents_path) -> dict[str, float]:
    """{"minADE", "minFDE"}: mean over the targets of the best of all predicted modes (every future step valid)."""
    agents = pq.read_table(agents_path, columns=["sample_id", "is_target", "fut_x", "fut_y"])
    agents = agents.filter(agents["is_target"]).to_pydict()
    truth = {sid: np.stack([x, y], -1) for sid, x, y in zip(agents["sample_id"], agents["fut_x"], agents["fut_y"])}
    pred = pq.read_table(pred_path, columns=["sample_id", "mode", "pred_x", "pred_y"]).to_pydict()
    order = np.lexsort((pred["mode"], pred["sample_id"]))
    sid = np.asarray(pred["sample_id"], object)[order]
    xy = np.stack([np.asarray(pred["pred_x"]), np.asarray(pred["pred_y"])], -1)[order]   # [S K, T, 2]
    ids = np.unique(sid)
    xy = xy.reshape(len(ids), len(sid) // len(ids), *xy.shape[1:])                       # [S, K, T, 2]
    gt = np.stack([truth[s] for s in ids])                                                # [S, T, 2]
    err = np.linalg.norm(xy - gt[:, None], axis=-1)                                       # [S, K, T]
    return {"minADE": float(err.mean(-1).min(1).mean()), "minFDE": float(err[..., -1].min(1).mean())}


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
        got[scene] = _best_of_k(preds, test / "agents.parquet")
        records = {(r["subset"], r["k"]): r for r in get(name).metrics["records"] if r["part"] == f"{scene}/test"}
        for metric in TARGET_ALL:
            assert got[scene][metric] == pytest.approx(records["all", 20][metric], abs=CHECK_TOLERANCE_M), scene
        top1[scene] = records["top_1pct", 20]
    for metric, target in TARGET_ALL.items():
        assert np.mean([got[s][metric] for s in SCENES]) <= target, metric
        assert np.mean([top1[s][metric] for s in SCENES]) <= TARGET_TOP1[metric], metric
