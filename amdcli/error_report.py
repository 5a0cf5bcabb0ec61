"""One line on stderr and exit code 2 for a bad input or an operating-system error: what every command and
the training worker processes share."""

from __future__ import annotations

import functools
from typing import Callable, TypeVar

import typer
from rich.markup import escape

from amdcli.console import err_console
from amdcli.errors import AmdInputError

F = TypeVar("F", bound=Callable)


def os_error_message(exc: OSError) -> str:
    """`<file>: <problem>` of an OSError (e.g. a read-only folder, an --out under a regular file)."""
    problem = exc.strerror or str(exc)
    files = [str(f) for f in (exc.filename, exc.filename2) if f is not None]
    return f"{' -> '.join(files)}: {problem}" if files else problem


def exits_on_input_error(fn: F) -> F:
    """Decorate a command so a bad input or an OS error prints `error: <file>: <problem>` and exits with code 2."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except (AmdInputError, OSError) as exc:
            text = str(exc) if isinstance(exc, AmdInputError) else os_error_message(exc)
            err_console.print(f"[bold red]error:[/] {escape(text)}", highlight=False, soft_wrap=True)
            raise typer.Exit(2) from None

    return wrapper  # type: ignore[return-value]
