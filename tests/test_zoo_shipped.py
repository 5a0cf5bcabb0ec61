"""Every model shipped in amdcli/zoo/models/index.json: it is listed with the right checksum, loads with
weights_only, fits its data contract, and reproduces its recorded check metrics on a slice of its test data
(the check's scenes preprocessed again from ../shared/data with the contract's parameters).

With no model shipped yet the per-model test is skipped, saying so; the index checks still run."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from amdcli.predict.predictors import AMDPredictor
from amdcli.artifact.load import load_model
from amdcli.zoo.check import preprocess_slice, rescore
from amdcli.artifact.index import INDEX, INDEX_FORMAT, PACKAGE_ZOO, ZOO_ENV, list_models
from amdcli.artifact.shipped_file import SHIPPED_SUFFIX, file_sha256
from conftest import SHARED_DATA, real_data

SHIPPED = list_models(PACKAGE_ZOO)
RAW_DEFAULT = {"eth-ucy": "eth_ucy", "nuscenes": "nuscenes_pred_agentformer"}
ENTRY_KEYS = {"name", "file", "sha256", "bytes", "dataset", "scene", "contract", "provenance", "metrics"}


def test_index_is_well_formed_and_lists_every_shipped_file():
    data = json.loads((PACKAGE_ZOO / INDEX).read_text())
    assert data["format"] == INDEX_FORMAT and data["version"] == 1
    names = [e["name"] for e in data["models"]]
    assert len(names) == len(set(names))
    for e in data["models"]:
        assert ENTRY_KEYS <= set(e), e["name"]
        assert (PACKAGE_ZOO / e["file"]).is_file() and file_sha256(PACKAGE_ZOO / e["file"]) == e["sha256"]
    files = {p.name for p in PACKAGE_ZOO.glob(f"*{SHIPPED_SUFFIX}")}
    assert files == {e["file"] for e in data["models"]}, "a shipped file without an index entry (or the reverse)"
    assert sum(e["bytes"] for e in data["models"]) < 50e6


def test_shipped_files_are_package_data_and_not_ignored():
    try:
        import tomllib
    except ImportError:  # pragma: no cover - Python 3.10
        import tomli as tomllib

    pyproject = tomllib.loads((Path(__file__).resolve().parents[1] / "pyproject.toml").read_text())
    globs = pyproject["tool"]["setuptools"]["package-data"]["amdcli.zoo"]
    assert "models/index.json" in globs and f"models/*{SHIPPED_SUFFIX}" in globs


@pytest.mark.parametrize("model", SHIPPED or [pytest.param(None, marks=pytest.mark.skip(
    reason="no model shipped yet: amdcli/zoo/models/index.json lists none (tools/ship_model.py adds one)"))],
    ids=[m.name for m in SHIPPED] or ["none"])
def test_shipped_model_loads_fits_its_contract_and_reproduces_its_check(model, tmp_path, monkeypatch):
    monkeypatch.delenv(ZOO_ENV)                                             # the package's own zoo
    net, meta = load_model(model.name)                                      # by name: checksum + weights_only
    c = model.contract
    assert meta["shipped"] == model.name and (meta["history_steps"], meta["future_steps"]) == (
        c["history_steps"], c["future_steps"])
    assert meta["config"]["model"]["num_modes"] == c["num_modes"]
    assert sum(p.numel() for p in net.parameters()) > 0
    assert model.metrics["records"] and model.metrics["parts"], "no recorded test metrics"
    assert {"commit", "train_part", "val_part", "schedule", "seed"} <= set(model.provenance)
    assert model.metrics["check"]["part"] in model.metrics["parts"]
    raw = c["preprocess"].get("raw")
    raw = raw if raw and (SHARED_DATA / raw).is_dir() else RAW_DEFAULT.get(c["dataset"], raw)
    part = preprocess_slice(c, model.metrics["check"], real_data(raw), tmp_path)
    check = model.metrics["check"]
    got = rescore(AMDPredictor(model.path), part, check)
    for metric, by_k in check["scores"].items():
        for k, value in by_k.items():
            assert abs(got[metric][k] - value) <= check["tolerance_m"], (model.name, metric, k, got[metric][k], value)
