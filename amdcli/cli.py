"""The `amd` console script: one Typer subcommand per pipeline stage."""

from __future__ import annotations

from typing import Annotated

import typer
from typer.core import TyperGroup

from amdcli import __version__
from amdcli.commands import cluster, demo, evaluate, info, label_tail, models, predict, preprocess, train

# Stage registration, in pipeline order: each entry is one working command (see amdcli/commands/); a Typer app
# is a command group (preprocess's data sets)
STAGES = {"preprocess": preprocess.app, "label-tail": label_tail.label_tail, "train": train.train,
          "cluster": cluster.cluster, "predict": predict.predict, "evaluate": evaluate.evaluate, "demo": demo.demo,
          "models": models.models, "info": info.info}


class _PipelineOrder(TyperGroup):
    """`amd --help` lists STAGES in their order (Typer would put the preprocess group after every command)."""

    def list_commands(self, ctx) -> list[str]:
        order = list(STAGES)
        return sorted(self.commands, key=lambda name: order.index(name) if name in order else len(order))


app = typer.Typer(
    name="amd",
    cls=_PipelineOrder,
    help="AMD long-tail trajectory prediction: preprocess -> label-tail -> train / cluster -> predict -> evaluate.",
    no_args_is_help=True,
    add_completion=True,
    rich_markup_mode="rich",
)


def _hide_bool_types() -> None:
    """Help lists a flag as `--overwrite / --no-overwrite` with its default, without a `<bool>` type column."""
    from typer.core import TyperOption

    shown = TyperOption.display_type_rich
    if getattr(shown, "amdcli", False):
        return

    def display_type_rich(self, ctx):
        return None if self.is_bool_flag else shown(self, ctx)

    display_type_rich.amdcli = True
    TyperOption.display_type_rich = display_type_rich


_hide_bool_types()


def _version(value: bool) -> None:
    if value:
        typer.echo(f"amd (amdcli) {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[bool, typer.Option("--version", callback=_version, is_eager=True,
                                          help="Print the version and exit.")] = False,
) -> None:
    """AMD (ICCV 2025) as a command-line tool. Run `amd demo` for the whole pipeline on a built-in example."""


for _name, _stage in STAGES.items():
    if isinstance(_stage, typer.Typer):
        app.add_typer(_stage, name=_name)
    else:
        app.command(_name)(_stage)


def main() -> None:
    app()


if __name__ == "__main__":
    main()
