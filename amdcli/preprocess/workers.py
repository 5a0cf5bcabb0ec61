"""Worker processes shared by the preprocess readers: one fork pool, and an ordered map over it that carries an
`AmdInputError` back from a worker (it does not pickle as raised), with a transient progress bar."""

from __future__ import annotations

import contextlib

from amdcli.console import err_console, progress
from amdcli.errors import AmdInputError


def transient_progress(quiet: bool = False):
    """A transient progress bar (a line every 10 s where stderr is no terminal); nothing with `quiet`."""
    bar = progress(transient=True)
    bar.disable = quiet                                  # rich's own switch: start/stop do nothing
    return bar


def _guarded(args):
    """Run fn(task) in a worker; an AmdInputError comes back as a value."""
    fn, task = args
    try:
        return True, fn(task)
    except AmdInputError as exc:
        return False, (exc.path, exc.message)


def _quiet_signals() -> None:
    """In a worker: Ctrl-C is the parent's to handle, SIGTERM (pool.terminate) ends it without a traceback."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


@contextlib.contextmanager
def worker_pool(workers: int):
    """A process pool (fork where the platform has it: no re-import), or None for workers <= 1."""
    if workers <= 1:
        yield None
        return
    import multiprocessing as mp

    ctx = mp.get_context("fork" if "fork" in mp.get_all_start_methods() else "spawn")
    pool = ctx.Pool(workers, initializer=_quiet_signals)
    try:
        yield pool
    finally:
        pool.terminate()


def map_tasks(fn, tasks: list, pool, description: str, sizes: list[int] | None = None, quiet: bool = False) -> list:
    """[fn(task) for task in tasks] on `pool` (or in-process), order kept, with a progress bar over
    sum(sizes) advancing by each task's size; the first AmdInputError (in task order) is raised here."""
    sizes = sizes or [1] * len(tasks)
    calls = ((fn, t) for t in tasks)
    stream = pool.imap(_guarded, calls) if pool is not None else map(_guarded, calls)
    results = []
    with transient_progress(quiet) as bar:
        job = bar.add_task(description, total=sum(sizes), info="")
        for (ok, value), size in zip(stream, sizes):
            if not ok:
                raise AmdInputError(*value)
            results.append(value)
            bar.advance(job, size)
    return results
