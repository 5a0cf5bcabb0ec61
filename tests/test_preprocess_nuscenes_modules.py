"""The nuScenes preprocessing modules import in one direction: dispatcher -> readers -> shared pieces."""

from __future__ import annotations

import ast
from pathlib import Path

import amdcli.preprocess as pkg

PRE = Path(pkg.__file__).parent
READERS = ("nuscenes_agentformer", "nuscenes_devkit", "raster_lanes")
SHARED = ("nuscenes_config", "nuscenes_samples")


def imported(module: str) -> set[str]:
    """Every amdcli module `module` imports, at the top or inside a function."""
    tree = ast.parse((PRE / f"{module}.py").read_text())
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("amdcli"):
            names.add(node.module)
        elif isinstance(node, ast.Import):
            names.update(a.name for a in node.names if a.name.startswith("amdcli"))
    return names


def test_readers_and_shared_pieces_do_not_import_the_dispatcher():
    for module in READERS + SHARED:
        assert "amdcli.preprocess.nuscenes" not in imported(module), module
    for module in SHARED:
        assert not {f"amdcli.preprocess.{r}" for r in READERS} & imported(module), module


def test_the_dispatcher_still_exports_the_shared_names():
    from amdcli.preprocess import nuscenes, nuscenes_config, nuscenes_samples

    assert nuscenes.NuScenesConfig is nuscenes_config.NuScenesConfig
    assert nuscenes.scene_samples is nuscenes_samples.scene_samples
    assert nuscenes.DT_S == 0.5
