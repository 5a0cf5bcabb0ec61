"""Terminal output shared by every stage: one rich console, progress bars, summary tables.

Tables fit the console's width (80 columns when output is redirected): `summary_tables` splits a wide
table by columns, repeating its key columns, and numeric cells never wrap, so no number is cut in two.
"""

from __future__ import annotations

import re
import threading
import time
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


LOG_EVERY_S = 10.0      # where stderr is no terminal: one progress line per task at most this often


class LoggedProgress(Progress):
    """rich's Progress, which on a terminal draws bars; elsewhere (nohup, a log file, CI), where rich draws
    nothing until the end, it prints one line per visible task every LOG_EVERY_S instead: what, how far, the rate
    and the time left (or the time so far, for a step of unknown length)."""

    def __init__(self, *args, log_every_s: float = LOG_EVERY_S, **kwargs):
        super().__init__(*args, **kwargs)
        self.log_every_s = log_every_s
        self._logged: dict = {}
        self._begun: dict = {}          # task id -> what was already done when it was added (a resumed run)
        self._stop = threading.Event()
        self._beat: threading.Thread | None = None

    def start(self) -> None:
        if self.console.is_terminal:
            super().start()
        elif not self.disable and self._beat is None:   # no live display: rich would only print at the end
            self._stop.clear()
            self._beat = threading.Thread(target=self._heartbeat, daemon=True)
            self._beat.start()

    def stop(self) -> None:
        if self._beat is not None:
            self._stop.set()
            self._beat.join()
            self._beat = None
        if self.console.is_terminal:
            super().stop()

    def add_task(self, *args, **kwargs):
        task_id = super().add_task(*args, **kwargs)
        self._begun[task_id] = kwargs.get("completed", 0)
        return task_id

    def _heartbeat(self) -> None:
        started = time.monotonic()
        while not self._stop.wait(min(1.0, self.log_every_s)):
            now = time.monotonic()
            with self._lock:
                tasks = [t for t in self._tasks.values() if t.visible and not t.finished]
            for task in tasks:
                if now - self._logged.get(task.id, started) >= self.log_every_s:
                    self._logged[task.id] = now
                    self.console.print(progress_line(task, self._begun.get(task.id, 0)), highlight=False,
                                       soft_wrap=True)


def progress_line(task, begun: float = 0) -> str:
    """'what: done/total (p %), rate/s, ETA left' of a rich Task (elapsed time where the total is unknown); the
    rate counts only what was done since the task was added, `begun` being done already (a resumed run)."""
    elapsed = task.elapsed or 0.0
    info = str(task.fields.get("info", "") or "")
    tail = f"  {info}" if info else ""
    if task.total is None:
        return f"{task.description}: {elapsed:.0f} s so far{tail}"
    rate = (task.completed - begun) / elapsed if elapsed > 0 else 0.0
    left = (task.total - task.completed) / rate if rate > 0 else float("nan")
    pct = 100.0 * task.completed / task.total if task.total else 100.0
    eta = f"{left:.0f} s left" if left == left else "time left unknown"
    return (f"{task.description}: {task.completed:,.0f}/{task.total:,.0f} ({pct:.0f} %), {rate:,.1f}/s, "
            f"{eta}{tail}")


def progress(transient: bool = False) -> Progress:
    """A progress bar with count, elapsed time and ETA; use as a context manager.

    The bar shrinks first on a narrow terminal; the count, elapsed time and ETA keep their width,
    and the free-text `info` field is cut (never wrapped) to what is left. Without a terminal it prints a
    line every LOG_EVERY_S instead (LoggedProgress).
    """
    return LoggedProgress(TextColumn("[bold]{task.description}", table_column=_fixed()),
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
    with LoggedProgress(SpinnerColumn(), TextColumn("{task.description}"), TimeElapsedColumn(),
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
