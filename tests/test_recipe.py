"""The prediction recipe (amdcli/artifact/recipe.py): written by `amd train`, embedded in checkpoints and shipped
files, resolved once against `amd predict`'s options; a file from before recipes gets the one its records meant."""

from __future__ import annotations

import dataclasses
import tomllib

import numpy as np
import pytest
import torch
from typer.testing import CliRunner

from amdcli.artifact.load import load_model
from amdcli.artifact.recipe import (MISS_COST_M, PredictionRecipe, read_recipe, recipe_of, recipe_toml,
                                    training_recipe, write_recipe)
from amdcli.artifact.shipped_file import shipped_recipe
from amdcli.cli import app
from amdcli.data.synthetic import write_synthetic_root
from amdcli.errors import AmdInputError
from amdcli.model.amd import AMDModel
from amdcli.model.config import ModelConfig
from amdcli.predict.predictions_io import load_predictions
from amdcli.predict.predictors import AMDPredictor
from amdcli.predict.run import PredictConfig, resolve_recipe
from amdcli.artifact.checkpoint import save_checkpoint
from test_train_fixtures import TINY

CFG = ModelConfig(hidden_dim=16, num_heads=2, num_modes=4, embedding_dim=8)
MIRRORED = {"contrastive": {"augment": {"random_mirror": True}}}


def _save(path, extra=None, config=None):
    torch.manual_seed(0)
    model = AMDModel(CFG, 8, 12)
    state = {"config": {"model": dataclasses.asdict(CFG), "data": {"max_neighbors": 6}, **(config or {})},
             "model": model.state_dict(), "history_steps": 8, "future_steps": 12, "dt_s": 0.4, "ablation": "full",
             "epoch": 1, **(extra or {})}
    save_checkpoint(state, path)
    return path


def test_training_recipe_and_toml_round_trip(tmp_path):
    r = training_recipe({"data": {"max_neighbors": 8, "max_lanes": 4}, **MIRRORED}, 8, 12, 0.4,
                        {"moving_ms": 1.2, "ratio_min": 0.8, "ratio_max": 1.3})
    assert (r.ranking, r.mirror, r.aggregate, r.speed_norm, r.miss) == ("coverage", True, False, "off",
                                                                        (MISS_COST_M, 2.0))
    assert (r.history_steps, r.future_steps, r.dt_s, r.max_neighbors, r.max_lanes) == (8, 12, 0.4, 8, 4)
    write_recipe(r, tmp_path / "recipe.toml")
    assert read_recipe(tmp_path / "recipe.toml") == r
    assert tomllib.loads(recipe_toml(r.with_settings(speed_reference=None)))["mirror"] is True
    (tmp_path / "bad.toml").write_text('ranking = "entropy"\nhistory_steps = 8\nfuture_steps = 12\ndt_s = 0.4\n')
    with pytest.raises(AmdInputError, match="bad.toml.*unknown ranking"):
        read_recipe(tmp_path / "bad.toml")


def test_a_file_from_before_recipes_gets_what_its_records_meant():
    # a shipped ensemble recording the miss ranking and merged modes, both members trained mirrored
    state = {"config": MIRRORED, "history_steps": 4, "future_steps": 12, "dt_s": 0.5,
             "predict": {"ranking": "miss", "aggregate": "on"}, "speed_reference": None}
    r = recipe_of(state, [MIRRORED, MIRRORED])
    assert (r.ranking, r.mirror, r.aggregate, r.speed_norm) == ("miss", True, True, "off")
    assert not recipe_of(state, [MIRRORED, {}]).mirror               # one member not mirrored: no mirrored view
    assert recipe_of({**state, "predict": {}}).ranking == "coverage"  # a run's checkpoint: the training recipe
    # an embedded recipe is taken as it is
    assert recipe_of({**state, "recipe": r.with_settings(ranking="probability").to_dict()}).ranking == "probability"
    assert shipped_recipe(state) == r.with_settings(mirror=True)


def test_amd_train_writes_the_recipe_beside_config_and_into_its_checkpoints(tmp_path):
    data = write_synthetic_root(tmp_path / "data", {"train": 96, "val": 32})
    out = tmp_path / "run"
    sets = [a for kv in TINY + ["epochs=1"] for a in ("--set", kv)]
    res = CliRunner().invoke(app, ["train", str(data), "--out", str(out), *sets])
    assert res.exit_code == 0, res.output
    on_disk = read_recipe(out / "recipe.toml")
    _, meta = load_model(out / "best.pt")
    assert meta["recipe"] == on_disk and torch.load(out / "last.pt", weights_only=True)["recipe"] == on_disk.to_dict()
    assert (on_disk.history_steps, on_disk.future_steps, on_disk.ranking) == (8, 12, "coverage")


def test_predict_resolves_its_options_against_the_recipe_once(tmp_path):
    ckpt = _save(tmp_path / "best.pt", {"recipe": PredictionRecipe(8, 12, 0.4, ranking="probability",
                                                                  max_neighbors=6).to_dict()})
    predictor = AMDPredictor(ckpt)
    auto = resolve_recipe(PredictConfig(), predictor)
    assert auto == predictor.recipe                                  # every auto takes the recipe's value
    over = resolve_recipe(PredictConfig(ranking="miss", miss_cost_m=5.0), predictor)
    assert (over.ranking, over.miss, over.mirror) == ("miss", (5.0, 2.0), False)
    with pytest.raises(AmdInputError, match="needs the mirrored prediction"):
        resolve_recipe(PredictConfig(aggregate="on"), predictor)     # the model trained on no mirrored scenes
    with pytest.raises(AmdInputError, match="records no training speed"):
        resolve_recipe(PredictConfig(speed_norm="on"), predictor)


def test_a_run_predicts_as_its_recipe_says(tmp_path):
    part = write_synthetic_root(tmp_path / "data", {"test": 10}, lanes=True) / "test"
    by_recipe = _save(tmp_path / "a.pt", {"recipe": PredictionRecipe(8, 12, 0.4, ranking="probability",
                                                                     max_neighbors=6).to_dict()})
    plain = _save(tmp_path / "b.pt")                                 # no recipe: the training recipe (coverage)
    outs = {}
    for name, ckpt, extra in (("recipe", by_recipe, []), ("typed", plain, ["--ranking", "probability"]),
                              ("plain", plain, [])):
        outs[name] = tmp_path / f"{name}.parquet"
        res = CliRunner().invoke(app, ["predict", str(part), "--checkpoint", str(ckpt), "--out", str(outs[name]),
                                       *extra])
        assert res.exit_code == 0, res.output
    a, b, c = (load_predictions(outs[n]) for n in ("recipe", "typed", "plain"))
    np.testing.assert_array_equal(a.local, b.local)
    assert a.meta["ranking"] == "probability" and c.meta["ranking"] == "coverage"


def test_a_run_folders_recipe_toml_is_what_the_run_predicts_by(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    _save(run / "best.pt", {"recipe": PredictionRecipe(8, 12, 0.4, max_neighbors=6).to_dict()})
    write_recipe(PredictionRecipe(8, 12, 0.4, ranking="miss", miss_cost_m=8.0, max_neighbors=6), run / "recipe.toml")
    recipe = AMDPredictor(run / "best.pt").recipe
    assert (recipe.ranking, recipe.miss_cost_m) == ("miss", 8.0)          # the user's edit
    write_recipe(PredictionRecipe(8, 12, 0.5, max_neighbors=6), run / "recipe.toml")
    with pytest.raises(AmdInputError, match="recipe.toml.*dt_s 0.5 differs from the checkpoint's 0.4"):
        AMDPredictor(run / "best.pt")
