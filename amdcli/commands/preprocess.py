"""`amd preprocess`: a group with one subcommand per raw data set (see preprocess_*.py beside this file)."""

from __future__ import annotations

import typer

app = typer.Typer(help="Turn a raw data set into the internal Parquet format (agents/lanes tables + manifest.json).",
                  no_args_is_help=True)

# Each data set's command registers itself here: app.command("eth-ucy")(preprocess_eth_ucy.eth_ucy), ...
from amdcli.commands import preprocess_nuscenes as _preprocess_nuscenes  # noqa: E402
app.command("nuscenes")(_preprocess_nuscenes.nuscenes)
from amdcli.commands import preprocess_eth_ucy as _preprocess_eth_ucy  # noqa: E402
app.command("eth-ucy")(_preprocess_eth_ucy.eth_ucy)
