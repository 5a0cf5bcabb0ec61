"""`amd evaluate` on synthetic parts with hand-built predictions and hand-made tails tables."""

from __future__ import annotations

import csv
import json

import numpy as np
import pyarrow as pa
import pytest
from typer.testing import CliRunner

from amdcli.atomic import write_parquet
from amdcli.cli import app
from amdcli.data.frames import to_local
from amdcli.data.samples import SampleSet
from amdcli.data.schema import with_metadata
from amdcli.data.synthetic import write_synthetic_root
from amdcli.evaluate.ground_truth import load_ground_truth
from amdcli.evaluate.run import EvaluateConfig, _horizons
from amdcli.predict.predictions_io import predictions_table

runner = CliRunner()
S = 20


def _write_preds(part_dir, path, offsets, probs, model="two", **meta):
    """Modes = ground truth + offsets[S, K, 2] (constant over time); probs [S, K]."""
    gt = load_ground_truth("p", part_dir)
    samples = SampleSet.from_part(part_dir)
    xy = gt.fut[:, None] + offsets[:, :, None]                                     # [S, K, T, 2]
    local = to_local(xy, samples.arrays["origin"][:, None, None], samples.arrays["rotation"][:, None, None])
    write_parquet(predictions_table(gt.sample_id, probs, xy, local, np.ones_like(xy), model=model, dt_s=gt.dt_s,
                                    **meta), path)
    return gt.sample_id


def _tails(sample_id, path, **cols):
    n = len(sample_id)
    data = {"sample_id": pa.array(sample_id.astype(str))}
    for name in ("top_1pct", "top_2pct", "top_3pct", "top_4pct", "top_5pct", "risk_top_1pct", "risk_top_2pct",
                 "risk_top_3pct", "rapid_acceleration", "rapid_deceleration", "sharp_lane_change", "sharp_turn"):
        data[name] = pa.array(cols.get(name, np.zeros(n, bool)))
    data["rest"] = pa.array(~np.asarray(data["top_5pct"].to_numpy(zero_copy_only=False), bool))
    state = np.any([data[c].to_numpy(zero_copy_only=False) for c in ("rapid_acceleration", "rapid_deceleration",
                                                                     "sharp_lane_change", "sharp_turn")], axis=0)
    data["normal"] = pa.array(~state)
    write_parquet(with_metadata(pa.table(data), "tails", "label-tail", score_source="kalman"), path)


@pytest.fixture
def root(tmp_path):
    return write_synthetic_root(tmp_path / "data", {"test": S, "other": 8}, lanes=True)


def _records(report):
    with open(report / "report.csv") as f:
        return list(csv.DictReader(f))


def _get(records, **key):
    hits = [r for r in records if all(str(r[k]) == str(v) for k, v in key.items())]
    assert len(hits) == 1, (key, hits)
    return hits[0]


def test_hand_computed_means_per_subset(root, tmp_path):
    d = np.linspace(0.5, 4.3, S)                                    # mode 0 off by d_i along x
    offsets = np.zeros((S, 2, 2))
    offsets[:, 0, 0] = d
    offsets[:, 1, 1] = 1.0                                          # mode 1 off by 1 m along y
    probs = np.tile([0.3, 0.7], (S, 1))                             # mode 1 is the most likely
    sid = _write_preds(root / "test", tmp_path / "p.parquet", offsets, probs)
    top = np.zeros(S, bool)
    top[[3, 7]] = True
    risk = np.zeros(S, bool)
    risk[0] = True
    _tails(sid, root / "test" / "tails.parquet", top_1pct=top, top_5pct=top, risk_top_1pct=risk, sharp_turn=top)
    res = runner.invoke(app, ["evaluate", str(tmp_path / "p.parquet"), "--data", str(root / "test"),
                              "--out", str(tmp_path / "rep"), "--set", "figure_cases=1"])
    assert res.exit_code == 0, res.output
    recs = _records(tmp_path / "rep")
    h = 4.8
    one = _get(recs, k=1, subset="all", horizon_s=h)                # k=1 is the 0.7 mode: 1 m everywhere
    assert float(one["minADE"]) == pytest.approx(1.0) and float(one["minFDE"]) == pytest.approx(1.0)
    assert float(one["MR"]) == 0.0 and int(one["n"]) == S
    two = _get(recs, k=2, subset="all", horizon_s=h)
    assert float(two["minADE"]) == pytest.approx(np.minimum(d, 1.0).mean())
    tops = _get(recs, k=2, subset="top_1pct", horizon_s=h)
    assert int(tops["n"]) == 2 and float(tops["minFDE"]) == pytest.approx(np.minimum(d[[3, 7]], 1.0).mean())
    rest = _get(recs, k=2, subset="rest", horizon_s=h)
    assert float(rest["minADE"]) == pytest.approx(np.minimum(np.delete(d, [3, 7]), 1.0).mean())
    miss = _get(recs, k=1, subset="all", horizon_s=h, model="two")
    assert float(miss["MR"]) == 0.0
    empty = _get(recs, k=2, subset="rapid_acceleration", horizon_s=h)
    assert int(empty["n"]) == 0 and empty["minADE"] == "nan"
    md = (tmp_path / "rep" / "report.md").read_text()
    for title in ("Table 1", "Table 2", "Table 3", "Table 4"):
        assert title in md
    assert "| model | Top 1% | Top 2% | Top 3% | Top 4% | Top 5% | Rest | All |" in md
    t1 = json.loads((tmp_path / "rep" / "report.json").read_text())["tables"][0]
    assert t1["key"] == "table1" and t1["rows"][0][0] == "two"
    assert t1["rows"][0][1] == f"{np.minimum(d[[3, 7]], 1.0).mean():.2f}/{np.minimum(d[[3, 7]], 1.0).mean():.2f}"
    assert t1["rows"][0][3] == "-"                                   # Top 3% has no samples here
    figs = sorted(p.name for p in (tmp_path / "rep" / "figures").iterdir())
    assert figs == ["two_tail.png", "two_worst.png"]
    assert (tmp_path / "rep" / "figures" / "two_worst.png").read_bytes()[:4] == b"\x89PNG"


def test_miss_rate_and_horizons_truncate(root, tmp_path):
    """Offsets growing over time: at 2 s (5 steps at 0.4 s) the error is 5 * 0.3 = 1.5 m (hit), at 4.8 s 3.6 m."""
    gt = load_ground_truth("p", root / "test")
    t = gt.future_steps
    growth = 0.3 * np.arange(1, t + 1)
    xy = gt.fut[:, None].copy()
    xy[..., 0] += growth
    samples = SampleSet.from_part(root / "test")
    local = to_local(xy, samples.arrays["origin"][:, None, None], samples.arrays["rotation"][:, None, None])
    write_parquet(predictions_table(gt.sample_id, np.ones((S, 1)), xy, local, np.ones_like(xy), model="grow",
                                    dt_s=gt.dt_s), tmp_path / "g.parquet")
    res = runner.invoke(app, ["evaluate", str(tmp_path / "g.parquet"), "--data", str(root / "test"), "--out",
                              str(tmp_path / "rep"), "--set", "horizons_s=[2.0, 4.8]", "--set", "figures=false"])
    assert res.exit_code == 0, res.output
    recs = _records(tmp_path / "rep")
    short, full = _get(recs, k=1, subset="all", horizon_s=2.0), _get(recs, k=1, subset="all", horizon_s=4.8)
    assert float(short["minFDE"]) == pytest.approx(1.5) and float(short["MR"]) == 0.0
    assert float(short["minADE"]) == pytest.approx(growth[:5].mean())
    assert float(full["minFDE"]) == pytest.approx(3.6) and float(full["MR"]) == 1.0
    assert not (tmp_path / "rep" / "figures").exists()


def test_auto_horizons():
    cfg = EvaluateConfig()
    assert _horizons(cfg, "nuscenes", 6.0) == ([2.0, 4.0, 6.0], 2.0)
    assert _horizons(cfg, "eth-ucy", 4.8) == ([4.8], 4.8)


def test_mismatched_inputs_exit_2_without_output(root, tmp_path):
    other = write_synthetic_root(tmp_path / "o", {"x": 6})
    offsets = np.zeros((6, 1, 2))
    _write_preds(other / "x", tmp_path / "foreign.parquet", offsets, np.ones((6, 1)))
    res = runner.invoke(app, ["evaluate", str(tmp_path / "foreign.parquet"), "--data", str(root / "test"),
                              "--out", str(tmp_path / "rep")])
    assert res.exit_code == 2 and "do not match the samples of any part" in res.output
    assert not (tmp_path / "rep").exists()
    # a tails table from another part
    sid = _write_preds(root / "test", tmp_path / "p.parquet", np.zeros((S, 1, 2)), np.ones((S, 1)))
    _tails(np.array([f"x{i}" for i in range(S)], object), tmp_path / "t.parquet")
    res = runner.invoke(app, ["evaluate", str(tmp_path / "p.parquet"), "--data", str(root / "test"),
                              "--tails", str(tmp_path / "t.parquet"), "--out", str(tmp_path / "rep")])
    assert res.exit_code == 2 and "evaluated samples" in res.output and not (tmp_path / "rep").exists()
    # an agents table passed as predictions
    res = runner.invoke(app, ["evaluate", str(root / "test" / "agents.parquet"), "--data", str(root / "test"),
                              "--out", str(tmp_path / "rep")])
    assert res.exit_code == 2 and "expected 'predictions'" in res.output and not (tmp_path / "rep").exists()
    assert len(sid) == S


def test_several_files_one_row_per_model_and_table5(tmp_path):
    root = write_synthetic_root(tmp_path / "data", {"eth/test": 10, "hotel/test": 12})
    paths = []
    for scene, err in (("eth", 1.0), ("hotel", 2.0)):
        n = 10 if scene == "eth" else 12
        for model, scale in (("a", 1.0), ("b", 3.0)):
            off = np.zeros((n, 1, 2))
            off[:, 0, 1] = err * scale
            p = tmp_path / f"{model}-{scene}.parquet"
            _write_preds(root / scene / "test", p, off, np.ones((n, 1)), model=model)
            paths.append(str(p))
    res = runner.invoke(app, ["evaluate", *paths, "--data", str(root), "--out", str(tmp_path / "rep"),
                              "--set", "figures=false"])
    assert res.exit_code == 0, res.output
    tables = {t["key"]: t for t in json.loads((tmp_path / "rep" / "report.json").read_text())["tables"]}
    t5 = tables["table5"]
    assert t5["columns"] == ["model", "ETH", "HOTEL", "AVG"]
    assert t5["rows"] == [["a", "1.00/1.00", "2.00/2.00", "1.50/1.50"], ["b", "3.00/3.00", "6.00/6.00", "4.50/4.50"]]
    pooled = _get(_records(tmp_path / "rep"), model="a", part="all parts", subset="all", k=1)
    assert float(pooled["minADE"]) == pytest.approx((10 * 1.0 + 12 * 2.0) / 22)
    assert [r[0] for r in tables["table4"]["rows"]] == ["a", "b"]
    note = " ".join(res.stderr.split())                       # no tails.parquet: says which tables need it
    assert "no tails.parquet for eth/test, hotel/test: Tables 1-3" in note
    assert f"run `amd label-tail {root}` first" in note and "1 figures" not in res.output


def test_ablation_table(root, tmp_path):
    sid = None
    paths = []
    for i, ab in enumerate(("full", "noDCL", "base")):
        off = np.zeros((S, 1, 2))
        off[:, 0, 0] = 0.5 + i
        p = tmp_path / f"{ab}.parquet"
        sid = _write_preds(root / "test", p, off, np.ones((S, 1)), model=f"amd-{ab}", ablation=ab)
        paths.append(str(p))
    top = np.zeros(S, bool)
    top[:2] = True
    _tails(sid, root / "test" / "tails.parquet", top_1pct=top, top_5pct=top)
    res = runner.invoke(app, ["evaluate", *paths, "--data", str(root / "test"), "--out", str(tmp_path / "rep"),
                              "--set", "figures=false"])
    assert res.exit_code == 0, res.output
    t6 = {t["key"]: t for t in json.loads((tmp_path / "rep" / "report.json").read_text())["tables"]}["table6"]
    assert [r[0] for r in t6["rows"]] == ["A amd-base", "E amd-noDCL", "F amd-full"]
    assert t6["rows"][0][-1] == "2.50/2.50" and t6["rows"][2][-1] == "0.50/0.50"
    assert t6["rows"][2][2:6] == ["✓", "✓", "✓", "✓"] and t6["rows"][0][2:6] == ["×", "×", "×", "×"]


def test_two_files_of_one_model_on_one_part_are_told_apart_by_file_name(root, tmp_path):
    for name, err in (("x", 1.0), ("y", 2.0)):
        off = np.zeros((S, 1, 2))
        off[:, 0, 0] = err
        _write_preds(root / "test", tmp_path / f"{name}.parquet", off, np.ones((S, 1)), model="cv")
    res = runner.invoke(app, ["evaluate", str(tmp_path / "x.parquet"), str(tmp_path / "y.parquet"), "--data",
                              str(root / "test"), "--out", str(tmp_path / "rep"), "--set", "figures=false"])
    assert res.exit_code == 0, res.output
    records = _records(tmp_path / "rep")
    assert float(_get(records, model="cv:x", subset="all", k=1)["minADE"]) == pytest.approx(1.0)
    assert float(_get(records, model="cv:y", subset="all", k=1)["minADE"]) == pytest.approx(2.0)
