"""The working-folder convention through the CLI, each test in a fresh folder (tmp_path + chdir): the usage
lines as written (`amd preprocess nuscenes`, `amd train --ablation noDCL`, `amd predict scene.parquet`), every
default, and every refusal (no data set, two data sets, no run and no shipped model)."""

from __future__ import annotations

import json
import types
from pathlib import Path

import pytest
from typer.testing import CliRunner

from amdcli.cli import app
from amdcli.data.synthetic import write_synthetic_root
from amdcli.train.run import train_config_for
from amdcli.workspace.runs import new_run_dir, resume_run_dir, run_base
from conftest import real_data
from test_preprocess_nuscenes_cli import scene_rows, write_agentformer
from test_train_fixtures import TINY
from bad_input import one_error_line as _one_error

runner = CliRunner()
SHORT = [a for kv in TINY + ["epochs=1", "contrastive.queue_size=16", "data.limit_val=16"] for a in ("--set", kv)]
TARGETS = tuple((a, f) for a in (1, 2) for f in range(7, 15))        # 16 targets per scene




@pytest.fixture
def fresh(tmp_path, monkeypatch):
    """A fresh working folder with no raw data in any usual place and no shipped models."""
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    for env in ("NUSCENES_DATAROOT", "ETH_UCY_ROOT"):
        monkeypatch.delenv(env, raising=False)
    monkeypatch.setattr("amdcli.workspace.raw_roots.RAW_ROOTS",
                        {"nuscenes": ("NUSCENES_DATAROOT", ("~/nuscenes", "nuscenes")),
                         "eth-ucy": ("ETH_UCY_ROOT", ("datasets", "~/eth_ucy"))})
    monkeypatch.setattr("amdcli.artifact.index.for_data", lambda dataset, scene: None)  # no shipped model fits
    return work


def _nuscenes_raw(tmp_path: Path) -> Path:
    rows = scene_rows(targets=TARGETS)
    # scene-0302 falls in the validation hold-out of train (train/parts.py), the other three train
    return write_agentformer(tmp_path / "nus-raw", {"train/scene-0301": rows, "train/scene-0302": rows,
                                                    "train/scene-0303": rows, "train/scene-0304": rows,
                                                    "val/scene-0003": rows})


def test_usage_lines_preprocess_train_predict_in_a_fresh_folder(fresh, tmp_path, monkeypatch):
    monkeypatch.setenv("NUSCENES_DATAROOT", str(_nuscenes_raw(tmp_path)))
    res = runner.invoke(app, ["preprocess", "nuscenes", "--workers", "1"])
    assert res.exit_code == 0, res.output
    assert json.loads(Path("data/nuscenes/manifest.json").read_text())["dataset"] == "nuscenes"

    res = runner.invoke(app, ["train", "--ablation", "noDCL", *SHORT])
    assert res.exit_code == 0, res.output
    run = Path("runs/nuscenes-noDCL")
    marker = json.loads((run / "run.json").read_text())
    assert marker["dataset"] == "nuscenes" and marker["train_part"] == "train" and marker["ablation"] == "noDCL"
    assert (run / "best.pt").is_file() and marker["history_steps"] == 5 and marker["dt_s"] == 0.5

    res = runner.invoke(app, ["train", "--ablation", "noDCL", *SHORT])       # the same again: a numbered run
    assert res.exit_code == 0, res.output
    assert (Path("runs/nuscenes-noDCL-2") / "run.json").is_file()
    assert resume_run_dir("nuscenes-noDCL") == Path("runs/nuscenes-noDCL-2")

    res = runner.invoke(app, ["predict", "data/nuscenes/val"])              # the newest fitting run
    assert res.exit_code == 0, res.output
    assert "using run runs/nuscenes-noDCL-2" in res.output
    assert Path("preds/val-nuscenes-noDCL-2.parquet").is_file()

    _write_scene(Path("scene.csv"), vehicles=True)
    res = runner.invoke(app, ["predict", "scene.csv"])
    assert res.exit_code == 0, res.output
    assert "no lanes" in res.output and Path("scene.predictions.parquet").is_file()

    res = runner.invoke(app, ["evaluate", "--set", "figures=false"])       # preds/ against data/nuscenes
    assert res.exit_code == 0, res.output
    assert Path("report/report.md").is_file()


def _write_scene(path: Path, vehicles: bool) -> None:
    """Three agents moving along x at 2 Hz for 3 s (a nuScenes-rate scene)."""
    lines = ["timestamp,agent_id,x,y,agent_type"]
    for i in range(7):
        for a, v in enumerate((8.0, 10.0, 1.0)):
            lines.append(f"{i * 0.5},{a},{10 + v * i * 0.5},{50 + 3.5 * a},{'vehicle' if vehicles else 'pedestrian'}")
    path.write_text("\n".join(lines) + "\n")


def test_each_data_set_trains_at_its_own_defaults():
    def config(dataset, overrides=()):
        return train_config_for(Path("nowhere"), None, list(overrides), False, dataset)

    nus, eth = config("nuscenes"), config("eth-ucy")
    assert nus.model.num_modes == 10 and eth.model.num_modes == 20
    assert config("nuscenes", ["model.num_modes=6"]).model.num_modes == 6
    assert nus.optim.lr == 4e-3 and eth.optim.lr == 2e-3
    assert config("nuscenes", ["optim.lr=5e-4"]).optim.lr == 5e-4
    assert nus.contrastive.augment.random_mirror and nus.contrastive.augment.p_apply == 0.5   # merged, not replaced
    assert not eth.contrastive.augment.random_mirror and eth.data.max_neighbors == 4
    assert eth.model.refine and not nus.model.refine and not config("eth-ucy", ["model.refine=false"]).model.refine
    assert not config("nuscenes", ["contrastive.augment.random_mirror=false"]).contrastive.augment.random_mirror


def test_preprocess_says_where_it_looked(fresh):
    _one_error(runner.invoke(app, ["preprocess", "nuscenes"]), "no raw nuscenes data found", "NUSCENES_DATAROOT",
               "nuscenes", str(Path("~/nuscenes").expanduser()))
    _one_error(runner.invoke(app, ["preprocess", "eth-ucy"]), "no raw eth-ucy data found", "ETH_UCY_ROOT",
               "datasets")


def test_preprocess_eth_ucy_from_its_environment_variable_writes_data_eth_ucy(fresh, tmp_path, monkeypatch):
    raw = tmp_path / "eth-raw" / "zara1"
    text = real_data("eth_ucy", "zara1", "test", "crowds_zara01.txt")
    for subset in ("train", "val", "test"):
        (raw / subset).mkdir(parents=True)
        (raw / subset / "z.txt").write_text("\n".join(text.read_text().splitlines()[:600]) + "\n")
    monkeypatch.setenv("ETH_UCY_ROOT", str(raw.parent))
    res = runner.invoke(app, ["preprocess", "eth-ucy", "--workers", "1"])
    assert res.exit_code == 0, res.output
    assert (Path("data/eth-ucy") / "zara1" / "test" / "agents.parquet").is_file()


def test_train_refuses_no_data_set_and_two_data_sets(fresh):
    _one_error(runner.invoke(app, ["train"]), "no preprocessed data set in data/", "amd preprocess nuscenes")
    write_synthetic_root(Path("data/a"), {"train": 8})
    write_synthetic_root(Path("data/b"), {"train": 8})
    _one_error(runner.invoke(app, ["train"]), "several preprocessed data sets", "data/a", "data/b")


def test_predict_refuses_when_no_run_and_no_shipped_model_fits(fresh):
    write_synthetic_root(Path("data/syn"), {"test": 8})
    _one_error(runner.invoke(app, ["predict", "data/syn/test"]), "no model fits this input", "runs/",
               "shipped model")
    _write_scene(Path("scene.csv"), vehicles=False)
    _one_error(runner.invoke(app, ["predict", "scene.csv"]), "no model fits this input", "eth-ucy")


def test_predict_falls_back_to_the_shipped_model(fresh, monkeypatch, tmp_path):
    write_synthetic_root(Path("data/syn"), {"train": 48, "test": 8})
    res = runner.invoke(app, ["train", "--out", str(tmp_path / "elsewhere"), *SHORT])
    assert res.exit_code == 0, res.output
    shipped = types.SimpleNamespace(name="tiny-zoo", path=tmp_path / "elsewhere" / "best.pt")
    monkeypatch.setattr("amdcli.artifact.index.for_data", lambda dataset, scene: shipped)
    res = runner.invoke(app, ["predict", "data/syn/test", "--out", "p.parquet"])
    assert res.exit_code == 0, res.output
    assert "using shipped model tiny-zoo" in res.output


def test_cluster_and_evaluate_refuse_with_nothing_to_work_on(fresh):
    _one_error(runner.invoke(app, ["cluster"]), "no finished run in runs/", "amd train")
    _one_error(runner.invoke(app, ["evaluate"]), "no predictions in preds/", "amd predict")


def test_run_folder_names(tmp_path):
    assert run_base("nuscenes", "train", "full") == "nuscenes-full"
    assert run_base("eth-ucy", "zara1/train", "noDCL") == "eth-ucy-zara1-noDCL"
    runs = tmp_path / "runs"
    assert new_run_dir("x-full", runs) == runs / "x-full"
    (runs / "x-full").mkdir(parents=True)
    assert new_run_dir("x-full", runs) == runs / "x-full"                  # empty: still free
    (runs / "x-full" / "config.toml").write_text("")
    assert new_run_dir("x-full", runs) == runs / "x-full-2"
    with pytest.raises(Exception, match="nothing to resume"):
        resume_run_dir("x-full", runs)
