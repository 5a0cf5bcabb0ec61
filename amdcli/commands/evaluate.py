"""`amd evaluate`: the paper's tables (and figures) from one or more prediction files."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from amdcli.commands.common import exits_on_input_error
from amdcli.config import load_config


@exits_on_input_error
def evaluate(
    predictions: Annotated[Optional[list[Path]], typer.Argument(metavar="PRED.parquet", help="Prediction "
                                                                "files (one per model and part; several give one "
                                                                "row per model; default: those in preds/ of the "
                                                                "data set of the newest one).")] = None,
    data: Annotated[Optional[Path], typer.Option(help="The preprocessed part folder (or the root holding several "
                                                 "parts; default: the data the predictions were made on).")] = None,
    out: Annotated[Path, typer.Option("--out", "-o", help="Report folder to create.")] = Path("report"),
    tails: Annotated[Optional[Path], typer.Option(help="tails.parquet, or a folder mirroring the parts "
                                                  "(default: tails.parquet beside each agents.parquet).")] = None,
    overwrite: Annotated[bool, typer.Option(help="Replace an existing report folder.")] = False,
    config: Annotated[Optional[Path], typer.Option(help="TOML file: ks, miss_threshold_m, horizons_s, "
                                                   "table1_horizon_s, figures, figure_cases, seed.")] = None,
    set_: Annotated[Optional[list[str]], typer.Option("--set", help="Override a config key: key=value.")] = None,
) -> None:
    """Score predictions: minADE_k / minFDE_k / MR_k (k = 1, 5, 10, K) on the long-tail subsets.

    Writes report.md, report.csv, report.json and figures/ (Fig. 3 style) to --out.

    Example: amd evaluate   (preds/*.parquet of one data set, against the data they were made on)
    Files: amd evaluate preds/val-nuscenes-full.parquet preds/val-cv.parquet --data data/nuscenes
    """
    from amdcli.evaluate.run import EvaluateConfig, run_evaluate

    cfg = load_config(EvaluateConfig, config, list(set_ or []))
    from amdcli.workspace.predictions import default_predictions, predictions_data

    predictions = list(predictions or []) or default_predictions()
    data = data if data is not None else predictions_data(predictions[0])
    from amdcli.threads import set_threads

    set_threads()                      # torch threads: the cores free now, as amd predict (amdcli/threads.py)
    run_evaluate(predictions, data, out, cfg, tails, overwrite)
