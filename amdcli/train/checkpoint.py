"""Checkpoints: one file holding everything a run needs to continue exactly, loadable with weights_only=True.

A checkpoint is a dict of tensors and primitive containers only (no pickled classes), so
`torch.load(path, weights_only=True)` reads it and a user file can never run code:

    format, version           "amdcli-checkpoint", CHECKPOINT_VERSION
    config                    the resolved TrainConfig as a dict (what `config.toml` holds)
    history_steps, future_steps, dt_s, ablation, train_part, val_part
    epoch, step, step_in_epoch   completed epochs, global optimiser steps, steps done in the current epoch
    model, optimizer, scheduler, moco   state dicts (moco: key encoder, queue, queue pointer)
    momentum                  the momentum coefficient in use at `step` (its stage follows from progress)
    rng                       torch / numpy / python / augmentation-generator states
    pseudo_labels             [S] long, the labels DCL uses now (-1: none yet)
    label_history             {"epochs": [E], "labels": [E, S] int32}: every clustering of the run
    feature_bank              {"features": [S, D], "filled": [S] bool}: the current epoch's bank so far
    metrics                   list of per-epoch metric dicts (metrics.csv is rewritten from it on resume)
    best_score                the lowest validation score so far (best.pt holds that state)
    rank_rng, rank_weights    per-rank torch/generator RNG states and weight digests (torchrun runs)

Writes are atomic (temporary file + rename), so an interruption never leaves a truncated checkpoint.
"""

from __future__ import annotations

import random
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import torch

from amdcli.atomic import atomic_path
from amdcli.errors import AmdInputError

CHECKPOINT_FORMAT = "amdcli-checkpoint"
CHECKPOINT_VERSION = 1
LAST, BEST = "last.pt", "best.pt"


def save_checkpoint(state: dict[str, Any], path: Path) -> None:
    """Write `state` (tensors and primitive containers) to `path` atomically."""
    state = {"format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION, **state}
    with atomic_path(Path(path)) as tmp:
        torch.save(state, tmp)


def load_marked(path: Path, fmt: str, version: int, what: str) -> dict[str, Any]:
    """torch.load(weights_only=True) of a file of ours, refusing a foreign file, another format marker or version.
    `what` names the kind in the messages ("checkpoint", "shipped model")."""
    try:
        with warnings.catch_warnings():           # torch warns about a raw (non-zip) pickle before refusing it
            warnings.simplefilter("ignore")
            state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises pickle, zip and runtime errors for foreign files
        raise AmdInputError(path, f"not an amdcli {what} ({type(exc).__name__})") from None
    if not isinstance(state, dict) or state.get("format") != fmt:
        raise AmdInputError(path, f"not an amdcli {what} (no amdcli format marker)")
    if state.get("version") != version:
        raise AmdInputError(path, f"{what} version {state.get('version')} is not supported "
                                  f"(this amdcli reads version {version})")
    return state


def read_checkpoint(path: Path) -> dict[str, Any]:
    """Load a checkpoint with weights_only=True, refusing anything that is not an amdcli checkpoint."""
    path = Path(path)
    if not path.is_file():
        raise AmdInputError(path, "checkpoint not found")
    return load_marked(path, CHECKPOINT_FORMAT, CHECKPOINT_VERSION, "checkpoint")


# ---- RNG states as tensors / primitives (numpy's state holds an ndarray, which weights_only refuses)

def capture_rng(generator: torch.Generator) -> dict[str, Any]:
    """Every random state a training step can draw from."""
    name, keys, pos, has_gauss, cached = np.random.get_state()
    version, internal, gauss = random.getstate()
    return {"torch": torch.get_rng_state(), "generator": generator.get_state(),
            "numpy": {"name": name, "keys": torch.from_numpy(keys.astype(np.int64)), "pos": int(pos),
                      "has_gauss": int(has_gauss), "cached_gaussian": float(cached)},
            "python": {"version": version, "internal": list(internal), "gauss": gauss}}


def restore_rng(rng: dict[str, Any], generator: torch.Generator) -> None:
    torch.set_rng_state(rng["torch"])
    generator.set_state(rng["generator"])
    n = rng["numpy"]
    np.random.set_state((n["name"], n["keys"].numpy().astype(np.uint32), n["pos"], n["has_gauss"],
                         n["cached_gaussian"]))
    p = rng["python"]
    random.setstate((p["version"], tuple(p["internal"]), p["gauss"]))


# ---- architecture checks and the model loader other stages use

ARCHITECTURE_KEYS = ("history_steps", "future_steps")


def architecture_mismatch(state: dict[str, Any], model_cfg: dict[str, Any], history_steps: int,
                          future_steps: int) -> str | None:
    """A one-line description of how the checkpoint's architecture differs, or None when it matches."""
    saved = state["config"].get("model", {})
    diffs = [f"model.{k}: checkpoint {saved.get(k)!r} vs config {v!r}"
             for k, v in model_cfg.items() if saved.get(k) != v]
    diffs += [f"model.{k}: checkpoint {saved[k]!r} vs config (missing)" for k in saved if k not in model_cfg]
    for key, now in zip(ARCHITECTURE_KEYS, (history_steps, future_steps)):
        if state.get(key) != now:
            diffs.append(f"{key}: checkpoint {state.get(key)!r} vs data {now!r}")
    return "; ".join(diffs) or None


def load_state_checked(module: torch.nn.Module, state_dict: dict[str, torch.Tensor], path: Path,
                       what: str) -> None:
    """`module.load_state_dict` that turns a key or shape mismatch into one AmdInputError line."""
    try:
        module.load_state_dict(state_dict)
    except RuntimeError as exc:
        first = str(exc).strip().splitlines()
        detail = next((ln.strip() for ln in first[1:] if ln.strip()), first[0] if first else "")
        raise AmdInputError(path, f"{what} does not match the architecture of this config ({detail[:200]})") from None


def model_config_from(state: dict[str, Any], path: Path):
    """The ModelConfig stored in a checkpoint (an unknown key means another amdcli version wrote it)."""
    from amdcli.config import load_config
    from amdcli.model.config import ModelConfig

    try:
        return load_config(ModelConfig, base=state["config"].get("model", {}))
    except AmdInputError as exc:
        raise AmdInputError(path, f"checkpoint's model config is not understood: {exc.message}") from None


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
    return model, {**loaded[0][1], "members": [meta["checkpoint"] for _, meta in loaded],
                   "member_configs": [c for _, meta in loaded for c in meta["member_configs"] or [meta["config"]]]}


def load_model(checkpoint_path: Path | list[Path], device: torch.device | str = "cpu"):
    """(AMDModel in eval mode on `device`, meta) from a run's last.pt / best.pt (or a run folder: best.pt),
    a shipped `.amdw` file, or a shipped model's name (amdcli.zoo); a list of several, or a shipped ensemble,
    gives a ModelEnsemble (amdcli/model/ensemble.py) whose meta is its first member's.

    meta: config (resolved dict), history_steps, future_steps, dt_s, ablation, epoch, step, train_part,
    val_part, speed_reference (a shipped model's training speed, predict/speed_norm.py; None for a run's),
    checkpoint (the path read), shipped (the zoo name, None for a run's checkpoint), predict (the
    `amd predict` settings a shipped model was validated with, e.g. {"aggregate": "on"}; {} for a run's),
    members (the paths of a list's members, else []), member_configs (every member's config, [] for one model).
    """
    from amdcli.zoo.index import resolve_checkpoint
    from amdcli.zoo.shipped_file import SHIPPED_SUFFIX, read_model_state, run_states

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
    meta["members"] = []
    meta["member_configs"] = [run["config"] for run in runs] if len(runs) > 1 else []
    return model, meta
