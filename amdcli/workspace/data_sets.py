"""Preprocessed data sets of the working folder: data/<dataset>/ (one folder per data set, manifest.json in it)."""

from __future__ import annotations

import json
from pathlib import Path

from amdcli.data.manifest import MANIFEST
from amdcli.errors import AmdInputError

DATA_DIR = Path("data")
DATA_FOLDERS = {"nuscenes": DATA_DIR / "nuscenes", "eth-ucy": DATA_DIR / "eth-ucy"}   # preprocess's outputs
PREPROCESS_HINT = "run `amd preprocess nuscenes` or `amd preprocess eth-ucy` first, or give the folder"


def manifest_dataset(root: Path) -> str:
    """The manifest's dataset name ("nuscenes", "eth-ucy", ...); "" where it cannot be read."""
    try:
        return str(json.loads((Path(root) / MANIFEST).read_text()).get("dataset", ""))
    except (OSError, ValueError):
        return ""


def preprocessed_sets(base: Path = DATA_DIR) -> dict[str, Path]:
    """{folder: dataset} of every data/<name>/ holding a manifest.json, sorted by folder name."""
    if not Path(base).is_dir():
        return {}
    return {p: manifest_dataset(p) for p in sorted(Path(base).iterdir()) if (p / MANIFEST).is_file()}


def default_data(dataset: str | None = None, base: Path = DATA_DIR) -> Path:
    """The one preprocessed data set in data/ (of `dataset` where given); refuses none or several."""
    sets = {p: d for p, d in preprocessed_sets(base).items() if dataset in (None, d)}
    what = f"{dataset} data set" if dataset else "data set"
    if not sets:
        raise AmdInputError(None, f"no preprocessed {what} in {base}/: {PREPROCESS_HINT}")
    if len(sets) > 1:
        names = ", ".join(str(p) for p in sets)
        raise AmdInputError(None, f"several preprocessed {what}s in {base}/ ({names}): give one of them, "
                                  f"e.g. {next(iter(sets))}")
    return next(iter(sets))
