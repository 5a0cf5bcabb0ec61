"""manifest.json of a preprocessed folder: schema version, source, parameters, counts per part."""

from __future__ import annotations

import json
from pathlib import Path

from amdcli import __version__
from amdcli.atomic import write_json
from amdcli.data.schema import SCHEMA_VERSION
from amdcli.errors import AmdInputError

MANIFEST = "manifest.json"
AGENTS = "agents.parquet"
LANES = "lanes.parquet"
TAILS = "tails.parquet"   # written beside agents.parquet by `amd label-tail`


def write_manifest(out: Path, dataset: str, source: Path, layout: str, params: dict, parts: dict) -> None:
    """parts: {"eth/test": {"samples": ..., "agent_rows": ..., "lane_rows": ...}, ...}."""
    write_json({"schema_version": SCHEMA_VERSION, "stage": "preprocess", "amdcli_version": __version__,
                "dataset": dataset, "source": {"path": str(Path(source).resolve()), "layout": layout},
                "params": params, "parts": parts}, Path(out) / MANIFEST)


def read_manifest(root: Path) -> dict:
    path = Path(root) / MANIFEST
    if not path.is_file():
        raise AmdInputError(root, f"not a preprocessed folder (no {MANIFEST}); run `amd preprocess` first")
    try:
        manifest = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise AmdInputError(path, f"not valid JSON ({exc.msg})") from None
    if not isinstance(manifest, dict):
        raise AmdInputError(path, "not a manifest (not a JSON object)")
    version = manifest.get("schema_version")
    if type(version) is not int or version != SCHEMA_VERSION:
        raise AmdInputError(path, f"schema version {version!r} is not supported "
                                  f"(this amdcli reads version {SCHEMA_VERSION}); re-run `amd preprocess`")
    parts = manifest.get("parts")
    for name in parts if isinstance(parts, dict) else ():
        inside = (Path(root) / name).resolve()
        if Path(name).is_absolute() or ".." in Path(name).parts or Path(root).resolve() not in inside.parents:
            raise AmdInputError(path, f"part name {name!r} is not a folder inside the preprocessed root; "
                                      "re-run `amd preprocess`")
    return manifest


def find_root(path: Path) -> Path:
    """The preprocessed root (the folder holding manifest.json) at or above `path`."""
    path = Path(path).resolve()
    for p in (path, *path.parents):
        if (p / MANIFEST).is_file():
            return p
    raise AmdInputError(path, f"not inside a preprocessed folder (no {MANIFEST} here or above)")


def part_dirs(path: Path) -> dict[str, Path]:
    """Parts under `path` ({"eth/test": dir, ...}): every part of a root, or the one part `path` is."""
    path = Path(path)
    if not path.exists():
        raise AmdInputError(path, "no such file or folder")
    if (path / AGENTS).is_file():
        root = find_root(path)
        return {path.resolve().relative_to(root).as_posix(): path}
    manifest = read_manifest(path)
    if not isinstance(manifest.get("parts"), dict) or not manifest["parts"]:
        raise AmdInputError(path / MANIFEST, "lists no parts (nothing to read); re-run `amd preprocess`")
    parts = {name: path / name for name in manifest["parts"]}
    for name, d in parts.items():
        if not (d / AGENTS).is_file():
            raise AmdInputError(d / AGENTS, f"part '{name}' listed in {MANIFEST} is missing")
    return parts


def lanes_listed(agents_path: Path) -> bool:
    """Whether the manifest above `agents_path` lists lane rows for its part (False outside a root)."""
    agents_path = Path(agents_path).resolve()
    try:
        root = find_root(agents_path.parent)
        info = read_manifest(root).get("parts", {}).get(agents_path.parent.relative_to(root).as_posix())
    except (AmdInputError, ValueError):
        return False
    return isinstance(info, dict) and bool(info.get("lane_rows"))
