"""`load_model`: a trained model and what it records, from a run's checkpoint, a run folder, a shipped file or its
name, or several of them as an ensemble."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch

from amdcli.artifact.checkpoint import BEST, LAST, load_state_checked, model_config_from
from amdcli.artifact.index import resolve_checkpoint
from amdcli.artifact.recipe import RECIPE, read_recipe, recipe_of
from amdcli.artifact.shipped_file import SHIPPED_SUFFIX, read_model_state, run_states
from amdcli.errors import AmdInputError


def _model_from(state: dict[str, Any], path: Path, device):
    """The AMDModel of a checkpoint's (or a shipped file's / ensemble member's) config and weights, in eval mode."""
    from amdcli.model.amd import AMDModel

    for key in ("config", "model", "history_steps", "future_steps"):
        if key not in state:
            raise AmdInputError(path, f"checkpoint lacks '{key}' (not written by `amd train`)")
    cfg = model_config_from(state, path)
    model = AMDModel(cfg, int(state["history_steps"]), int(state["future_steps"]))
    load_state_checked(model, state["model"], path, "checkpoint weights")
    return model.to(device).eval()


def _ensemble(members: list, path: Path):
    from amdcli.model.ensemble import ModelEnsemble

    try:
        return ModelEnsemble(members)
    except ValueError as exc:
        raise AmdInputError(path, str(exc)) from None


def _data_contract(meta: dict) -> dict:
    data = (meta.get("config") or {}).get("data", {})
    return {"dt_s": meta.get("dt_s"), "data.max_neighbors": data.get("max_neighbors"),
            "data.max_lanes": data.get("max_lanes")}


def _load_ensemble(paths: list[Path], device):
    """load_model of each path, joined into a ModelEnsemble; members must share dt and the neighbour/lane caps.
    A shipped ensemble among them joins with each of its runs, so every run weighs 1/M."""
    if len(paths) == 1:
        return load_model(paths[0], device)
    loaded = [load_model(p, device) for p in paths]
    want = _data_contract(loaded[0][1])
    for _, meta in loaded[1:]:
        diff = [f"{k} {v!r} (first member {want[k]!r})" for k, v in _data_contract(meta).items() if v != want[k]]
        if diff:
            raise AmdInputError(Path(meta["checkpoint"]), f"cannot join the ensemble: {'; '.join(diff)}")
    nets = [net for model, _ in loaded for net in getattr(model, "members", [model])]
    model = _ensemble(nets, Path(loaded[1][1]["checkpoint"]))
    # the first member's recipe; the mirrored view only where every member trained on mirrored scenes
    recipe = loaded[0][1]["recipe"].with_settings(mirror=all(meta["recipe"].mirror for _, meta in loaded))
    return model, {**loaded[0][1], "recipe": recipe, "members": [meta["checkpoint"] for _, meta in loaded],
                   "member_configs": [c for _, meta in loaded for c in meta["member_configs"] or [meta["config"]]]}


CONTRACT = ("history_steps", "future_steps", "dt_s", "max_neighbors", "max_lanes")


def run_folder_recipe(path: Path, recorded):
    """A run folder's recipe.toml, which a user may edit to change how the run predicts (ranking, views, speed
    normalisation, miss cost); its window and caps must stay the checkpoint's."""
    recipe = read_recipe(path)
    for key in CONTRACT:
        if getattr(recipe, key) != getattr(recorded, key):
            raise AmdInputError(path, f"{key} {getattr(recipe, key)!r} differs from the checkpoint's "
                                      f"{getattr(recorded, key)!r} (only the prediction settings may be edited)")
    return recipe


def load_model(checkpoint_path: Path | list[Path], device: torch.device | str = "cpu"):
    """(AMDModel in eval mode on `device`, meta) from a run's last.pt / best.pt (or a run folder: best.pt),
    a shipped `.amdw` file, or a shipped model's name (amdcli.zoo); a list of several, or a shipped ensemble,
    gives a ModelEnsemble (amdcli/model/ensemble.py) whose meta is its first member's.

    meta: config (resolved dict), history_steps, future_steps, dt_s, ablation, epoch, step, train_part,
    val_part, speed_reference (a shipped model's training speed, predict/speed_norm.py; None for a run's),
    checkpoint (the path read), shipped (the zoo name, None for a run's checkpoint), predict (the
    `amd predict` settings a shipped model was validated with, e.g. {"aggregate": "on"}; {} for a run's),
    recipe (its PredictionRecipe, artifact/recipe.py: what `amd predict`'s auto options take),
    members (the paths of a list's members, else []), member_configs (every member's config, [] for one model).
    """
    if isinstance(checkpoint_path, (list, tuple)):
        return _load_ensemble(list(checkpoint_path), device)
    path = resolve_checkpoint(checkpoint_path)
    if path.is_dir():
        path = path / BEST if (path / BEST).is_file() else path / LAST
    state = read_model_state(path)
    runs = run_states(state)                   # one, or every run of a shipped ensemble
    nets = [_model_from(run, path, device) for run in runs]
    model = nets[0] if len(nets) == 1 else _ensemble(nets, path)
    meta = {k: state.get(k) for k in ("config", "history_steps", "future_steps", "dt_s", "ablation", "epoch",
                                      "step", "train_part", "val_part", "speed_reference")}
    meta["checkpoint"] = str(path)
    meta["shipped"] = state.get("name") if path.suffix == SHIPPED_SUFFIX else None
    meta["predict"] = dict(state.get("predict") or {})     # a shipped model's recorded `amd predict` choices
    meta["recipe"] = recipe_of(state, [run["config"] or {} for run in runs])
    if path.suffix != SHIPPED_SUFFIX and (path.parent / RECIPE).is_file():
        meta["recipe"] = run_folder_recipe(path.parent / RECIPE, meta["recipe"])
    meta["members"] = []
    meta["member_configs"] = [run["config"] for run in runs] if len(runs) > 1 else []
    return model, meta
