"""`amd preprocess eth-ucy`: thin command over amdcli.preprocess.eth_ucy.preprocess_eth_ucy."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from amdcli.commands.common import exits_on_input_error


@exits_on_input_error
def eth_ucy(
    raw_dir: Annotated[Optional[Path], typer.Argument(metavar="RAW_DIR", help="Social-GAN layout: "
                                                      "<split>/{train,val,test}/*.txt (tab- or space-separated "
                                                      "`frame ped x y`), or one split folder (default: "
                                                      "$ETH_UCY_ROOT, else ./datasets, ~/datasets/eth_ucy, ...).")] = None,
    out: Annotated[Path, typer.Option("--out", "-o", help="Output folder (manifest.json, config.toml, "
                                      "<split>/<subset>/agents.parquet).")] = Path("data/eth-ucy"),
    overwrite: Annotated[bool, typer.Option(help="Replace OUT if it exists.")] = False,
    workers: Annotated[Optional[int], typer.Option(help="Processes over the distinct files (default 2).")] = None,
    config: Annotated[Optional[Path], typer.Option(help="TOML file with EthUcyConfig keys: history_steps, "
                                                        "future_steps, min_ped, max_neighbors, workers.")] = None,
    set_: Annotated[Optional[list[str]], typer.Option("--set", help="Override a config key: key=value, "
                                                      "e.g. --set max_neighbors=8.")] = None,
) -> None:
    """Window ETH/UCY with the Social-GAN protocol: 8 observed + 12 future frames at 2.5 Hz, stride 1.

    A sample is a pedestrian annotated in all 20 frames of a window that more than one pedestrian spans; the other pedestrians of the window are its neighbours (nearest 16 by default).

    Example: amd preprocess eth-ucy   ($ETH_UCY_ROOT or a usual place -> data/eth-ucy)
    One split only: amd preprocess eth-ucy datasets/zara1 --out data/zara1 --set max_neighbors=8
    """
    from amdcli.config import load_config
    from amdcli.preprocess.eth_ucy import EthUcyConfig, preprocess_eth_ucy
    from amdcli.workspace.raw_roots import find_raw_root

    overrides = list(set_ or []) + ([f"workers={workers}"] if workers is not None else [])
    preprocess_eth_ucy(find_raw_root("eth-ucy", raw_dir), out, load_config(EthUcyConfig, config, overrides),
                       overwrite=overwrite)
