"""`amd demo`: the whole pipeline on the built-in example (a shortened schedule), and its refusals."""

from __future__ import annotations

import json

from typer.testing import CliRunner

from amdcli.cli import app

runner = CliRunner()


def test_demo_runs_every_stage_and_says_where_outputs_are(tmp_path):
    out = tmp_path / "demo"
    res = runner.invoke(app, ["demo", "--out", str(out), "--set", "epochs=1", "--set", "hidden_dim=16",
                              "--set", "figures=false"])
    assert res.exit_code == 0, (res.output, res.exception)
    for path in ("raw", "data/manifest.json", "run/best.pt", "clusters/clusters.parquet", "predictions/amd.parquet",
                 "predictions/cv.parquet", "predictions/kalman.parquet", "report/report.md", "report/report.csv"):
        assert (out / path).exists(), path
    for stage in ("preprocess eth-ucy", "label-tail", "train on", "cluster", "predict amd", "predict cv",
                  "predict kalman", "evaluate", "report/report.md"):
        assert stage in res.output, stage
    tables = {t["key"]: t for t in json.loads((out / "report" / "report.json").read_text())["tables"]}
    assert [r[0] for r in tables["table1"]["rows"]] == ["amd", "cv", "kalman"]
    assert next(iter((out / "data").glob("*/test/tails.parquet")), None) is not None


def test_demo_refuses_a_non_empty_folder_and_unknown_data(tmp_path):
    (tmp_path / "busy").mkdir()
    (tmp_path / "busy" / "keep.txt").write_text("mine")
    res = runner.invoke(app, ["demo", "--out", str(tmp_path / "busy")])
    assert res.exit_code == 2 and "not empty" in res.output
    assert (tmp_path / "busy" / "keep.txt").read_text() == "mine"
    (tmp_path / "junk").mkdir()
    res = runner.invoke(app, ["demo", "--out", str(tmp_path / "new"), "--data", str(tmp_path / "junk")])
    assert res.exit_code == 2 and "neither ETH/UCY" in res.output
    assert not (tmp_path / "new").exists()
