"""tools/recipes/NAME.toml, the `amd train --config` file of each shipped model (and of each run of the nuScenes
ensemble), resolves on today's data-set defaults to the config the shipped model was trained with: retraining by
tools/train_zoo.sh trains what ships."""

from __future__ import annotations

from pathlib import Path

import pytest

from amdcli.artifact.index import list_models
from amdcli.artifact.load import load_model
from amdcli.config import to_dict
from amdcli.train.config import resolve_train_config
from amdcli.train.dataset_defaults import train_defaults

RECIPES = Path(__file__).resolve().parents[1] / "tools" / "recipes"
RUNTIME = {"threads"}          # how many threads a run used: not part of what it trains
MEMBERS = {"nuscenes": ["nuscenes", "nuscenes-nest5", "nuscenes-nest15"]}   # tools/train_zoo.sh NUS_MEMBERS


def _flat(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        out.update(_flat(v, f"{prefix}{k}.") if isinstance(v, dict) else {f"{prefix}{k}": v})
    return out


def _runs():
    for m in list_models():
        _, meta = load_model(m.name)
        configs = meta["member_configs"] or [meta["config"]]
        for recipe, config in zip(MEMBERS.get(m.name, [m.name]), configs, strict=True):
            yield m, recipe, config


RUNS = list(_runs())        # read at collection: the tests themselves run with an empty zoo (conftest.py)


@pytest.mark.parametrize("model, recipe, shipped", RUNS, ids=lambda v: v if isinstance(v, str) else "")
def test_each_recipe_resolves_to_its_shipped_config(model, recipe, shipped):
    resolved = _flat(to_dict(resolve_train_config(RECIPES / f"{recipe}.toml", [],
                                                  base=train_defaults(model.dataset))))
    want = {k: v for k, v in _flat(shipped).items() if k not in RUNTIME}
    # keys the shipped config lacks are options added since; their defaults are what it trained with
    assert {k: resolved[k] for k in want} == want


def test_every_recipe_is_a_shipped_run():
    names = {recipe for _, recipe, _ in RUNS}
    assert {p.stem for p in RECIPES.glob("*.toml")} == names
