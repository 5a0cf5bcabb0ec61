"""`amd train` through the CLI: options map onto config keys; bad input is one line and exit code 2."""

from __future__ import annotations

import sys

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

import pyarrow as pa
import pyarrow.parquet as pq
import pytest
import torch
from typer.testing import CliRunner

from amdcli.cli import app
from amdcli.data.schema import with_metadata
from amdcli.data.synthetic import write_synthetic_root
from test_train_fixtures import TINY
from bad_input import one_error_line as _one_error_line

runner = CliRunner()
SETS = [a for kv in TINY + ["epochs=1"] for a in ("--set", kv)]


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    return write_synthetic_root(tmp_path_factory.mktemp("syn") / "data", {"train": 96, "val": 32})


@pytest.fixture(scope="module")
def run(data, tmp_path_factory):
    out = tmp_path_factory.mktemp("cli") / "run"
    res = runner.invoke(app, ["train", str(data), "--out", str(out), *SETS, "--lambda1", "0.5", "--lambda2",
                              "0.2", "--m-early", "0.9", "--m-mid", "0.95", "--m-late", "0.99", "--ablation", "noIC"])
    assert res.exit_code == 0, res.output
    return out




def test_table8_options_and_ablation_reach_the_resolved_config(run):
    cfg = tomllib.loads((run / "config.toml").read_text())
    assert cfg["loss"]["lambda1"] == 0.5 and cfg["loss"]["lambda2"] == 0.2
    assert (cfg["contrastive"]["m_early"], cfg["contrastive"]["m_mid"], cfg["contrastive"]["m_late"]) == (0.9, 0.95, 0.99)
    # the defaults are saved resolved: which parts the run trained and validated on
    assert cfg["ablation"] == "noIC" and (cfg["data"]["train_part"], cfg["data"]["val_part"]) == ("train", "val")
    assert {p.name for p in run.iterdir()} >= {"config.toml", "metrics.csv", "last.pt", "best.pt",
                                               "pseudo_labels.parquet", "loss_curve.png"}


def test_unknown_config_key(data, tmp_path):
    res = runner.invoke(app, ["train", str(data), "--out", str(tmp_path / "r"), "--set", "optim.lrr=1"])
    _one_error_line(res, "unknown config key 'optim.lrr'")
    assert not (tmp_path / "r").exists()


def test_unknown_schema(tmp_path):
    root = write_synthetic_root(tmp_path / "data", {"train": 8})
    table = with_metadata(pa.table({"sample_id": ["a"], "score": [1.0]}), "tails", "label-tail")
    pq.write_table(table, root / "train" / "agents.parquet")
    res = runner.invoke(app, ["train", str(root), "--out", str(tmp_path / "r")])
    _one_error_line(res, "agents.parquet", "is a 'tails' table")
    pq.write_table(pa.table({"x": [1]}), root / "train" / "agents.parquet")
    _one_error_line(runner.invoke(app, ["train", str(root), "--out", str(tmp_path / "r")]), "no amdcli metadata")


def test_resume_checks(data, run, tmp_path):
    import shutil

    copy = tmp_path / "run"
    shutil.copytree(run, copy)
    res = runner.invoke(app, ["train", str(data), "--out", str(copy), "--resume", "--set", "model.hidden_dim=32"])
    _one_error_line(res, "last.pt", "architecture does not match", "model.hidden_dim: checkpoint 16 vs config 32")
    res = runner.invoke(app, ["train", str(data), "--out", str(copy), "--resume", "--ablation", "full"])
    _one_error_line(res, "ablation 'noIC'")
    _one_error_line(runner.invoke(app, ["train", str(data), "--out", str(copy), *SETS]), "--resume", "--overwrite")
    _one_error_line(runner.invoke(app, ["train", str(data), "--out", str(tmp_path / "new"), "--resume"]),
                    "nothing to resume")
    # more epochs on resume: continues from epoch 1 of the saved run
    res = runner.invoke(app, ["train", str(data), "--out", str(copy), "--resume", "--epochs", "2"])
    assert res.exit_code == 0, res.output
    assert len((copy / "metrics.csv").read_text().splitlines()) == 3
    assert f"resuming {copy} from last.pt: epoch 2 of 2, step" in " ".join(res.stderr.split())


def test_an_interrupted_run_says_the_exact_command_that_continues_it(data, tmp_path):
    from amdcli.train.loop import fit
    from amdcli.train.run_folder import resume_command

    def stop(step):
        if step == 3:
            raise KeyboardInterrupt

    import amdcli.train.run as run_module

    original = run_module.fit
    run_module.fit = lambda *a, **k: fit(*a, **{**k, "on_step": stop})
    try:
        res = runner.invoke(app, ["train", str(data), "--out", str(tmp_path / "r"), *SETS, "--set",
                                  "checkpoint_every=2", "--set", "processes=1"])
    finally:
        run_module.fit = original
    assert res.exit_code == 130
    want = resume_command(data, tmp_path / "r")
    assert f"interrupted; continue with: {want}" in " ".join(res.stderr.split()) and "..." not in want


def test_foreign_checkpoint_is_refused_without_unpickling(run, tmp_path):
    from amdcli.errors import AmdInputError
    from amdcli.artifact.load import load_model

    class Boom:
        def __reduce__(self):
            return (exec, ("raise SystemExit('unpickled!')",))

    evil = tmp_path / "evil.pt"
    torch.save({"format": "amdcli-checkpoint", "x": Boom()}, evil)
    with pytest.raises(AmdInputError, match="not an amdcli checkpoint"):
        load_model(evil)
    torch.save({"model": {}}, tmp_path / "plain.pt")
    with pytest.raises(AmdInputError, match="no amdcli format marker"):
        load_model(tmp_path / "plain.pt")
    model, meta = load_model(run)                                  # a run folder: its best.pt
    assert meta["checkpoint"].endswith("best.pt") and meta["ablation"] == "noIC"


def test_init_labels_must_cover_the_training_samples(data, tmp_path):
    table = with_metadata(pa.table({"sample_id": ["nope"], "cluster": pa.array([0], pa.int64()),
                                    "distance": [0.0]}), "clusters", "cluster")
    pq.write_table(table, tmp_path / "clusters.parquet")
    res = runner.invoke(app, ["train", str(data), "--out", str(tmp_path / "r"), *SETS,
                              "--init-labels", str(tmp_path / "clusters.parquet")])
    _one_error_line(res, "clusters.parquet", "has no cluster for 96 of the 96 training samples")
    assert not (tmp_path / "r").exists()


def test_refused_runs_write_nothing(data, tmp_path):
    for extra in (["--set", "batch_size=4096"],                 # a large queue is clamped instead
                  ["--ablation", "nope"], ["--val-part", "holdout:no-such-scene"]):
        res = runner.invoke(app, ["train", str(data), "--out", str(tmp_path / "r"), *SETS, *extra])
        assert res.exit_code == 2, res.output
        assert not (tmp_path / "r").exists()
