"""`amd label-tail`: the paper's three long-tail criteria for every sample of a preprocessed folder."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from amdcli.commands.common import exits_on_input_error


@exits_on_input_error
def label_tail(
    input_path: Annotated[Path, typer.Argument(metavar="INPUT", help="A preprocessed folder (all its parts) "
                                               "or one part folder, e.g. data/eth/test.")],
    out: Annotated[Optional[Path], typer.Option("--out", "-o", help="Write under this folder, mirroring the "
                                                "part layout, instead of beside each agents.parquet.")] = None,
    by: Annotated[Optional[Path], typer.Option("--by", help="Rank difficulty by this predictions.parquet's "
                                               "minFDE instead of the Kalman reference's FDE.")] = None,
    config: Annotated[Optional[Path], typer.Option(help="TOML file of thresholds (see docs/long-tail.md).")] = None,
    set_: Annotated[Optional[list[str]], typer.Option("--set", help="Override a config key, e.g. "
                                                      "vehicle_state.vehicle.sharp_turn_deg=45.")] = None,
    overwrite: Annotated[bool, typer.Option(help="Replace existing tails files (or the --out folder).")] = False,
    figures: Annotated[bool, typer.Option(help="Write tails.png (Fig. 1 a-c) per part.")] = True,
) -> None:
    """Label the long tail: Top 1-5% by prediction error, lowest-TTC risk, vehicle-state tags (RA/RD/SLC/ST).

    Writes tails.parquet (one row per sample), tails.toml (the resolved thresholds) and tails.png per part.

    Example: amd label-tail data/nuscenes --set risk.radius_rule="half_width"
    By a model's error: amd label-tail data/nuscenes/val --by preds/val-cv.parquet --out tails/val-cv
    """
    from amdcli.config import load_config
    from amdcli.tails.config import TailConfig
    from amdcli.tails.label import label_tail as run

    overrides = list(set_ or [])
    if not figures:
        overrides.append("figures=false")
    cfg = load_config(TailConfig, config, overrides)
    from amdcli.threads import set_threads

    set_threads()                      # torch threads: the cores free now, as amd predict (amdcli/threads.py)
    run(input_path, cfg, out=out, by=by, overwrite=overwrite)
