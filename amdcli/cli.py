"""The `amd` console script: one Typer subcommand per pipeline stage."""

from __future__ import annotations

import typer

from amdcli.commands import cluster, demo, evaluate, label_tail, models, predict, preprocess, train

app = typer.Typer(
    name="amd",
    help="AMD long-tail trajectory prediction: preprocess -> label-tail -> train / cluster -> predict -> evaluate.",
    no_args_is_help=True,
    add_completion=False,
    rich_markup_mode="rich",
)


@app.callback()
def _root() -> None:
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


def main() -> None:
    app()


if __name__ == "__main__":
    main()
