"""The small things users expect: --version, completion, `amd info`, help without <bool>, a tiny run's
MoCo queue clamped with a note, and the nuScenes prediction challenge's JSON."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

import amdcli
from amdcli.cli import app
from amdcli.data.synthetic import write_synthetic_root
from amdcli.info import describe
from test_train_fixtures import TINY

runner = CliRunner()


def test_version_and_completion():
    res = runner.invoke(app, ["--version"])
    assert res.exit_code == 0 and res.output.strip() == f"amd (amdcli) {amdcli.__version__}"
    res = runner.invoke(app, ["--help"])
    assert "--install-completion" in res.output and "--show-completion" in res.output


def test_help_lists_the_commands_in_pipeline_order():
    res = runner.invoke(app, ["--help"], env={"COLUMNS": "120"})
    found = [line.split()[1] for line in res.output.splitlines()
             if len(line.split()) > 1 and line.split()[1] in ("preprocess", "label-tail", "train", "cluster",
                                                              "predict", "evaluate")]
    assert found == ["preprocess", "label-tail", "train", "cluster", "predict", "evaluate"]


def test_flags_have_no_bool_type_but_show_their_default():
    res = runner.invoke(app, ["label-tail", "--help"], env={"COLUMNS": "120"})
    assert res.exit_code == 0
    assert "<bool>" not in res.output and "--overwrite" in res.output and "[default: figures]" in res.output


def test_info_on_every_kind_of_path(tmp_path):
    root = write_synthetic_root(tmp_path / "data", {"a/train": 12, "a/test": 8})
    assert runner.invoke(app, ["label-tail", str(root / "a" / "test"), "--no-figures"]).exit_code == 0
    data = describe(root)
    assert data.kind == "preprocessed data set" and ("schema version", "1") in data.rows
    assert data.tables[0][2] == [["a/train", 12, 48, "-", "no"], ["a/test", 8, 32, "-", "yes"]]
    part = dict(describe(root / "a" / "test").rows)
    assert part["samples"] == "8" and part["tails.parquet"] == "yes" and part["history / future steps"] == "8 / 12"
    tails = describe(root / "a" / "test" / "tails.parquet")
    assert tails.kind == "tails table (Parquet)" and dict(tails.rows)["rows"] == "8"
    res = runner.invoke(app, ["info", str(root)], env={"COLUMNS": "80"})
    assert res.exit_code == 0 and "preprocessed data set" in res.output and "a/train" in res.output
    bad = runner.invoke(app, ["info", str(tmp_path)])
    assert bad.exit_code == 2 and "not a folder amdcli wrote" in bad.output


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    """A run on 40 samples with the default queue (4096 >> 40): clamped, not refused."""
    tmp = tmp_path_factory.mktemp("tiny")
    root = write_synthetic_root(tmp / "data", {"train": 40})
    sets = [a for kv in [k for k in TINY if not k.startswith(("contrastive.queue_size", "data.limit"))]
            + ["epochs=1", "batch_size=16", "val_every=1"] for a in ("--set", kv)]
    res = runner.invoke(app, ["train", str(root), "--out", str(tmp / "run"), *sets])
    return root, tmp / "run", res


def test_tiny_run_clamps_the_queue_with_a_note(tiny_run):
    _, run, res = tiny_run
    assert res.exit_code == 0, res.output
    assert "note: 40 training samples: contrastive.queue_size 4096 -> 20" in res.output
    assert "queue_size = 20" in (run / "config.toml").read_text()
    info = dict(describe(run).rows)
    assert info["contrastive.queue_size"] == "20" and info["best.pt"] == "yes"
    assert describe(run).tables[0][0].startswith("metrics.csv")
    assert describe(run / "best.pt").kind == "AMD checkpoint"
    assert info["predicts by"].startswith("recipe.toml: ranking coverage")
    recipe = describe(run / "recipe.toml")
    assert recipe.kind.startswith("prediction recipe") and dict(recipe.rows)["ranking"] == "coverage"
    config = dict(describe(run / "config.toml").rows)
    assert config["contrastive.queue_size"] == "20"


def test_challenge_json_from_the_devkit_layout(tmp_path):
    from nuscenes.eval.prediction.data_classes import Prediction
    from nuscenes.eval.prediction.splits import get_prediction_challenge_split

    from nuscenes_official_fixture import write_official_fixture

    raw = write_official_fixture(tmp_path / "nus")
    assert runner.invoke(app, ["preprocess", "nuscenes", str(raw), "--out", str(tmp_path / "d")]).exit_code == 0
    res = runner.invoke(app, ["predict", str(tmp_path / "d" / "mini_val"), "--model", "cv",
                              "--out", str(tmp_path / "p.parquet"), "--format", "nuscenes-challenge"])
    assert res.exit_code == 0, res.output
    entries = json.loads((tmp_path / "p.json").read_text())
    tokens = get_prediction_challenge_split("mini_val", dataroot=str(raw))
    assert [f"{e['instance']}_{e['sample']}" for e in entries] == tokens
    for e in entries:
        p = Prediction.deserialize(e)                      # the devkit's own validation
        assert p.prediction.shape == (1, 12, 2) and p.probabilities.tolist() == [1.0]
        assert p.serialize() == e


def test_challenge_format_refuses_data_without_tokens(tmp_path):
    root = write_synthetic_root(tmp_path / "data", {"test": 8})
    res = runner.invoke(app, ["predict", str(root / "test"), "--model", "cv", "--out", str(tmp_path / "p.parquet"),
                              "--format", "nuscenes-challenge"])
    assert res.exit_code == 2 and "official" in res.output and not (tmp_path / "p.parquet").exists()
    res = runner.invoke(app, ["predict", str(root / "test"), "--model", "cv", "--format", "xml"])
    assert res.exit_code == 2


def test_info_knows_every_file_kind_amdcli_reads_or_writes(tmp_path):
    """A raw track file, a shipped .amdw and a report.json, besides the stages' own files."""
    from pathlib import Path

    from typer.testing import CliRunner

    from amdcli.cli import app

    run = CliRunner()
    tracks = tmp_path / "walk.csv"
    tracks.write_text("timestamp,agent_id,x,y\n" + "".join(f"{0.4 * i:.1f},a,{0.5 * i},0\n" for i in range(9)))
    res = run.invoke(app, ["info", str(tracks)])
    assert res.exit_code == 0 and "raw track file" in res.output and "0.4 s" in res.output, res.output
    amdw = Path(__file__).resolve().parents[1] / "amdcli" / "zoo" / "models" / "eth-ucy-zara1.amdw"
    res = run.invoke(app, ["info", str(amdw)])
    assert res.exit_code == 0 and "shipped model" in res.output and "8 + 12 steps of 0.4 s" in res.output
    (tmp_path / "rep").mkdir()
    (tmp_path / "rep" / "report.json").write_text('{"tables": [{"key": "table4"}], "figures": [], "inputs": []}')
    res = run.invoke(app, ["info", str(tmp_path / "rep" / "report.json")])
    assert res.exit_code == 0 and "evaluation report" in res.output and "table4" in res.output
    (tmp_path / "rep" / "report.html").write_text("<html></html>")
    res = run.invoke(app, ["info", str(tmp_path / "rep" / "report.html")])
    assert res.exit_code == 0 and "open it in a browser" in res.output
    (tmp_path / "bad.toml").write_text("a = [")
    res = run.invoke(app, ["info", str(tmp_path / "bad.toml")])
    assert res.exit_code == 2 and "not valid TOML" in res.output
    (tmp_path / "x.txt").write_text("?")
    res = run.invoke(app, ["info", str(tmp_path / "x.txt")])
    assert res.exit_code == 2 and "a track file, .parquet, .pt, .amdw" in res.output


def test_device_auto_is_cuda_where_present(monkeypatch):
    import torch

    from amdcli.device import auto_device, resolve_device

    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    assert auto_device("auto") == "cpu" and resolve_device("auto") == torch.device("cpu")
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    assert auto_device("auto") == "cuda" and auto_device("cpu") == "cpu"
