"""The shipped nuScenes model on all of val, scored from the Parquet files alone: `amd predict` with no options
but the model's name, then minADE_5 / minADE_10 / minFDE_1 / MR_5 at 6 s computed here with numpy from
predictions.parquet and agents.parquet (not amdcli.evaluate), against the targets of the model's issue and
against the metrics the zoo records for it. About two minutes on 2 cores (preprocess, then 9,041 targets
through the three runs and both mirror views)."""

from __future__ import annotations

import numpy as np
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from amdcli.cli import app
from amdcli.zoo.check import CHECK_TOLERANCE_M
from amdcli.zoo.index import PACKAGE_ZOO, ZOO_ENV, get

TARGETS = {("minADE", 5): 1.45, ("minADE", 10): 1.05, ("minFDE", 1): 7.5, ("MR", 5): 0.52}   # m, m, m, rate
MISS_M = 2.0
MR_TOLERANCE = 5e-4       # a few of the 9,041 targets: float32 forward passes differ slightly between CPUs


def _scores(pred_path, agents_path) -> dict[tuple[str, int], float]:
    """{(metric, k): mean} over the targets with a valid future step; modes in file order (0 = ranked first)."""
    agents = pq.read_table(agents_path, columns=["sample_id", "is_target", "fut_x", "fut_y", "fut_mask"])
    agents = agents.filter(agents["is_target"]).to_pydict()
    truth = {sid: (np.stack([x, y], -1), np.asarray(m, bool))
             for sid, x, y, m in zip(agents["sample_id"], agents["fut_x"], agents["fut_y"], agents["fut_mask"])}
    pred = pq.read_table(pred_path, columns=["sample_id", "mode", "pred_x", "pred_y"]).to_pydict()
    order = np.lexsort((pred["mode"], pred["sample_id"]))
    sid = np.asarray(pred["sample_id"], object)[order]
    xy = np.stack([np.asarray(pred["pred_x"]), np.asarray(pred["pred_y"])], -1)[order]   # [S K, T, 2]
    ids = np.unique(sid)                                                                  # sorted, as sid
    k = len(sid) // len(ids)
    xy = xy.reshape(len(ids), k, *xy.shape[1:])                                           # [S, K, T, 2]
    gt = np.stack([truth[s][0] for s in ids])                                             # [S, T, 2]
    mask = np.stack([truth[s][1] for s in ids])                                           # [S, T]
    keep = mask.any(1)
    xy, gt, mask = xy[keep], gt[keep], mask[keep]
    err = np.linalg.norm(xy - gt[:, None], axis=-1)                                       # [S, K, T]
    ade = (err * mask[:, None]).sum(-1) / mask.sum(-1)[:, None]                           # [S, K]
    last = mask.shape[1] - 1 - np.argmax(mask[:, ::-1], axis=1)                           # [S] last valid step
    fde = err[np.arange(len(err)), :, last]                                               # [S, K]
    miss = np.where(mask[:, None], err, 0.0).max(-1) >= MISS_M                            # [S, K]
    per_mode = {"minADE": ade, "minFDE": fde}
    return {(m, n): float(miss[:, :n].all(1).mean()) if m == "MR" else float(per_mode[m][:, :n].min(1).mean())
            for m, n in TARGETS}


def test_shipped_nuscenes_model_meets_its_targets_on_val(nuscenes_pred_raw, tmp_path, monkeypatch):
    monkeypatch.setenv(ZOO_ENV, str(PACKAGE_ZOO))
    runner = CliRunner()
    res = runner.invoke(app, ["preprocess", "nuscenes", str(nuscenes_pred_raw), "--out", str(tmp_path / "nus")])
    assert res.exit_code == 0, res.output
    val, preds = tmp_path / "nus" / "val", tmp_path / "val.parquet"
    res = runner.invoke(app, ["predict", str(val), "--checkpoint", "nuscenes", "--out", str(preds)])
    assert res.exit_code == 0, res.output
    got = _scores(preds, val / "agents.parquet")
    recorded = {(r["k"], r["part"]): r for r in get("nuscenes").metrics["records"]
                if r["subset"] == "all" and r["horizon_s"] == 6.0}
    for (metric, k), target in TARGETS.items():
        tolerance = MR_TOLERANCE if metric == "MR" else CHECK_TOLERANCE_M
        assert got[metric, k] == pytest.approx(recorded[k, "val"][metric], abs=tolerance), (metric, k)
        assert got[metric, k] <= target, (metric, k, got[metric, k])
