"""Ensembles (amdcli/model/ensemble.py): the pooled mixture by hand, two copies of one model predicting as the
model, `amd predict` with several --checkpoint, and an ensemble shipped as one zoo file (weights_only, checksums
of every member, the slice check, re-scoring)."""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch
from typer.testing import CliRunner

from amdcli.cli import app
from amdcli.data.samples import SampleSet
from amdcli.data.synthetic import write_synthetic_root
from amdcli.errors import AmdInputError
from amdcli.evaluate.run import EvaluateConfig, run_evaluate
from amdcli.model.amd import AMDModel
from amdcli.model.config import ModelConfig
from amdcli.model.ensemble import ModelEnsemble
from amdcli.predict.predictions_io import load_predictions
from amdcli.predict.predictors import AMDPredictor
from amdcli.predict.run import PredictConfig, forecast, load_samples, run_predict
from amdcli.preprocess.eth_ucy import EthUcyConfig, preprocess_eth_ucy
from amdcli.preprocess.example import write_example
from amdcli.artifact.load import load_model
from amdcli.train.run import run_training
from amdcli.zoo import get
from amdcli.artifact.index import ZOO_ENV
from example_scripts import load_example as _load

_pack = _load("zoo_pack")
rescore_shipped, ship_run = _pack.rescore_shipped, _pack.ship_run
from amdcli.artifact.shipped_file import stored_weights
from example_scripts import load_example
from test_train_fixtures import TINY

runner = CliRunner()
NAME = "tiny-ensemble"


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Two tiny runs (seeds 3 and 4) on the example ETH/UCY data (split plaza), the test part."""
    tmp = tmp_path_factory.mktemp("ensemble")
    data = tmp / "data"
    preprocess_eth_ucy(write_example(tmp / "raw"), data, EthUcyConfig(workers=1), quiet=True)
    out = []
    for name, seed in (("a", 3), ("b", 4)):
        run_training(data, tmp / "runs" / name, overrides=TINY + ["epochs=1", "data.limit_train=96",
                     "data.limit_val=32", "data.train_part='plaza/train'", f"seed={seed}"], quiet=True)
        out.append(tmp / "runs" / name)
    return {"tmp": tmp, "runs": out, "test": data / "plaza" / "test"}


def test_pooled_mixture_by_hand(tmp_path):
    """M x K modes, each member's probabilities scaled by 1/M; the embedding is the first member's."""
    root = write_synthetic_root(tmp_path, {"train": 4}, lanes=True)
    batch = SampleSet.from_part(root / "train").batch(np.arange(4))
    torch.manual_seed(0)
    cfg = ModelConfig(hidden_dim=16, embedding_dim=8, num_modes=3, num_heads=2)
    t_h, t_f = batch.target_hist.shape[1], batch.target_fut.shape[1]
    members = [AMDModel(cfg, t_h, t_f).eval() for _ in range(2)]
    ens = ModelEnsemble(members).eval()
    with torch.no_grad():
        outs, got = [m(batch) for m in members], ens(batch)
    assert got.loc.shape == (4, 6, t_f, 2) and got.scale.shape == (4, 6, t_f, 2) and got.logits.shape == (4, 6)
    want = torch.cat([torch.softmax(o.logits, -1) / 2 for o in outs], 1)                  # [B, 6]
    torch.testing.assert_close(torch.softmax(got.logits, -1), want)
    torch.testing.assert_close(got.loc[:, 3:], outs[1].loc)
    torch.testing.assert_close(got.embedding, outs[0].embedding)
    assert ens.num_modes == 3 and math.isclose(float(want.sum(1).mean()), 1.0)


def test_members_must_agree_on_the_modes():
    small, other = ModelConfig(hidden_dim=16, num_modes=3, num_heads=2), ModelConfig(hidden_dim=16, num_modes=4,
                                                                                      num_heads=2)
    with pytest.raises(ValueError, match="differ in"):
        ModelEnsemble([AMDModel(small, 8, 12), AMDModel(other, 8, 12)])
    with pytest.raises(ValueError, match="at least two"):
        ModelEnsemble([AMDModel(small, 8, 12)])


def test_two_copies_predict_as_the_model(runs):
    """Duplicated modes at half the probability merge back into the model's own: the same prediction."""
    a = runs["runs"][0] / "best.pt"
    one, two = AMDPredictor(a), AMDPredictor([a, a])
    assert isinstance(two.model, ModelEnsemble) and two.meta["members"] == [str(a), str(a)]
    samples = load_samples(runs["test"], one)
    for cfg in (PredictConfig(), PredictConfig(mirror="on", aggregate="on")):
        f1, f2 = forecast(samples, cfg, one, False)[0], forecast(samples, cfg, two, False)[0]
        np.testing.assert_allclose(f2.loc, f1.loc, atol=1e-6)          # float32 outputs averaged in float64
        np.testing.assert_allclose(f2.prob, f1.prob, atol=1e-6)


def test_members_must_agree_on_the_data(runs, tmp_path):
    state = torch.load(runs["runs"][1] / "best.pt", weights_only=True)
    state["config"]["data"]["max_neighbors"] = 2
    other = tmp_path / "best.pt"
    torch.save(state, other)
    with pytest.raises(AmdInputError, match="cannot join the ensemble: data.max_neighbors 2"):
        load_model([runs["runs"][0] / "best.pt", other])


def test_predict_with_several_checkpoints(runs, tmp_path):
    a, b = (r / "best.pt" for r in runs["runs"])
    out = tmp_path / "ens.parquet"
    res = runner.invoke(app, ["predict", str(runs["test"]), "--checkpoint", str(a), "--checkpoint", str(b),
                              "--out", str(out)])
    assert res.exit_code == 0, res.output
    preds = load_predictions(out)
    assert preds.meta["members"] == [str(a), str(b)] and preds.xy.shape[1] == 3      # K modes, not M x K
    alone = tmp_path / "a.parquet"
    run_predict(runs["test"], alone, PredictConfig(), a, quiet=True)
    assert not np.allclose(load_predictions(alone).xy, preds.xy)                     # the second member counts


@pytest.fixture(scope="module")
def shipped(runs):
    """The two runs predicted as an ensemble, evaluated, and shipped as one model into a temporary zoo."""
    tmp, (a, b) = runs["tmp"], runs["runs"]
    preds = tmp / "preds" / "ens.parquet"
    run_predict(runs["test"], preds, PredictConfig(), [a / "best.pt", b / "best.pt"], quiet=True)
    run_evaluate([preds], runs["test"], tmp / "report", EvaluateConfig(figures=False), quiet=True)
    zoo = tmp / "zoo"
    rc = load_example("ship_model").main([str(a), NAME, "--member", str(b), "--test-report",
                                          str(tmp / "report" / "report.json"), "--zoo", str(zoo), "--scene",
                                          "plaza", "--commit", "abc", "--commit", "def"])
    assert rc == 0
    return {**runs, "preds": preds, "zoo": zoo, "report": tmp / "report" / "report.json"}


def _as_stored(run: Path, folder: Path) -> Path:
    """A copy of RUN/best.pt with its weights as a shipped file stores them (float16, read back as float32)."""
    best = torch.load(run / "best.pt", map_location="cpu", weights_only=True)
    best["model"] = {k: v.float() if v.is_floating_point() else v for k, v in stored_weights(best["model"]).items()}
    out = folder / f"{run.name}-float16.pt"
    torch.save(best, out)
    return out


def test_shipped_ensemble_loads_and_predicts_as_its_runs(shipped, tmp_path, monkeypatch):
    m = get(NAME, shipped["zoo"])
    state = torch.load(m.path, map_location="cpu", weights_only=True)
    assert len(state["members"]) == 1 and state["members"][0]["config"]["seed"] == 4
    assert m.provenance["seed"] == 3 and [p["seed"] for p in m.provenance["members"]] == [4]
    assert m.provenance["members"][0]["run"] == "b"
    assert (m.provenance["commit"], m.provenance["members"][0]["commit"]) == ("abc", "def")
    monkeypatch.setenv(ZOO_ENV, str(shipped["zoo"]))
    out = tmp_path / "named.parquet"
    res = runner.invoke(app, ["predict", str(shipped["test"]), "--checkpoint", NAME, "--out", str(out)])
    assert res.exit_code == 0, res.output
    rounded = [_as_stored(run, tmp_path) for run in shipped["runs"]]
    run_predict(shipped["test"], tmp_path / "runs.parquet", PredictConfig(), rounded, quiet=True)
    a, b = load_predictions(out), load_predictions(tmp_path / "runs.parquet")
    np.testing.assert_allclose(a.xy, b.xy, atol=1e-6)
    np.testing.assert_allclose(a.prob, b.prob, atol=1e-9)
    assert isinstance(AMDPredictor(m.path).model, ModelEnsemble)
    listed = runner.invoke(app, ["models"], env={"COLUMNS": "120"})
    assert listed.exit_code == 0 and f"{NAME} (2 runs)" in listed.output


def test_altered_member_weights_refused(shipped, tmp_path):
    state = torch.load(get(NAME, shipped["zoo"]).path, weights_only=True)
    member = state["members"][0]["model"]
    first = next(iter(member))
    member[first] = member[first] + 1
    path = tmp_path / f"{NAME}.amdw"
    torch.save(state, path)
    res = runner.invoke(app, ["predict", str(shipped["test"]), "--checkpoint", str(path), "--out",
                              str(tmp_path / "p.parquet")])
    assert res.exit_code == 2 and "ensemble member 1's weights do not match" in res.output
    assert not (tmp_path / "p.parquet").exists()


def test_ship_refuses_a_report_of_other_runs(shipped, tmp_path):
    a, b = shipped["runs"]
    with pytest.raises(AmdInputError, match="not of one ensemble of these 3 runs"):
        ship_run(a, "other", shipped["report"], zoo=shipped["zoo"], members=[b, b])
    with pytest.raises(AmdInputError, match="3 commits for 2 runs"):
        ship_run(a, "other", shipped["report"], zoo=shipped["zoo"], members=[b], commit=["x", "y", "z"])


def test_rescored_ensemble_keeps_its_members(shipped, tmp_path):
    zoo = tmp_path / "zoo"
    shutil.copytree(shipped["zoo"], zoo)
    before = get(NAME, zoo).metrics["check"]
    entry = rescore_shipped(NAME, shipped["report"], zoo=zoo)
    assert entry["metrics"]["check"]["scores"] == before["scores"]
    assert isinstance(AMDPredictor(get(NAME, zoo).path).model, ModelEnsemble)


def test_retrain_commands_of_every_run(shipped):
    from amdcli.zoo.retrain import retrain_commands

    first, second = retrain_commands(get(NAME, shipped["zoo"]), "data/eth-ucy", "runs/ens")
    assert "--seed 3 " in first and first.endswith("--out runs/ens")
    assert "--seed 4 " in second and second.endswith("--out runs/ens-b")


def test_shipped_model_grows_into_an_ensemble(runs, tmp_path, monkeypatch):
    """A shipped single model (its run folder gone) joins a new run: its float16 weights and provenance stand;
    the shipped ensemble then grows by one more run, each of its own runs joining on its own."""
    (a, b), test, zoo = runs["runs"], runs["test"], tmp_path / "zoo"
    monkeypatch.setenv(ZOO_ENV, str(zoo))
    run_predict(test, tmp_path / "a.parquet", PredictConfig(), a / "best.pt", quiet=True)
    run_evaluate([tmp_path / "a.parquet"], test, tmp_path / "ra", EvaluateConfig(figures=False), quiet=True)
    ship_run(a, "tiny-a", tmp_path / "ra" / "report.json", zoo=zoo, scene="plaza", commit="abc")
    with pytest.raises(AmdInputError, match="joins another only as an ensemble member"):
        ship_run("tiny-a", "tiny-a", tmp_path / "ra" / "report.json", zoo=zoo, overwrite=True)
    grown = tmp_path / "grown.parquet"
    run_predict(test, grown, PredictConfig(), [Path("tiny-a"), b / "best.pt"], quiet=True)
    run_evaluate([grown], test, tmp_path / "rg", EvaluateConfig(figures=False), quiet=True)
    with pytest.raises(AmdInputError, match="is not a checkpoint of"):
        ship_run(b, "tiny-a", tmp_path / "rg" / "report.json", zoo=zoo, members=[a], overwrite=True)
    before = get("tiny-a", zoo).provenance
    ship_run("tiny-a", "tiny-a", tmp_path / "rg" / "report.json", zoo=zoo, members=[b], overwrite=True,
             commit="def")
    m = get("tiny-a", zoo)
    assert m.provenance == {**before, "members": m.provenance["members"]}     # the shipped one's commit stands
    assert m.provenance["commit"] == "abc" and m.provenance["members"][0]["commit"] == "def"
    again, want = tmp_path / "again.parquet", tmp_path / "want.parquet"
    run_predict(test, again, PredictConfig(), Path("tiny-a"), quiet=True)
    run_predict(test, want, PredictConfig(), [_as_stored(a, tmp_path), _as_stored(b, tmp_path)], quiet=True)
    np.testing.assert_allclose(load_predictions(again).xy, load_predictions(want).xy, atol=1e-5)
    # the shipped ensemble grows once more: each of its runs joins at 1/M, their provenance as recorded
    three = tmp_path / "three.parquet"
    run_predict(test, three, PredictConfig(), [Path("tiny-a"), b / "best.pt"], quiet=True)
    stored = [_as_stored(a, tmp_path), _as_stored(b, tmp_path)]
    run_predict(test, want, PredictConfig(), stored + [b / "best.pt"], quiet=True, overwrite=True)
    np.testing.assert_allclose(load_predictions(three).xy, load_predictions(want).xy, atol=1e-5)
    run_evaluate([three], test, tmp_path / "r3", EvaluateConfig(figures=False), quiet=True)
    ship_run("tiny-a", "tiny-c", tmp_path / "r3" / "report.json", zoo=zoo, members=[b], commit="ghi")
    grown3 = get("tiny-c", zoo)
    assert [grown3.provenance["commit"]] + [p["commit"] for p in grown3.provenance["members"]] == ["abc", "def", "ghi"]
    assert len(torch.load(grown3.path, weights_only=True)["members"]) == 2
