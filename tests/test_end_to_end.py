"""Every stage in order through the CLI on a small slice of real ETH/UCY (hotel split), then evaluate:
the report's table structure, and CV's numbers against a computation straight from the raw text files."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
from typer.testing import CliRunner

from amdcli.cli import app
from tests.conftest import real_data

runner = CliRunner()
LINES = {"train": 700, "val": 250, "test": 500}   # first lines of one file per subset (a few hundred windows)


def _slice(raw: Path, tmp: Path) -> Path:
    files = {"train": "crowds_zara01_train.txt", "val": "crowds_zara01_val.txt", "test": "biwi_hotel.txt"}
    for subset, name in files.items():
        d = tmp / "raw" / "hotel" / subset
        d.mkdir(parents=True)
        lines = (raw / "hotel" / subset / name).read_text().splitlines()[: LINES[subset]]
        (d / name).write_text("\n".join(lines) + "\n")
    return tmp / "raw"


def _ok(args: list[str]) -> str:
    res = runner.invoke(app, args)
    assert res.exit_code == 0, (args, res.output, res.exception)
    return res.output


def _cv_from_raw(path: Path, sample_ids: list[str]) -> tuple[float, float]:
    """Mean ADE/FDE of constant velocity (last step) for each sample "hotel/test/<file>/<frame>/<ped>"."""
    rows = np.loadtxt(path)
    pos = {(int(f), int(float(p))): (x, y) for f, p, x, y in rows}
    ades, fdes = [], []
    for sid in sample_ids:
        frame, ped = (int(v) for v in sid.split("/")[-2:])
        now, before = np.array(pos[(frame, ped)]), np.array(pos[(frame - 10, ped)])
        gt = np.array([pos[(frame + 10 * k, ped)] for k in range(1, 13)])
        pred = now + np.arange(1, 13)[:, None] * (now - before)
        err = np.hypot(*(pred - gt).T)
        ades.append(err.mean())
        fdes.append(err[-1])
    return float(np.mean(ades)), float(np.mean(fdes))


def test_every_stage_then_evaluate(tmp_path):
    raw = _slice(real_data("eth_ucy"), tmp_path)
    data, run, preds, report = tmp_path / "data", tmp_path / "run", tmp_path / "preds", tmp_path / "report"
    _ok(["preprocess", "eth-ucy", str(raw), "--out", str(data)])
    _ok(["label-tail", str(data), "--no-figures"])
    _ok(["train", str(data), "--train-part", "hotel/train", "--out", str(run), "--epochs", "1", "--batch-size", "32",
         "--quiet", "--set", "model.hidden_dim=16", "--set", "model.embedding_dim=16", "--set",
         "contrastive.queue_size=64", "--set", "contrastive.top_k=16", "--set", "contrastive.n_clusters=4"])
    _ok(["cluster", str(run), "--data", str(data), "--quiet", "--set", "tsne_samples=50"])
    assert (run / "clusters" / "clusters.parquet").is_file()
    test = data / "hotel" / "test"
    _ok(["predict", str(test), "--checkpoint", str(run / "best.pt"), "--out", str(preds / "amd.parquet")])
    _ok(["predict", str(test), "--model", "cv", "--out", str(preds / "cv.parquet")])
    out = _ok(["evaluate", str(preds / "amd.parquet"), str(preds / "cv.parquet"), "--data", str(test),
               "--out", str(report), "--set", "figure_cases=2"])
    assert "Table 1" in out and "Table 5" in out

    tables = {t["key"]: t for t in json.loads((report / "report.json").read_text())["tables"]}
    assert list(tables) == ["table1", "table2", "table3", "table4", "table5", "overall"]
    assert tables["table1"]["columns"] == ["model", "Top 1%", "Top 2%", "Top 3%", "Top 4%", "Top 5%", "Rest", "All"]
    assert [r[0] for r in tables["table1"]["rows"]] == ["amd", "cv"]
    assert tables["table5"]["columns"] == ["model", "HOTEL", "AVG"]
    assert tables["table4"]["rows"][0][:2] == ["amd", 20] and tables["table4"]["rows"][1][:2] == ["cv", 1]

    with open(report / "report.csv") as f:
        records = list(csv.DictReader(f))
    cv_all = [r for r in records if r["model"] == "cv" and r["subset"] == "all" and r["k"] == "1"]
    assert len(cv_all) == 1
    from amdcli.predict.predictions_io import load_predictions

    ids = list(load_predictions(preds / "cv.parquet").sample_id)
    assert int(cv_all[0]["n"]) == len(ids) > 20
    ade, fde = _cv_from_raw(raw / "hotel" / "test" / "biwi_hotel.txt", ids)
    assert abs(float(cv_all[0]["minADE"]) - ade) < 1e-4 and abs(float(cv_all[0]["minFDE"]) - fde) < 1e-4
    cell = tables["table5"]["rows"][1]
    assert cell[1] == f"{ade:.2f}/{fde:.2f}" == cell[2]
    assert sorted(p.name for p in (report / "figures").iterdir()) == ["amd_tail.png", "amd_worst.png",
                                                                     "cv_tail.png", "cv_worst.png"]
