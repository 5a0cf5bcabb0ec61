"""`amd preprocess nuscenes`: detect the input layout and run its reader.

Layouts: AgentFormer "nuscenes_pred" (nuscenes_agentformer.py) and the official devkit (nuscenes_devkit.py).
Both readers build their samples with nuscenes_samples.py from the parameters of nuscenes_config.py;
neither imports this module, so the readers and the dispatcher do not import each other.
"""

from __future__ import annotations

from pathlib import Path

from amdcli.errors import AmdInputError
from amdcli.preprocess.nuscenes_config import DT_S, NuScenesConfig
from amdcli.preprocess.nuscenes_samples import SceneTracks, concat_agents, dense_grid, scene_samples

__all__ = ["DT_S", "NuScenesConfig", "SceneTracks", "concat_agents", "dense_grid", "detect_layout",
           "preprocess_nuscenes", "scene_samples"]


def detect_layout(root: Path) -> str:
    """'agentformer' (label/ or mini/label/) or 'devkit' (v1.0-*/ tables); anything else is refused."""
    root = Path(root)
    if not root.exists():
        raise AmdInputError(root, "no such folder")
    if not root.is_dir():
        raise AmdInputError(root, "is a file; give the data set's root folder")
    if (root / "label").is_dir() or (root / "mini" / "label").is_dir():
        return "agentformer"
    if any(p.is_dir() for p in root.glob("v1.0-*")):
        return "devkit"
    raise AmdInputError(root, "unknown nuScenes layout: expected label/{train,val}/scene-*.txt (AgentFormer "
                              "'nuscenes_pred') or v1.0-*/*.json tables with maps/ (official devkit layout)")


def preprocess_nuscenes(root: Path, out: Path, cfg: NuScenesConfig, overwrite: bool = False,
                        quiet: bool = False) -> dict:
    """`amd preprocess nuscenes`: detect the layout, read every part, write OUT. Returns the manifest's parts."""
    from amdcli.config import to_dict
    from amdcli.preprocess.writer import write_preprocessed

    root = Path(root)
    layout = detect_layout(root)
    if Path(out).exists() and not overwrite:
        raise AmdInputError(out, "output folder already exists; pass --overwrite to replace it")
    cfg.check()
    if layout == "agentformer":
        from amdcli.preprocess.nuscenes_agentformer import agentformer_part_rows as part_rows
    else:
        from amdcli.preprocess.nuscenes_devkit import devkit_part_rows as part_rows
    params = {**to_dict(cfg), "dt_s": DT_S}
    return write_preprocessed(out, part_rows(root, cfg), dataset="nuscenes", source=root, layout=layout,
                              params=params, dt_s=DT_S, config=cfg, overwrite=overwrite, quiet=quiet)
