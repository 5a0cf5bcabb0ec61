"""What every command shares: turning an AmdInputError into one line on stderr and exit code 2."""

from __future__ import annotations

import functools
from typing import Callable, TypeVar

import typer
from rich.markup import escape

from amdcli.console import err_console
from amdcli.errors import AmdInputError

F = TypeVar("F", bound=Callable)


def exits_on_input_error(fn: F) -> F:
    """Decorate a command so a bad input prints `error: <file>: <problem>` and exits with code 2."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except AmdInputError as exc:
            err_console.print(f"[bold red]error:[/] {escape(str(exc))}", highlight=False, soft_wrap=True)
            raise typer.Exit(2) from None

    return wrapper  # type: ignore[return-value]
