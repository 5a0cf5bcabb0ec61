"""amdcli.api: the Python API gives the predictions `amd predict` writes, for raw tracks and for a part."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

import amdcli.api as amd
from amdcli.cli import app
from amdcli.data.synthetic import write_synthetic_root
from amdcli.errors import AmdInputError

ZARA1 = Path(__file__).resolve().parents[1] / "amdcli" / "zoo" / "models" / "eth-ucy-zara1.amdw"


def _tracks() -> pa.Table:
    t = np.arange(10) * 0.4
    return pa.table({"timestamp": np.r_[t, t, t[:4]], "agent_id": ["7"] * 10 + ["b"] * 10 + ["c"] * 4,
                     "x": np.r_[1.3 * t, 0.9 * t + 3, t[:4]], "y": np.r_[0.1 * t ** 2, np.ones(10), np.zeros(4)]})


def _same(a: pa.Table, b: pa.Table) -> None:
    assert a.column_names == b.column_names
    for name in a.column_names:
        assert a.column(name).equals(b.column(name)), name
    assert a.schema.metadata == b.schema.metadata


@pytest.mark.parametrize("model, cli", [("cv", ["--model", "cv"]), (ZARA1, ["--checkpoint", str(ZARA1)])],
                         ids=["cv", "shipped"])
def test_api_and_cli_give_the_same_predictions_for_raw_tracks(tmp_path, model, cli):
    scene = tmp_path / "scene.parquet"
    pq.write_table(_tracks(), scene)
    res = CliRunner().invoke(app, ["predict", str(scene), *cli, "--out", str(tmp_path / "cli.parquet")])
    assert res.exit_code == 0, res.output
    written = pq.read_table(tmp_path / "cli.parquet")
    predictor = amd.load(model)
    _same(predictor.predict(scene), written)                          # the file
    from_table = predictor.predict(_tracks(), scene="scene")          # the table in memory: only its source differs
    assert from_table.column_names == written.column_names
    for name in written.column_names:
        assert from_table.column(name).equals(written.column(name)), name
    assert set(written.column("agent_id").to_pylist()) == {"7", "b"}  # c has too short a history
    assert set(written.column("agent_type").to_pylist()) == {"pedestrian"}


def test_api_predicts_a_part_like_the_cli(tmp_path):
    part = write_synthetic_root(tmp_path / "data", {"test": 6}) / "test"
    res = CliRunner().invoke(app, ["predict", str(part), "--model", "kalman", "--out", str(tmp_path / "k.parquet")])
    assert res.exit_code == 0, res.output
    _same(amd.load("kalman").predict(part), pq.read_table(tmp_path / "k.parquet"))


def test_dataframes_and_options():
    class PolarsLike:                                                 # what the API uses of a polars DataFrame
        def to_arrow(self):
            return _tracks()

    a = amd.load(ZARA1, ranking="probability", mirror="off").predict(PolarsLike())
    assert b'"ranking": "probability"' in a.schema.metadata[b"amdcli"]
    with pytest.raises(AmdInputError, match="unknown ranking"):
        amd.load(ZARA1, ranking="sideways")


def test_pandas_dataframe():
    pytest.importorskip("pandas")
    _same(amd.load("cv").predict(_tracks().to_pandas()), amd.load("cv").predict(_tracks()))


def test_bad_models_and_inputs(tmp_path):
    with pytest.raises(AmdInputError, match="without best.pt"):
        amd.load(tmp_path)
    with pytest.raises(TypeError, match="DataFrame"):
        amd.load("cv").predict(42)


def test_the_user_examples_run(tmp_path, monkeypatch, capsys):
    """examples/predict_in_python.py and examples/predict_your_csv.sh, with the shipped all-scenes model."""
    import os
    import subprocess

    from example_scripts import EXAMPLES, load_example

    monkeypatch.delenv("AMD_ZOO_DIR", raising=False)
    load_example("predict_in_python").main([])
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 2 and lines[0].startswith("anna (pedestrian), seen at 3.6 s: at 8.4 s near")
    env = {k: v for k, v in os.environ.items() if k != "AMD_ZOO_DIR"}
    proc = subprocess.run(["bash", str(EXAMPLES / "predict_your_csv.sh"), "", str(tmp_path / "out")],
                          capture_output=True, text=True, env=env, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert {p.name for p in (tmp_path / "out").iterdir()} == {
        "my_tracks.csv", "my_tracks.predictions.parquet", "my_tracks.predictions.png", "my_tracks.predictions.config.toml"}
    assert "predictions" in proc.stdout
