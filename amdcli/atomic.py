"""Atomic writes: every output is written under a temporary name and renamed into place,
so an interrupted or failed stage never leaves a partial file behind."""

from __future__ import annotations

import contextlib
import glob
import hashlib
import json
import os
import shutil
import signal
import threading
from pathlib import Path
from typing import Any, Iterable, Iterator

import pyarrow as pa
import pyarrow.parquet as pq

from amdcli.errors import AmdInputError
from amdcli.outputs import check_output_dir


NAME_MAX = 255     # bytes in one file name on the usual file systems


def _tmp_stem(path: Path) -> str:
    """The name the temporary siblings of `path` start from: its own, or a shortened one where that is too long."""
    name = path.name
    if len(f".{name}.tmp-{os.getpid()}".encode()) <= NAME_MAX:
        return name
    return f"{name.encode()[:160].decode(errors='ignore')}-{hashlib.sha1(name.encode()).hexdigest()[:12]}"


def _tmp_name(path: Path) -> Path:
    return path.with_name(f".{_tmp_stem(path)}.tmp-{os.getpid()}")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError, ValueError):
        return True
    return True


def sweep_stale(path: Path) -> None:
    """Remove the temporary siblings of `path` (`.NAME.tmp-PID`, `.NAME.old-PID`) left by dead processes."""
    path = Path(path)
    if not path.parent.is_dir():
        return
    for kind in ("tmp", "old"):
        for stale in path.parent.glob(f".{glob.escape(_tmp_stem(path))}.{kind}-*"):
            pid = stale.name.rsplit("-", 1)[-1]
            if pid.isdigit() and int(pid) != os.getpid() and not _alive(int(pid)):
                if stale.is_dir() and not stale.is_symlink():
                    shutil.rmtree(stale, ignore_errors=True)
                else:
                    stale.unlink(missing_ok=True)


@contextlib.contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """Within the block, SIGTERM raises KeyboardInterrupt (as Ctrl-C does), so the same clean-up runs."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def _raise(signum, frame):
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, _raise)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


@contextlib.contextmanager
def atomic_path(path: Path) -> Iterator[Path]:
    """Yield a temporary sibling of `path`; rename it onto `path` only if the block succeeds."""
    path = Path(path)
    if len(path.name.encode()) > NAME_MAX:
        raise AmdInputError(path, f"file name too long ({len(path.name.encode())} bytes; the limit is {NAME_MAX}): "
                                  "choose a shorter name")
    path.parent.mkdir(parents=True, exist_ok=True)
    sweep_stale(path)
    tmp = _tmp_name(path)
    try:
        yield tmp
        os.replace(tmp, path)
    except OSError as exc:      # a full disk, a quota, ...: name the file meant, not the temporary one
        reason = exc.strerror or str(exc).splitlines()[0]
        raise AmdInputError(path, f"cannot be written ({reason})") from None
    finally:
        if tmp.exists():
            tmp.unlink()


def write_parquet(table: pa.Table, path: Path) -> None:
    with atomic_path(path) as tmp:
        pq.write_table(table, tmp)


def write_json(obj: Any, path: Path) -> None:
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(obj, indent=2, sort_keys=False) + "\n")


def write_text(text: str, path: Path) -> None:
    with atomic_path(path) as tmp:
        tmp.write_text(text)


@contextlib.contextmanager
def atomic_output_dir(out: Path, overwrite: bool = False, *, stage: str,
                      inputs: Iterable[Path | str | None] = ()) -> Iterator[Path]:
    """Build a whole output folder under a temporary name; it replaces `out` only on success.

    `out` may not be one of `inputs` (or above one); an existing `out` is refused unless `overwrite` is set
    and it is an earlier output of `stage` (amdcli.outputs), so a run never mixes or deletes other files.
    SIGTERM is handled as Ctrl-C, and temporary folders of dead processes are swept first.
    """
    out = Path(out)
    inputs = list(inputs)
    check_output_dir(out, overwrite, stage, inputs)
    out.parent.mkdir(parents=True, exist_ok=True)
    sweep_stale(out)
    tmp = out.with_name(f".{out.name}.tmp-{os.getpid()}")
    if tmp.exists():
        shutil.rmtree(tmp)
    with sigterm_as_interrupt():
        tmp.mkdir()
        try:
            yield tmp
            check_output_dir(out, overwrite, stage, inputs)   # still ours after the work
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
        if out.exists():
            old = out.with_name(f".{out.name}.old-{os.getpid()}")
            os.replace(out, old)
            os.replace(tmp, out)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, out)
