"""`amd preprocess`: a group with one subcommand per raw data set (see preprocess_*.py beside this file)."""

from __future__ import annotations

import typer

from amdcli.commands import preprocess_eth_ucy, preprocess_nuscenes

app = typer.Typer(help="Turn a raw data set into the internal Parquet format (agents/lanes tables + manifest.json).",
                  no_args_is_help=True)

app.command("eth-ucy")(preprocess_eth_ucy.eth_ucy)
app.command("nuscenes")(preprocess_nuscenes.nuscenes)
