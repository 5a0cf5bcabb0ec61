"""`amd preprocess nuscenes`: nuScenes (AgentFormer "nuscenes_pred" or official devkit layout) -> Parquet."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from amdcli.commands.common import exits_on_input_error


@exits_on_input_error
def nuscenes(
    dataroot: Annotated[Optional[Path], typer.Argument(metavar="DATAROOT", help="The data set's root: label/ + "
                                                       "map_0.1/ (AgentFormer layout) or v1.0-*/ + maps/ (official "
                                                       "devkit layout), detected automatically (default: "
                                                       "$NUSCENES_DATAROOT, else /data/sets/nuscenes, "
                                                       "~/data/sets/nuscenes, ~/nuscenes, ...).")] = None,
    out: Annotated[Path, typer.Option("--out", "-o", help="Output folder (manifest.json, <part>/agents.parquet, "
                                      "<part>/lanes.parquet, config.toml).")] = Path("data/nuscenes"),
    overwrite: Annotated[bool, typer.Option(help="Replace OUT if it exists.")] = False,
    workers: Annotated[Optional[int], typer.Option(help="Processes over scenes (default 2).")] = None,
    config: Annotated[Optional[Path], typer.Option(help="TOML file with NuScenesConfig keys "
                                                   "(see docs/data-format.md).")] = None,
    set_: Annotated[Optional[list[str]], typer.Option("--set", help="Override a config key: key=value, "
                                                      "e.g. --set max_lanes=32 or --set lanes=false.")] = None,
) -> None:
    """Turn nuScenes into agents/lanes tables: one sample per prediction-challenge target, 2 s history, 6 s future.

    Example: amd preprocess nuscenes   ($NUSCENES_DATAROOT or a usual place -> data/nuscenes)
    A root of either layout (the official one needs: pip install "amdcli\\[nuscenes]"):
    amd preprocess nuscenes /data/sets/nuscenes
    """
    from amdcli.config import load_config
    from amdcli.preprocess.nuscenes import NuScenesConfig, preprocess_nuscenes
    from amdcli.workspace.raw_roots import find_raw_root

    overrides = list(set_ or []) + ([f"workers={workers}"] if workers is not None else [])
    preprocess_nuscenes(find_raw_root("nuscenes", dataroot), out, load_config(NuScenesConfig, config, overrides),
                        overwrite=overwrite)
