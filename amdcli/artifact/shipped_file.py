"""The shipped-model file (`.amdw`): weights only, readable with `torch.load(path, weights_only=True)`.

A dict of tensors, str, int, float, bool, None, lists and dicts (no pickled class, no optimiser, no MoCo
queue, no RNG state):

    format, version      "amdcli-shipped-model", SHIPPED_VERSION
    name                 the zoo name, e.g. "eth-ucy-zara1"
    model                the AMDModel state_dict, floating tensors stored as float16 (half the file; the
                         model computes in float32; minADE moves by well under 1 mm: docs/shipped-models.md)
    weights_sha256       sha256 over the state_dict's names, dtypes, shapes and bytes (checked on every load)
    meta_sha256          sha256 over every other key (the records below; checked on every load, so a copy with no
                         index beside it cannot be altered either, e.g. its dt_s)
    config               the run's resolved TrainConfig as a dict (model sizes, data limits, schedule)
    history_steps, future_steps, dt_s, ablation, epoch, step, train_part, val_part   as in a checkpoint
    contract             the data the model expects: dataset, scene (held out), history/future steps, dt_s,
                         max_neighbors / max_lanes, lanes, and the preprocessing (layout, params, raw folder)
    provenance           commit, data parts trained / validated on, schedule (epochs, batch, steps), seed
    metrics              the `amd evaluate` records of its test predictions (+ the slice check, see check.py)
    predict              the `amd predict` settings its auto options follow, e.g. {"aggregate": "on"} (optional)
    recipe               the prediction recipe those settings give (artifact/recipe.py; files shipped before it
                         get the same from their records when read)
    members              an ensemble's other members (optional; amdcli/model/ensemble.py), each {"model",
                         "weights_sha256", "config"} as above; `model` and `config` are its first member's

The file's own sha256 is listed in the zoo's index.json and checked when a listed file is loaded.
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any

import torch

from amdcli.atomic import atomic_path
from amdcli.errors import AmdInputError
from amdcli.artifact.checkpoint import load_marked, read_checkpoint
from amdcli.artifact.recipe import PredictionRecipe, recipe_of

SHIPPED_FORMAT = "amdcli-shipped-model"
SHIPPED_VERSION = 1
SHIPPED_SUFFIX = ".amdw"
CHECKPOINT_KEYS = ("config", "history_steps", "future_steps", "dt_s", "ablation", "epoch", "step", "train_part",
                   "val_part", "speed_reference")
REQUIRED = ("name", "model", "weights_sha256", "config", "history_steps", "future_steps", "contract",
            "provenance", "metrics")


def file_sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def weights_sha256(state_dict: dict[str, torch.Tensor]) -> str:
    """A digest of the weights themselves (names, dtypes, shapes, bytes), independent of torch's zip layout."""
    h = hashlib.sha256()
    for name in sorted(state_dict):
        t = state_dict[name].detach().cpu().contiguous()
        h.update(f"{name}|{t.dtype}|{tuple(t.shape)}|".encode())
        h.update(t.view(torch.uint8).numpy().tobytes() if t.numel() else b"")
    return h.hexdigest()


def meta_sha256(state: dict[str, Any]) -> str:
    """A digest of everything in a shipped state but its weights and digests (canonical JSON)."""
    import json

    def strip(d: dict) -> dict:
        return {k: v for k, v in d.items() if k not in ("model", "weights_sha256", "meta_sha256")}

    meta = strip(state)
    if meta.get("members"):
        meta["members"] = [strip(m) for m in meta["members"]]
    return hashlib.sha256(json.dumps(meta, sort_keys=True, default=repr).encode()).hexdigest()


def stored_weights(state_dict: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    """The weights as a shipped file holds them: floating tensors in float16, the rest as they are."""
    return {k: (v.detach().cpu().half() if v.is_floating_point() else v.detach().cpu()).clone()
            for k, v in state_dict.items()}


def shipped_state(checkpoint: dict[str, Any], name: str, contract: dict, provenance: dict,
                  metrics: dict, predict: dict | None = None, member_configs: list[dict] = (),
                  member_weights: list[dict] = ()) -> dict[str, Any]:
    """A training checkpoint (last.pt / best.pt) stripped to what inference needs, plus the zoo records; with
    the configs and weights of more members, an ensemble whose first member is `checkpoint`."""
    model = stored_weights(checkpoint["model"])
    state = {k: checkpoint.get(k) for k in CHECKPOINT_KEYS}
    shipped = {"format": SHIPPED_FORMAT, "version": SHIPPED_VERSION, "name": name, "model": model,
               "weights_sha256": weights_sha256(model), **state, "contract": contract, "provenance": provenance,
               "metrics": metrics, "predict": dict(predict or {})}
    members = [stored_weights(w) for w in member_weights]
    if members:
        shipped["members"] = [{"model": w, "weights_sha256": weights_sha256(w), "config": c}
                              for w, c in zip(members, member_configs, strict=True)]
    return shipped


def shipped_recipe(state: dict[str, Any]) -> PredictionRecipe:
    """The recipe a shipped file embeds: what its `predict` settings and training speed give on the training
    recipe of its runs (artifact/recipe.py), so the two records cannot disagree."""
    speed = state.get("speed_reference") or (state.get("recipe") or {}).get("speed_reference")
    configs = [state.get("config") or {}] + [m["config"] for m in state.get("members") or []]
    return recipe_of({**state, "recipe": None, "speed_reference": speed}, configs)


def write_shipped(state: dict[str, Any], path: Path) -> str:
    """Seal `state`'s records (meta_sha256) with the recipe they give (shipped_recipe), write it atomically and
    return the file's sha256 (refusing anything weights_only cannot read)."""
    path = Path(path)
    state = {**state, "recipe": shipped_recipe(state).to_dict()}
    state["meta_sha256"] = meta_sha256(state)
    with atomic_path(path) as tmp:
        torch.save(state, tmp)
        torch.load(tmp, map_location="cpu", weights_only=True)      # fails here, not at a user's load
    return file_sha256(path)


def read_shipped(path: Path, sha256: str | None = None) -> dict[str, Any]:
    """Load a shipped file with weights_only=True; refuse a wrong file checksum (when `sha256` is given or
    an index.json beside the file lists it), a foreign or newer format, missing keys or altered weights."""
    path = Path(path)
    if not path.is_file():
        raise AmdInputError(path, "shipped model file not found")
    if sha256 is None:
        from amdcli.artifact.index import listed_sha256

        sha256 = listed_sha256(path)
    if sha256 is not None and file_sha256(path) != sha256:
        raise AmdInputError(path, "checksum does not match the zoo index (file altered or truncated); "
                                  "reinstall amdcli or re-ship the model")
    state = load_marked(path, SHIPPED_FORMAT, SHIPPED_VERSION, "shipped model")
    missing = [k for k in REQUIRED if k not in state]
    if missing:
        raise AmdInputError(path, f"shipped model lacks {', '.join(missing)} (contract of version {SHIPPED_VERSION})")
    for i, member in enumerate([state, *(state.get("members") or [])]):
        if weights_sha256(member["model"]) != member.get("weights_sha256"):
            what = "weights" if i == 0 else f"ensemble member {i}'s weights"
            raise AmdInputError(path, f"{what} do not match their recorded sha256 (file altered)")
    if state.get("meta_sha256") is None and sha256 is None:
        raise AmdInputError(path, "records no metadata checksum and no zoo index lists it; re-ship the model")
    if state.get("meta_sha256") is not None and meta_sha256(state) != state["meta_sha256"]:
        raise AmdInputError(path, "its records (time step, window, config, ...) do not match their recorded "
                                  "sha256 (file altered)")
    contract = state["contract"]
    for key in ("history_steps", "future_steps"):
        if contract.get(key) != state[key]:
            raise AmdInputError(path, f"contract {key} {contract.get(key)!r} differs from the model's {state[key]!r}")
    return state


def read_model_state(path: Path) -> dict[str, Any]:
    """A shipped file's state (read_shipped) or a run's checkpoint (read_checkpoint), by the file's suffix."""
    path = Path(path)
    return read_shipped(path) if path.suffix == SHIPPED_SUFFIX else read_checkpoint(path)


def run_states(state: dict[str, Any]) -> list[dict[str, Any]]:
    """The runs a model state holds, each as a state of its own: the state itself, or every run of a shipped
    ensemble (its first run first), with that run's config, weights and provenance and the file's other keys."""
    if not state.get("members"):
        return [state]
    provenance = dict(state.get("provenance") or {})
    others = provenance.pop("members", None) or [{} for _ in state["members"]]
    first = {k: v for k, v in state.items() if k != "members"}
    return [{**first, "provenance": provenance}] + [
        {**first, "config": m["config"], "model": m["model"], "weights_sha256": m.get("weights_sha256"),
         "provenance": p, "train_part": p.get("train_part"), "val_part": p.get("val_part")}
        for m, p in zip(state["members"], others, strict=True)]
