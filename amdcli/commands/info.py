"""`amd info`: what a file or folder of the pipeline is (stage, schema version, parts, counts, config, metrics)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.markup import escape

from amdcli.commands.common import exits_on_input_error


@exits_on_input_error
def info(
    path: Annotated[Path, typer.Argument(help="A preprocessed folder or part, a run folder, a checkpoint, "
                                         "any .parquet amdcli wrote, metrics.csv, a cluster or report folder.")],
) -> None:
    """Print what PATH is, from its own metadata: stage, schema version, parts and counts, a run's config and metrics.

    Example: amd info data/eth-ucy    amd info runs/eth-ucy-eth-full    amd info preds/eth-amd.parquet
    """
    from amdcli.console import console, print_summary
    from amdcli.info import describe

    found = describe(path)
    console.print(f"[bold]{escape(str(found.path))}[/]: {found.kind}", highlight=False, soft_wrap=True)
    if found.rows:
        print_summary("", ["", "value"], found.rows)
    for title, columns, rows in found.tables:
        print_summary(title, columns, rows)
