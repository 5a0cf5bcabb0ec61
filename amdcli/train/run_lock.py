"""One `amd train` per run folder: an exclusive lock on RUN/.lock for as long as a run trains in it.

Two `amd train --resume` of one run would both train into the same files and both report success while the
last writer wins. The lock is an OS file lock (released when the process ends, however it ends), taken by
the process that owns the run: the command itself, or rank 0 under torchrun. The worker processes that
`amd train` starts itself inherit its claim (AMD_RUN_LOCKED) instead of locking again.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
from pathlib import Path

from amdcli.errors import AmdInputError

LOCK = ".lock"
CLAIM = "AMD_RUN_LOCKED"


@contextlib.contextmanager
def run_lock(out: Path):
    """Hold RUN/.lock while the block runs (a folder that holds no run yet is new: nothing to lock)."""
    out = Path(out)
    if not any((out / f).is_file() for f in ("last.pt", "config.toml")) or os.environ.get(CLAIM) == str(out.resolve()) or os.environ.get("RANK", "0") != "0":
        yield
        return
    fd = os.open(out / LOCK, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "?"
            raise AmdInputError(out, f"is being trained by another amd train (pid {holder}); wait for it to end "
                                     "or stop it first") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, str(os.getpid()).encode(), 0)
        previous = os.environ.get(CLAIM)
        os.environ[CLAIM] = str(out.resolve())           # the workers this process starts train under it
        try:
            yield
        finally:
            if previous is None:
                os.environ.pop(CLAIM, None)
            else:
                os.environ[CLAIM] = previous
    finally:
        os.close(fd)
