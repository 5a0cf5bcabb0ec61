"""Rich live progress of a training run: epoch, step, samples/s, every loss term, ETA."""

from __future__ import annotations

import math
from contextlib import contextmanager
from typing import Iterator

from amdcli.console import err_console, phase, progress
from amdcli.train.metrics_log import LOSS_TERMS

SHOWN = LOSS_TERMS


def start_up(description: str, enabled: bool = True):
    """A spinner with elapsed time for one start-up step of the run (loading, padding, pseudo-labels)."""
    return phase(description, enabled)


class LiveProgress:
    """Two bars: the whole run (steps, ETA of the run, the latest step's loss terms) and the epoch in
    progress (steps, ETA of the epoch, samples/s)."""

    def __init__(self, epochs: int, total_steps: int, done_steps: int = 0, enabled: bool = True):
        self.epochs, self.enabled = epochs, enabled
        self.bar = progress() if enabled else None
        self.task = None
        self.run_task = (self.bar.add_task("run", total=total_steps, completed=done_steps, info="")
                         if self.bar is not None else None)

    def __enter__(self) -> "LiveProgress":
        if self.bar is not None:
            self.bar.__enter__()
        return self

    def __exit__(self, *exc) -> None:
        if self.bar is not None:
            self.bar.__exit__(*exc)

    def start_epoch(self, epoch: int, steps: int, done: int) -> None:
        if self.bar is None:
            return
        if self.task is not None:
            self.bar.remove_task(self.task)
        self.task = self.bar.add_task(f"epoch {epoch + 1}/{self.epochs}", total=steps, completed=done, info="")

    def step(self, step_in_epoch: int, samples_per_s: float, terms: dict[str, float]) -> None:
        if self.bar is None:
            return
        losses = " ".join(f"{k} {terms[k]:.2f}" for k in SHOWN if k in terms and not math.isnan(terms[k]))
        self.bar.update(self.task, completed=step_in_epoch, info=f"{samples_per_s:,.0f} samples/s")
        self.bar.update(self.run_task, advance=1, info=losses)

    @contextmanager
    def phase(self, description: str) -> Iterator[None]:
        """An extra line on the bars while the epoch's end runs (clustering, validation), gone after."""
        if self.bar is None:
            yield
            return
        task = self.bar.add_task(description, total=None, info="")
        try:
            yield
        finally:
            self.bar.remove_task(task)

    def end_epoch(self, row: dict) -> None:
        if self.bar is None:
            return
        val = ""
        if not math.isnan(row.get("val_min_ade", math.nan)):
            val = f"  val minADE {row['val_min_ade']:.3f} minFDE {row['val_min_fde']:.3f}"
        err_console.print(f"epoch {int(row['epoch'])}/{self.epochs}: loss {row['total']:.4f}  "
                          f"{row['samples_per_s']:,.0f} samples/s{val}", highlight=False)
