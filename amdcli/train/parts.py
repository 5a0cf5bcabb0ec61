"""Which preprocessed parts a run trains and validates on.

DATA_DIR may be a preprocessed root (holding manifest.json) or one part folder inside it.
Train part, unless named: the part DATA_DIR is; else the part called "train"; else the one part called
"<split>/train" (a root with several, e.g. ETH/UCY's five leave-one-out splits, asks for --train-part).
Validation part, unless named: the train part's sibling, "train" -> "val" (absent: no validation);
"none" turns validation off.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from amdcli.data.manifest import find_root, part_dirs
from amdcli.errors import AmdInputError

NO_VALIDATION = "none"


@dataclass(frozen=True)
class RunParts:
    train_name: str
    train_dir: Path
    val_name: str | None
    val_dir: Path | None


def _sibling_val(name: str) -> str:
    head = name.rpartition("/")[0]
    return f"{head}/val" if head else "val"


def select_parts(data_dir: Path, train_part: str = "", val_part: str = "") -> RunParts:
    """Resolve the train / val parts of a run (see module docstring)."""
    data_dir = Path(data_dir)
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
    if val_part == NO_VALIDATION:
        val = None
    elif val_part:
        if val_part not in everything:
            raise AmdInputError(data_dir, f"no part '{val_part}' (parts: {', '.join(sorted(everything))})")
        val = val_part
    else:
        sibling = _sibling_val(train)
        val = sibling if sibling in everything and sibling != train else None
    return RunParts(train, everything[train], val, everything[val] if val else None)
