"""The zoo's index.json: which shipped models exist, their files, checksums, data, provenance and metrics.

    {"format": "amdcli-zoo-index", "version": 1,
     "models": [{"name", "file", "sha256", "bytes", "dataset", "scene", "contract", "provenance", "metrics",
                 "predict"}]}

`dataset` is the manifest's dataset name ("nuscenes", "eth-ucy"); `scene` is the ETH/UCY scene a
leave-one-out model held out (its test scene), null for nuScenes and for the model trained on every scene.
`predict` (optional) holds the `amd predict` settings the model's auto options follow, e.g. {"aggregate": "on"}.
The zoo folder is amdcli/zoo/models/ inside the installed package, or $AMD_ZOO_DIR when set (tests).
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

from amdcli.atomic import write_json
from amdcli.errors import AmdInputError

INDEX = "index.json"
INDEX_FORMAT = "amdcli-zoo-index"
INDEX_VERSION = 1
ZOO_ENV = "AMD_ZOO_DIR"
PACKAGE_ZOO = Path(__file__).resolve().parents[1] / "zoo" / "models"
ETH_UCY_SCENES = ("eth", "hotel", "univ", "zara1", "zara2")
VEHICLE_DATASETS = ("nuscenes",)


@dataclass(frozen=True)
class ZooModel:
    """One shipped model as the index lists it; `path` is its weights file."""

    name: str
    path: Path
    dataset: str
    scene: str | None
    sha256: str
    metrics: dict = field(default_factory=dict, compare=False, hash=False)
    provenance: dict = field(default_factory=dict, compare=False, hash=False)
    contract: dict = field(default_factory=dict, compare=False, hash=False)

    @property
    def test_parts(self) -> list[str]:
        return list(self.metrics.get("parts", []))


def zoo_dir(root: Path | str | None = None) -> Path:
    """The zoo folder: `root`, else $AMD_ZOO_DIR, else the package's amdcli/zoo/models/."""
    if root is not None:
        return Path(root)
    env = os.environ.get(ZOO_ENV)
    return Path(env) if env else PACKAGE_ZOO


def read_index(root: Path | str | None = None) -> list[dict]:
    """The index's model entries (an absent index.json is an empty zoo)."""
    path = zoo_dir(root) / INDEX
    if not path.is_file():
        return []
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise AmdInputError(path, f"not valid JSON ({exc.msg})") from None
    if data.get("format") != INDEX_FORMAT or data.get("version") != INDEX_VERSION:
        raise AmdInputError(path, f"not a version {INDEX_VERSION} {INDEX_FORMAT} file")
    return list(data.get("models", []))


def write_index(entries: list[dict], root: Path | str | None = None) -> Path:
    path = zoo_dir(root) / INDEX
    entries = sorted(entries, key=lambda e: (e["dataset"], e.get("scene") or "~", e["name"]))
    write_json({"format": INDEX_FORMAT, "version": INDEX_VERSION, "models": entries}, path)
    return path


def _model(entry: dict, root: Path) -> ZooModel:
    return ZooModel(entry["name"], root / entry["file"], entry["dataset"], entry.get("scene"), entry["sha256"],
                    entry.get("metrics", {}), entry.get("provenance", {}), entry.get("contract", {}))


def list_models(root: Path | str | None = None) -> list[ZooModel]:
    """Every shipped model, nuScenes first, then ETH/UCY by held-out scene, the all-scenes model last."""
    folder = zoo_dir(root)
    return [_model(e, folder) for e in read_index(folder)]


def get(name: str, root: Path | str | None = None) -> ZooModel:
    """The shipped model called `name`; an unknown name is refused, naming the known ones."""
    models = list_models(root)
    for m in models:
        if m.name == name:
            return m
    known = ", ".join(m.name for m in models) or "none shipped yet"
    raise AmdInputError(None, f"no shipped model named {name!r} (known: {known}; see `amd models`)")


def for_data(dataset: str, scene: str | None = None, root: Path | str | None = None) -> ZooModel | None:
    """The shipped model that fits data of `dataset` (the manifest's name), or None where none is shipped.

    nuScenes -> the nuScenes model. Any other (pedestrian) data set: an ETH/UCY scene ("zara1", or a part
    such as "zara1/test") -> the leave-one-out model that held that scene out (None if it is not shipped:
    the all-scenes model was trained on that scene's test data); anything else -> the model trained on
    every ETH/UCY scene.
    """
    models = list_models(root)
    if dataset in VEHICLE_DATASETS:
        return next((m for m in models if m.dataset == dataset), None)
    scene = (scene or "").strip("/").split("/")[0] or None
    pedestrian = [m for m in models if m.dataset not in VEHICLE_DATASETS]
    if scene in ETH_UCY_SCENES:
        return next((m for m in pedestrian if m.scene == scene), None)
    return next((m for m in pedestrian if m.scene is None), None)


def listed_sha256(path: Path) -> str | None:
    """The sha256 that the index.json beside `path` lists for it (None when no index lists the file)."""
    path = Path(path)
    try:
        entries = read_index(path.parent)
    except AmdInputError:
        return None
    return next((e["sha256"] for e in entries if e.get("file") == path.name), None)


def resolve_checkpoint(value: Path | str) -> Path:
    """`--checkpoint` as given: an existing file or folder, else a shipped model's name -> its weights file."""
    path = Path(value)
    text = str(value)
    if path.exists() or "/" in text or os.sep in text:
        return path
    names = [m.name for m in list_models()]
    if text in names:
        return get(text).path
    known = ", ".join(names) or "none shipped yet"
    raise AmdInputError(path, f"no such checkpoint file, and not a shipped model name (shipped: {known})")
