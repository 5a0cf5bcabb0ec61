"""`amd models`: the models shipped with amdcli and their recorded test metrics."""

from __future__ import annotations

import json
from typing import Annotated

import typer

from amdcli.commands.common import exits_on_input_error


@exits_on_input_error
def models(
    as_json: Annotated[bool, typer.Option("--json", help="Print the index entries (provenance, every "
                                          "recorded metric) as JSON instead of the table.")] = False,
) -> None:
    """List the shipped models: name (and the runs of an ensemble), data, held-out scene, test part and headline
    test metrics.

    Use a name with predict: amd predict data/eth-ucy/zara1/test --checkpoint eth-ucy-zara1

    Figures: ETH/UCY minADE/minFDE best of K (all, Top 1 %); nuScenes minADE5, minADE10, minFDE1, MR5 at 6 s.
    Example: amd models --json > zoo.json
    """
    from rich import box

    from amdcli.console import console, summary_table
    from amdcli.artifact.index import list_models, zoo_dir
    from amdcli.zoo.headline import headline
    from amdcli.artifact.index import read_index

    shipped = list_models()
    if as_json:
        typer.echo(json.dumps(read_index(), indent=2))
        return
    if not shipped:
        console.print(f"no models shipped yet ({zoo_dir() / 'index.json'} lists none)")
        return
    rows = []
    for m in shipped:
        part, figures = headline(m)
        runs = len(m.provenance.get("members") or []) + 1                 # an ensemble ships several runs
        rows.append((m.name + (f" ({runs} runs)" if runs > 1 else ""), m.dataset, m.scene or "-", part, figures))
    table = summary_table("shipped models (amd predict --checkpoint NAME)", ["name", "data", "held out", "test",
                                                                           "test metrics (m)"], rows, box.SIMPLE_HEAD)
    console.print(table)
