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
