"""`amd demo`: the whole pipeline on a built-in example (or real raw data) in one fresh folder."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from amdcli.commands.common import exits_on_input_error
from amdcli.config import load_config


@exits_on_input_error
def demo(
    out: Annotated[Path, typer.Option("--out", "-o", help="Fresh folder for every stage's output.")] = Path("demo-run"),
    data: Annotated[Optional[Path], typer.Option(help="Real raw data instead of the built-in example: ETH/UCY "
                                                 "(<split>/{train,val,test}/*.txt) or nuScenes.")] = None,
    overwrite: Annotated[bool, typer.Option(help="Replace a non-empty --out.")] = False,
    config: Annotated[Optional[Path], typer.Option(help="TOML file: seed, epochs, batch_size, hidden_dim, "
                                                   "limit_train, figures.")] = None,
    set_: Annotated[Optional[list[str]], typer.Option("--set", help="Override a config key, e.g. epochs=2.")] = None,
) -> None:
    """Run preprocess -> label-tail -> train (short) -> cluster -> predict (AMD, CV, Kalman) -> evaluate.

    On the built-in example it takes under three minutes on 2 cores, and ends with a table of where
    each output is.

    Example: amd demo --out demo-run
    Real data: amd demo --data "$ETH_UCY_ROOT" --out demo-eth   (a Social-GAN ETH/UCY folder)
    """
    from amdcli.demo import DemoConfig, run_demo

    run_demo(out, load_config(DemoConfig, config, list(set_ or [])), data, overwrite)
