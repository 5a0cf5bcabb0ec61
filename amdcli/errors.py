"""The one error type a user sees: a bad input file, reported as one line with exit code 2."""

from __future__ import annotations

from pathlib import Path


class AmdInputError(Exception):
    """A problem with a user-supplied file or setting; `str()` is the one-line message."""

    def __init__(self, path: Path | str | None, message: str):
        self.path = None if path is None else Path(path)
        self.message = message
        super().__init__(f"{self.path}: {message}" if self.path is not None else message)
