"""`amd train`: the AMD model and its ablations, trained from a preprocessed folder into a run folder."""

from __future__ import annotations

from enum import Enum
from pathlib import Path
from typing import Annotated, Optional

import typer

from amdcli.commands.common import exits_on_input_error, toml_string
from amdcli.console import err_console


class Ablation(str, Enum):
    full = "full"
    noTA = "noTA"
    noMoCo = "noMoCo"
    noIC = "noIC"
    noDCL = "noDCL"
    base = "base"


@exits_on_input_error
def train(
    data_dir: Annotated[Optional[Path], typer.Argument(metavar="DATA", help="Preprocessed root (with "
                                                       "manifest.json) or one part folder (default: the one "
                                                       "data set in data/).")] = None,
    out: Annotated[Optional[Path], typer.Option("--out", "-o", help="Run folder: config.toml, recipe.toml, metrics.csv, "
                                                "last.pt, best.pt, pseudo_labels.parquet, loss_curve.png, run.json "
                                                "(default: runs/<dataset>-<ablation>, numbered -2, -3, ... when it "
                                                "holds a run; with --resume the newest of them).")] = None,
    config: Annotated[Optional[Path], typer.Option(help="TOML file of TrainConfig keys (see config.toml of a run).")] = None,
    ablation: Annotated[Optional[Ablation], typer.Option(help="Paper Table 6: full (F), noTA (B), noMoCo (C), "
                                                         "noIC (D), noDCL (E), base (A).")] = None,
    set_: Annotated[Optional[list[str]], typer.Option("--set", help="Override a config key: key=value "
                                                      "(e.g. epochs=5, model.hidden_dim=32).")] = None,
    resume: Annotated[bool, typer.Option(help="Continue the interrupted run in --out (default: the newest "
                                              "runs/<dataset>-<ablation>[-N]) exactly where last.pt left it.")] = False,
    overwrite: Annotated[bool, typer.Option(help="Start over in an --out that already holds a run.")] = False,
    init_labels: Annotated[Optional[Path], typer.Option(rich_help_panel="Research", help="clusters.parquet from `amd cluster`: the initial "
                                                        "pseudo-labels (fixed for the run under noIC; unused by base).")] = None,
    train_part: Annotated[Optional[str], typer.Option(help="Part to train on, e.g. eth/train (default: the part "
                                                      "DATA_DIR is, else 'train', else the one '<split>/train').")] = None,
    val_part: Annotated[Optional[str], typer.Option(help="Part to validate on (default: the train part's 'val' "
                                                    "sibling where it exists; 'none' = no validation; 'holdout:PREFIX,...' = the "
                                                    "train part's scenes whose id starts so, left out of training).")] = None,
    epochs: Annotated[Optional[int], typer.Option(help="Epochs (config key epochs).")] = None,
    batch_size: Annotated[Optional[int], typer.Option(help="Samples per step and process (batch_size).")] = None,
    seed: Annotated[Optional[int], typer.Option(help="Random seed (seed).")] = None,
    lambda1: Annotated[Optional[float], typer.Option(rich_help_panel="Research", help="Weight of L_moco (loss.lambda1; paper 1).")] = None,
    lambda2: Annotated[Optional[float], typer.Option(rich_help_panel="Research", help="Weight of L_dcl (loss.lambda2; paper 0.1).")] = None,
    m_early: Annotated[Optional[float], typer.Option(rich_help_panel="Research", help="MoCo-DT momentum, early stage (contrastive.m_early; 0.95).")] = None,
    m_mid: Annotated[Optional[float], typer.Option(rich_help_panel="Research", help="MoCo-DT momentum, middle stage (contrastive.m_mid; 0.99).")] = None,
    m_late: Annotated[Optional[float], typer.Option(rich_help_panel="Research", help="MoCo-DT momentum, late stage (contrastive.m_late; 0.999).")] = None,
    device: Annotated[str, typer.Option(help="torch device: auto (CUDA where present, else the CPU), cpu, "
                                        "cuda:0, ...")] = "auto",
    quiet: Annotated[bool, typer.Option(help="No progress bars or summary.")] = False,
) -> None:
    """Train AMD (or one of its ablations) and write the run folder; under torchrun every rank trains.

    Example: amd train --ablation noDCL   (the one data set in data/ -> runs/<dataset>-noDCL)
    Resume:  amd train --ablation noDCL --resume
    ETH/UCY: amd train data/eth-ucy --train-part zara1/train --epochs 30   (-> runs/eth-ucy-zara1-full)
    Unseen-scene validation: amd train data/eth-ucy --train-part eth/train --val-part holdout:crowds_zara01
    On a CPU it trains in one worker process per core (--set processes=N; processes=1: in this process).
    Several machines: torchrun --nnodes 2 --nproc-per-node 2 ... -m amdcli.cli train data/eth-ucy --out runs/zara1
    """
    from amdcli.console import phase

    with phase("starting (loading torch)", not quiet):
        from amdcli.train.config import TABLE8_OPTIONS
        from amdcli.train.run import run_training

    overrides = list(set_ or [])
    direct = {"ablation": ablation.value if ablation else None, "data.train_part": train_part,
              "data.val_part": val_part, "epochs": epochs, "batch_size": batch_size, "seed": seed}
    table8 = {"lambda1": lambda1, "lambda2": lambda2, "m_early": m_early, "m_mid": m_mid, "m_late": m_late}
    direct.update({TABLE8_OPTIONS[k]: v for k, v in table8.items()})
    for key, value in direct.items():
        if value is not None:
            overrides.append(f"{key}={toml_string(value)}" if isinstance(value, str) else f"{key}={value!r}")
    from amdcli.device import auto_device

    try:
        run_training(data_dir, out, config, overrides, resume=resume, overwrite=overwrite,
                     init_labels=init_labels, device=auto_device(device), quiet=quiet)
    except KeyboardInterrupt:                      # run_training has said how to continue
        raise typer.Exit(130) from None
