"""`amd train` on every core of one machine without torchrun: one process per core, one thread each.

On this project's 2-core CPUs two processes of one thread train faster than one process of two threads
(docs/benchmarks.md, `## train`): the model's ops are small, and two threads wait on each other for each.
So a plain `amd train` on a CPU starts `processes` workers itself (config key `processes`, 0 = auto: one
per usable core), the same DistributedDataParallel (gloo) code path torchrun drives; the parent only
supervises: it waits, stops the others when one fails, and exits with the failing worker's code. Under
torchrun, on a GPU, or for a training set too small to give each process `MIN_STEPS` steps an epoch, one
process trains as before.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
import socket
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

from amdcli.data.manifest import AGENTS

MIN_STEPS = 20          # fewer steps per process and epoch than this: not worth starting workers
MAX_AUTO = 8            # auto never starts more processes than this


def usable_cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:                       # not Linux
        return os.cpu_count() or 1


def count_samples(train_dir: Path, limit: int = 0) -> int:
    """Samples in a part (one target row each), read from one column; `limit` as data.limit_train.
    0 for a file that cannot be read so: one process then trains, and its loading reports the problem."""
    try:
        n = int(np.count_nonzero(pq.read_table(Path(train_dir) / AGENTS, columns=["is_target"])
                                 .column("is_target").to_numpy(zero_copy_only=False)))
    except Exception:  # noqa: BLE001 - any unreadable file: the checked reader of the one process says why
        return 0
    return min(n, limit) if limit > 0 else n


def auto_processes(requested: int, n_samples: int, batch_size: int, device: str, saved: int | None = None) -> int:
    """How many processes to train with: `requested` (> 0), else the world size a resumed run had,
    else one per usable core, fewer where each would get under MIN_STEPS steps an epoch; 1 on a GPU."""
    if requested > 0:
        return requested
    if saved:
        return saved
    if not device.startswith("cpu"):
        return 1
    n = min(usable_cores(), MAX_AUTO)
    while n > 1 and n_samples // n // batch_size < MIN_STEPS:
        n -= 1
    return n


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _die_with(parent: int) -> None:
    """Ask Linux to SIGTERM this worker when its parent dies, even by SIGKILL (prctl PR_SET_PDEATHSIG), so
    that no orphan trains on and writes the run folder; exit at once if the parent is already gone."""
    if sys.platform.startswith("linux"):
        import ctypes

        try:
            ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)          # 1 = PR_SET_PDEATHSIG
        except (OSError, AttributeError):                                      # no prctl: the parent's handler
            pass
    if os.getppid() != parent:
        sys.exit(1)


class _Terminated(Exception):
    """SIGTERM reached the supervising parent."""


def _raise_terminated(signum, frame):
    raise _Terminated()


def _worker(train, rank: int, world: int, port: int, threads: int, kwargs: dict, parent: int) -> None:
    """One rank: torchrun's environment, then `train` (the ordinary `run_training`, which sees a torchrun launch).
    Rank 0 alone reports a bad input (as every command does: one line, exit 2) and draws progress."""
    _die_with(parent)
    os.environ.update(RANK=str(rank), LOCAL_RANK=str(rank), WORLD_SIZE=str(world), LOCAL_WORLD_SIZE=str(world),
                      MASTER_ADDR="127.0.0.1", MASTER_PORT=str(port), OMP_NUM_THREADS=str(threads))
    import typer

    from amdcli.error_report import exits_on_input_error
    from amdcli.errors import AmdInputError

    import torch

    torch.set_num_threads(threads)
    kwargs["quiet"] = kwargs.get("quiet", False) or rank > 0
    code = 0
    try:
        if rank == 0:
            exits_on_input_error(train)(**kwargs)
        else:
            train(**kwargs)
    except typer.Exit as exc:
        code = exc.exit_code
    except (AmdInputError, OSError):
        code = 2
    except KeyboardInterrupt:
        code = 130
    _exit_now(code)


def _exit_now(code: int) -> None:
    """End a worker without interpreter finalization: its files are written and its process group destroyed by
    then, and gloo's threads can abort the finalization (SIGABRT, "terminate called without an active
    exception"), which the parent reports as "killed by signal 6" (seen once in CI)."""
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


CTRL_C_GRACE_S = 10.0  # after Ctrl-C, how long the workers have to stop on their own (all together) before SIGTERM


def _resume(kwargs: dict) -> str:
    from amdcli.train.run_folder import resume_command

    return resume_command(kwargs["data_dir"], kwargs["out"])


def stop_workers(procs: list, grace_s: float) -> None:
    """Wait `grace_s` in all for the started processes to end on their own (after Ctrl-C every worker got the
    SIGINT, but one may sit in a collective whose peer is gone), then SIGTERM what is left, SIGKILL after as long
    again, and reap them all."""
    deadline = time.monotonic() + grace_s
    for p in procs:
        p.join(max(0.0, deadline - time.monotonic()))
    for p in procs:
        if p.is_alive():
            p.terminate()
            p.join(max(grace_s, 1.0))
        if p.is_alive():
            p.kill()
        p.join()


def run_workers(world: int, kwargs: dict, train) -> int:
    """Train with `world` worker processes (kwargs of run_training); -> the exit code (0 when all succeed).

    A worker that fails stops the others (the rest would wait for it in the next collective); a worker
    killed by a signal gives exit code 1 with a line saying so. SIGTERM to the parent stops the workers
    (exit code 143; continue with --resume), and a worker whose parent dies stops too."""
    threads = max(1, usable_cores() // world)
    port = _free_port()
    ctx = mp.get_context("spawn")
    procs = [ctx.Process(target=_worker, args=(train, r, world, port, threads, dict(kwargs), os.getpid()))
             for r in range(world)]
    code = 0
    try:
        previous = signal.signal(signal.SIGTERM, _raise_terminated)
    except ValueError:                           # not the main thread: the workers' parent-death signal remains
        previous = None
    try:
        for p in procs:
            p.start()
        while any(p.is_alive() for p in procs):
            failed = [p for p in procs if p.exitcode not in (None, 0)]
            if failed:
                code = failed[0].exitcode
                break
            time.sleep(0.2)
    except KeyboardInterrupt:
        code = 130
    except _Terminated:
        code = 143
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
    started = [p for p in procs if p.pid is not None]       # a signal may come while they start
    stop_workers(started, CTRL_C_GRACE_S if code == 130 else 0.0)
    from amdcli.console import err_console

    if code == 143:
        err_console.print(f"error: training stopped by SIGTERM; continue with: {_resume(kwargs)}", highlight=False,
                          soft_wrap=True)
        return code
    code = code or next((p.exitcode for p in started if p.exitcode), 0)
    if code < 0:
        err_console.print(f"error: a training process was killed by signal {-code}; continue with: "
                          f"{_resume(kwargs)}", highlight=False, soft_wrap=True)
        return 1
    return code
