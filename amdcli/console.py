"""Terminal output shared by every stage: one rich console, progress bars, summary tables.

Tables fit the console's width (80 columns when output is redirected): `summary_tables` splits a wide
table by columns, repeating its key columns, and numeric cells never wrap, so no number is cut in two.
"""

from __future__ import annotations

import re
from contextlib import contextmanager
from typing import Iterable, Iterator, Sequence

from rich import box as boxes
from rich.console import Console, Group
from rich.measure import Measurement
from rich.progress import (BarColumn, MofNCompleteColumn, Progress, SpinnerColumn, TextColumn,
                           TimeElapsedColumn, TimeRemainingColumn)
from rich.table import Table

console = Console()
err_console = Console(stderr=True)

NUMERIC = re.compile(r"^[-+]?(\d[\d,]*(\.\d*)?|\.\d+|nan|inf)([eE][-+]?\d+)?%?"
                     r"(\s*[/(]\s*[-+]?(\d[\d,.]*|nan|inf)%?\)?)*$|^-$")


def progress(transient: bool = False) -> Progress:
    """A progress bar with count, elapsed time and ETA; use as a context manager.

    The bar shrinks first on a narrow terminal; the count, elapsed time and ETA keep their width,
    and the free-text `info` field is cut (never wrapped) to what is left.
    """
    return Progress(TextColumn("[bold]{task.description}", table_column=_fixed()),
                    BarColumn(bar_width=None, table_column=_fixed(ratio=1, min_width=4)),
                    MofNCompleteColumn(table_column=_fixed()), TimeElapsedColumn(table_column=_fixed()),
                    TimeRemainingColumn(table_column=_fixed()),
                    TextColumn("{task.fields[info]}", table_column=_fixed(ratio=2, overflow="ellipsis")),
                    console=err_console, transient=transient, expand=True)


def _fixed(ratio: int | None = None, min_width: int | None = None, overflow: str = "crop"):
    from rich.table import Column

    return Column(no_wrap=True, ratio=ratio, min_width=min_width, overflow=overflow)


@contextmanager
def phase(description: str, enabled: bool = True) -> Iterator[None]:
    """A spinner with elapsed time for one step of unknown length (loading, padding, k-means);
    gone when the step ends. Nothing is shown where `enabled` is false."""
    if not enabled:
        yield
        return
    with Progress(SpinnerColumn(), TextColumn("{task.description}"), TimeElapsedColumn(),
                  console=err_console, transient=True) as bar:
        bar.add_task(description, total=None)
        yield


def is_numeric(cell: object) -> bool:
    """A number, a percentage, "a/b", "n (p%)" or "-": cells that must not wrap."""
    return isinstance(cell, (int, float)) or bool(NUMERIC.match(str(cell).strip()))


def _cell(v: object) -> str:
    return f"{v:.3f}" if isinstance(v, float) else str(v)


def summary_table(title: str, columns: Sequence[str], rows: Iterable[Sequence[object]],
                  box: boxes.Box = boxes.HEAVY_HEAD) -> Table:
    """A rich table with right-aligned numbers; floats are shown with 3 decimals.

    Columns whose cells are all numeric never wrap; the others fold where they must.
    """
    rows = [list(r) for r in rows]
    table = Table(title=title, box=box)
    for i, c in enumerate(columns):
        numeric = all(is_numeric(r[i]) for r in rows if i < len(r))
        table.add_column(c, justify="left" if i == 0 else "right", no_wrap=numeric and i > 0,
                         overflow="fold")
    for row in rows:
        table.add_row(*[_cell(v) for v in row])
    return table


def table_width(table: Table) -> int:
    """The width `table` takes unwrapped."""
    options = console.options.update(width=10_000, max_width=10_000)
    return Measurement.get(console, options, table).maximum


def summary_tables(title: str, columns: Sequence[str], rows: Iterable[Sequence[object]], keep: int = 1,
                   width: int | None = None, box: boxes.Box = boxes.HEAVY_HEAD) -> list[Table]:
    """`summary_table`, split by columns into tables that each fit `width` (default: the console's);
    the first `keep` columns (the row labels) repeat in every one, titled "(1/2)", "(2/2)"."""
    rows = [list(r) for r in rows]
    width = width or console.width
    keep = min(keep, len(columns))
    key = list(range(keep))

    def build(cols: list[int], name: str) -> Table:
        return summary_table(name, [columns[i] for i in cols], [[r[i] for i in cols] for r in rows], box)

    groups: list[list[int]] = []
    current: list[int] = []
    for i in range(keep, len(columns)):
        if current and table_width(build(key + current + [i], title)) > width:
            groups.append(current)
            current = []
        current.append(i)
    groups.append(current)
    if len(groups) == 1:
        return [build(key + groups[0], title)]
    return [build(key + g, f"{title} ({j}/{len(groups)})") for j, g in enumerate(groups, 1)]


def print_summary(title: str, columns: Sequence[str], rows: Iterable[Sequence[object]], keep: int = 1,
                  box: boxes.Box = boxes.HEAVY_HEAD, out: Console | None = None) -> None:
    """Print `summary_tables(...)` on `out` (default: the console), each fitting its width."""
    out = out or console
    out.print(Group(*summary_tables(title, columns, rows, keep, out.width, box)))
