"""`amd predict`: multimodal trajectories for every sample of an agents table."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from amdcli.commands.common import exits_on_input_error
from amdcli.config import load_config


@exits_on_input_error
def predict(
    input_path: Annotated[Path, typer.Argument(metavar="INPUT", help="A part folder or any agents.parquet "
                                               "(a whole part or one scene).")],
    out: Annotated[Path, typer.Option("--out", "-o", help="predictions.parquet to write.")] = Path("predictions.parquet"),
    checkpoint: Annotated[Optional[Path], typer.Option(help="AMD checkpoint (RUN_DIR/best.pt) for --model amd.")] = None,
    model: Annotated[Optional[str], typer.Option(help="amd (needs --checkpoint), cv or kalman.")] = None,
    device: Annotated[Optional[str], typer.Option(help="torch device for the AMD model, e.g. cpu, cuda:0.")] = None,
    batch_size: Annotated[Optional[int], typer.Option(help="Samples per forward pass.")] = None,
    config: Annotated[Optional[Path], typer.Option(help="TOML file with keys model, batch_size, device.")] = None,
    set_: Annotated[Optional[list[str]], typer.Option("--set", help="Override a config key: key=value.")] = None,
) -> None:
    """Predict K trajectories with probabilities per sample (global and target frame, Laplace scales).

    Example: amd predict data/eth/test --checkpoint runs/eth/best.pt --out preds/eth-amd.parquet
    Baselines: amd predict data/eth/test --model cv --out preds/eth-cv.parquet
    """
    from amdcli.predict.run import PredictConfig, run_predict

    overrides = list(set_ or [])
    if model is None and checkpoint is None and not overrides and config is None:
        raise typer.BadParameter("give --checkpoint RUN_DIR/best.pt, or --model cv|kalman")
    for key, value in (("model", model), ("device", device), ("batch_size", batch_size)):
        if value is not None:
            overrides.append(f"{key}={value}" if key == "batch_size" else f'{key}="{value}"')
    cfg = load_config(PredictConfig, config, overrides)
    run_predict(input_path, out, cfg, checkpoint)
