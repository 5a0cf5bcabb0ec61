"""The `amd` console script: one Typer subcommand per pipeline stage."""

from __future__ import annotations

import typer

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


# Stage registration: each line adds one working command (see amdcli/commands/).
from amdcli.commands import train as _train  # noqa: E402
app.command("train")(_train.train)
from amdcli.commands import cluster as _cluster  # noqa: E402
app.command("cluster")(_cluster.cluster)
from amdcli.commands import preprocess as _preprocess  # noqa: E402
app.add_typer(_preprocess.app, name="preprocess")
from amdcli.commands import predict as _predict  # noqa: E402
app.command("predict")(_predict.predict)
from amdcli.commands import evaluate as _evaluate  # noqa: E402
app.command("evaluate")(_evaluate.evaluate)
from amdcli.commands import demo as _demo  # noqa: E402
app.command("demo")(_demo.demo)
from amdcli.commands import label_tail as _label_tail  # noqa: E402
app.command("label-tail")(_label_tail.label_tail)


def main() -> None:
    app()


if __name__ == "__main__":
    main()
