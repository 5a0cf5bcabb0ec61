"""Which preprocessed parts a run trains and validates on.

DATA_DIR may be a preprocessed root (holding manifest.json) or one part folder inside it.
Train part, unless named: the part DATA_DIR is; else the part called "train"; else the one part called
"<split>/train" (a root with several, e.g. ETH/UCY's five leave-one-out splits, asks for --train-part).
Validation part, unless named: the train part's sibling "train_val" (the nuScenes prediction challenge's
validation split, official devkit layout); else, for nuScenes, whose "val" is the evaluation set, a scene
hold-out of the train part (HOLDOUT, below); else the sibling "val" ("train" -> "val", "eth/train" ->
"eth/val"; absent: no validation). "none" turns validation off; "holdout" asks for the hold-out anywhere.
No default selects a checkpoint on the data it is scored on.

"holdout:PREFIX[,PREFIX...]" holds out the train part's scenes whose id starts with a PREFIX instead: validation
on scenes the model never saw, as the leave-one-out test scene is (e.g. `--train-part eth/train --val-part
holdout:crowds_zara01` validates the eth split's model on zara1's windows and trains on the other scenes).

The hold-out: the train part's scenes whose CRC-32 of the scene id is 0 modulo HOLDOUT_MODULUS (about one
in ten, the same scenes on every machine and run) are the validation set and are left out of training.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from amdcli.data.manifest import find_root, part_dirs
from amdcli.errors import AmdInputError

NO_VALIDATION = "none"
HOLDOUT = "holdout"
HOLDOUT_MODULUS = 10
# Data sets whose "val" part is the evaluation set (the paper's tables score it): never a default for validation.
EVALUATION_VAL = ("nuscenes",)


@dataclass(frozen=True)
class RunParts:
    train_name: str
    train_dir: Path
    val_name: str | None
    val_dir: Path | None
    holdout: bool = False          # val = a scene hold-out of the train part (val_dir is train_dir)
    held_out: tuple[str, ...] = ()  # scene-id prefixes of that hold-out; () = the CRC-32 tenth


def _sibling(name: str, sibling: str) -> str:
    head = name.rpartition("/")[0]
    return f"{head}/{sibling}" if head else sibling


def holdout_scenes(scene_id: np.ndarray, prefixes: tuple[str, ...] = ()) -> np.ndarray:
    """[S] bool: the samples whose scene is in the hold-out: its id starts with one of `prefixes`, or, with
    none, its CRC-32 % HOLDOUT_MODULUS == 0."""
    scenes, inverse = np.unique(np.asarray(scene_id).astype(str), return_inverse=True)
    if prefixes:
        held = np.char.startswith(scenes[:, None], np.array(prefixes)[None, :]).any(1)   # [scenes]
    else:
        held = np.array([zlib.crc32(s.encode()) % HOLDOUT_MODULUS == 0 for s in scenes], bool)  # per scene
    return held[inverse]


def select_parts(data_dir: Path, train_part: str = "", val_part: str = "") -> RunParts:
    """Resolve the train / val parts of a run (see module docstring)."""
    from amdcli.workspace.data_sets import manifest_dataset

    data_dir = Path(data_dir)
    dataset = manifest_dataset(find_root(data_dir))
    given = part_dirs(data_dir)                        # {"eth/train": dir} or every part of a root
    everything = part_dirs(find_root(data_dir))        # every part of the root, for named parts
    if train_part:
        if train_part not in everything:
            raise AmdInputError(data_dir, f"no part '{train_part}' (parts: {', '.join(sorted(everything))})")
        train = train_part
    elif len(given) == 1:
        train = next(iter(given))
    elif "train" in given:
        train = "train"
    else:
        candidates = sorted(n for n in given if n.endswith("/train"))
        if len(candidates) != 1:
            listed = ", ".join(candidates or sorted(given))
            raise AmdInputError(data_dir, f"cannot tell which part to train on ({listed}); "
                                          "choose one with --train-part")
        train = candidates[0]
    asked = val_part.removeprefix(f"{train}:")           # "holdout[:PREFIX,...]", as given or as a run saved it
    if val_part == NO_VALIDATION:
        val = None
    elif asked == HOLDOUT or asked.startswith(f"{HOLDOUT}:"):
        names = tuple(n for n in asked[len(HOLDOUT) + 1:].split(",") if n)
        if asked != HOLDOUT and not names:
            raise AmdInputError(data_dir, f"--val-part {val_part}: name the scenes to hold out "
                                          f"({HOLDOUT}:PREFIX[,PREFIX...])")
        return _holdout(train, everything[train], names)
    elif val_part:
        if val_part not in everything:
            raise AmdInputError(data_dir, f"no part '{val_part}' (parts: {', '.join(sorted(everything))})")
        val = val_part
    elif _sibling(train, "train_val") in everything:
        val = _sibling(train, "train_val")
    elif dataset in EVALUATION_VAL:
        return _holdout(train, everything[train])
    else:
        sibling = _sibling(train, "val")
        val = sibling if sibling in everything and sibling != train else None
    return RunParts(train, everything[train], val, everything[val] if val else None)


def _holdout(train: str, train_dir: Path, names: tuple[str, ...] = ()) -> RunParts:
    name = f"{train}:{HOLDOUT}" + (f":{','.join(names)}" if names else "")
    return RunParts(train, train_dir, name, train_dir, holdout=True, held_out=names)
