"""The `amd` console script: one Typer subcommand per pipeline stage."""

from __future__ import annotations

from typing import Annotated

import typer
from typer.core import TyperGroup

from amdcli import __version__
from amdcli.commands import cluster, demo, evaluate, info, label_tail, models, predict, preprocess, train

# pipeline order for `amd --help` (Typer would list the `preprocess` group after every plain command)
ORDER = ("preprocess", "label-tail", "train", "cluster", "predict", "evaluate", "demo", "models", "info")


class _PipelineOrder(TyperGroup):
    def list_commands(self, ctx) -> list[str]:
        return sorted(self.commands, key=lambda name: ORDER.index(name) if name in ORDER else len(ORDER))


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


# Stage registration, in pipeline order: each line adds one working command (see amdcli/commands/).
app.add_typer(preprocess.app, name="preprocess")
app.command("label-tail")(label_tail.label_tail)
app.command("train")(train.train)
app.command("cluster")(cluster.cluster)
app.command("predict")(predict.predict)
app.command("evaluate")(evaluate.evaluate)
app.command("demo")(demo.demo)
app.command("models")(models.models)
app.command("info")(info.info)


def main() -> None:
    app()


if __name__ == "__main__":
    main()
