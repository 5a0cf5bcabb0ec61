"""The off-road rate (amdcli/evaluate/offroad.py) against nuscenes-devkit's OffRoadRate on a hand-made raster,
and through `amd evaluate` per k."""

from __future__ import annotations

import numpy as np
import pytest

from amdcli.evaluate.offroad import densify, offroad_modes
from amdcli.evaluate.scores import add_offroad, aggregate, SampleScores


def _raster():
    """10 px/m, 40 m x 30 m; drivable: a road 10 m wide along x (y in 10..20) and a side street x in 25..30."""
    mask = np.zeros((300, 400), bool)                   # devkit layout: [row = y * 10, column = x * 10]
    mask[100:200, :] = True
    mask[:, 250:300] = True
    return mask


def _modes():
    t = np.linspace(0.1, 1.0, 12)[:, None]
    paths = [np.c_[2 + 30 * t, 15 + 0 * t],              # along the road: on
             np.c_[2 + 30 * t, 15 + 8 * t],              # drifts off the road's edge (y > 20 before x reaches 25)
             np.c_[27 + 0 * t, 15 + 14 * t],             # up the side street: on
             np.c_[5 + 10 * t, 15 - 12 * t ** 2],        # curves off to y < 10: off
             np.c_[35 + 10 * t, 15 + 0 * t]]             # leaves the map at x > 40: off
    return np.stack(paths)[None]                        # [1, 5, 12, 2]


def test_agrees_with_nuscenes_devkit_on_a_hand_made_raster():
    devkit = pytest.importorskip("nuscenes.eval.prediction.metrics")
    mask, modes = _raster(), _modes()
    ours = offroad_modes(modes, mask.T, 0.0, 0.0, 10.0)[0]
    metric = devkit.OffRoadRate.__new__(devkit.OffRoadRate)
    metric.pixels_per_meter, metric.number_of_points = 10, 200
    want = []
    for mode in modes[0]:
        x, y = metric.interpolate_path(mode, metric.number_of_points)
        r, c = (y * 10).astype(int), (x * 10).astype(int)
        out = (r < 0).any() or (r >= mask.shape[0]).any() or (c < 0).any() or (c >= mask.shape[1]).any()
        want.append(bool(out or not mask[np.clip(r, 0, 299), np.clip(c, 0, 399)].all()))
    assert ours.tolist() == want == [False, True, False, True, True]


def test_densify_walks_each_polyline_evenly():
    xy = np.array([[[0.0, 0.0], [1.0, 0.0], [1.0, 2.0]]])
    d = densify(xy, points=5)
    np.testing.assert_allclose(d[0], [[0, 0], [0.5, 0], [1, 0], [1, 1], [1, 2]])


def test_the_rate_per_k_is_the_share_of_the_first_k_modes_off_road():
    off = np.array([[False, True, True], [False, False, False]])          # [S, K]
    metrics = {(6.0, 1): {"minADE": np.ones(2)}, (6.0, 3): {"minADE": np.ones(2)}}
    add_offroad(metrics, {6.0: off})
    scores = SampleScores("m", "val", 3, np.array(["a", "b"]),
                          {k: {**v, "minFDE": np.ones(2), "MR": np.zeros(2)} for k, v in metrics.items()},
                          {"all": np.ones(2, bool)}, {})
    recs = {r["k"]: r for r in aggregate(scores)}
    assert recs[1]["offroad"] == 0.0 and recs[3]["offroad"] == pytest.approx((2 / 3 + 0) / 2)


@pytest.mark.real_data
def test_amd_evaluate_reports_the_off_road_rate_on_real_nuscenes(tmp_path):
    import csv

    from typer.testing import CliRunner

    from amdcli.cli import app
    from conftest import real_data

    run = CliRunner()
    data = tmp_path / "nus"
    assert run.invoke(app, ["preprocess", "nuscenes", str(real_data("nuscenes_pred_agentformer", "mini")),
                            "--out", str(data)]).exit_code == 0
    assert run.invoke(app, ["predict", str(data / "val"), "--model", "cv", "--out", str(tmp_path / "cv.parquet")]).exit_code == 0
    res = run.invoke(app, ["evaluate", str(tmp_path / "cv.parquet"), "--data", str(data), "--out", str(tmp_path / "r"),
                           "--set", "figures=false"])
    assert res.exit_code == 0, res.output
    rows = [r for r in csv.DictReader(open(tmp_path / "r" / "report.csv")) if r["subset"] == "all"]
    rates = [float(r["offroad"]) for r in rows]
    assert rows and all(0.0 <= v <= 1.0 for v in rates) and max(rates) > 0
    res = run.invoke(app, ["evaluate", str(tmp_path / "cv.parquet"), "--data", str(data), "--out", str(tmp_path / "q"),
                           "--set", "figures=false", "--set", "offroad=false"])
    assert all(r["offroad"] == "" for r in csv.DictReader(open(tmp_path / "q" / "report.csv")))
