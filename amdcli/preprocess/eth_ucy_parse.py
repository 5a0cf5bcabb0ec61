"""Read one ETH/UCY annotation file: whitespace-separated `frame ped x y` rows, validated, as numpy arrays.

Tabs or spaces (any run of them) separate the four columns; blank lines are skipped. Every problem is
reported as an `AmdInputError` naming the file and the 1-based line: a row without exactly four columns,
a non-numeric or NaN/inf value, a frame or pedestrian id that is not an integer, a repeated
(frame, ped) pair. The checks run on the whole file at once (byte-level numpy); only the error path
walks the offending tokens to name the line.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from amdcli.errors import AmdInputError

COLUMNS = 4  # frame ped x y
_SPACE = np.frombuffer(b" \t\r\n\x0b\x0c", np.uint8)


@dataclass
class RawTrack:
    """The validated rows of one file, in file order."""

    frame: np.ndarray   # [R] int64 frame id as annotated (ETH/UCY: step 10 at 2.5 Hz)
    ped: np.ndarray     # [R] int64 pedestrian id
    xy: np.ndarray      # [R, 2] float64 world position, metres
    line: np.ndarray    # [R] int64 1-based line of each row in the file (for messages)


def read_raw_track(path: Path, data: bytes | None = None) -> RawTrack:
    """Parse and validate `path` (or its already-read bytes `data`)."""
    path = Path(path)
    if data is None:
        data = path.read_bytes()
    buf = np.frombuffer(data, np.uint8)
    newline = buf == ord("\n")
    line_of_byte = np.cumsum(newline) - newline                       # [bytes] 0-based line of each byte
    n_lines = int(line_of_byte[-1]) + 1 if len(buf) else 0
    space = np.isin(buf, _SPACE)
    token_start = ~space & np.r_[True, space[:-1]]                     # first byte of each token
    per_line = np.bincount(line_of_byte[token_start], minlength=n_lines)  # [lines] tokens per line
    bad = np.flatnonzero((per_line != 0) & (per_line != COLUMNS))
    if len(bad):
        raise AmdInputError(path, f"line {bad[0] + 1}: expected {COLUMNS} columns (frame ped x y), "
                                  f"got {per_line[bad[0]]}")
    row_line = np.flatnonzero(per_line == COLUMNS) + 1                 # [R] 1-based line of each row
    if len(row_line) == 0:
        raise AmdInputError(path, "has no rows (expected lines of `frame ped x y`)")
    tokens = data.split()                                              # ASCII whitespace, like `space`
    try:
        values = np.array(tokens, dtype=np.float64).reshape(-1, COLUMNS)
    except ValueError:
        index = _first_non_numeric(tokens)
        raise AmdInputError(path, f"line {row_line[index // COLUMNS]}: non-numeric value "
                                  f"{tokens[index].decode('utf-8', 'replace')!r}") from None
    finite = np.isfinite(values).all(axis=1)
    if not finite.all():
        raise AmdInputError(path, f"line {row_line[np.argmin(finite)]}: NaN or infinite value")
    ids = values[:, :2]
    integral = (ids == np.round(ids)).all(axis=1) & (np.abs(ids) < 2**53).all(axis=1)
    if not integral.all():
        i = int(np.argmin(integral))
        raise AmdInputError(path, f"line {row_line[i]}: frame and pedestrian ids must be integers, "
                                  f"got {values[i, 0]:g} {values[i, 1]:g}")
    frame, ped = ids[:, 0].astype(np.int64), ids[:, 1].astype(np.int64)
    _check_unique(path, frame, ped, row_line)
    return RawTrack(frame=frame, ped=ped, xy=np.ascontiguousarray(values[:, 2:]), line=row_line)


def _first_non_numeric(tokens: list[bytes]) -> int:
    """Error path only: the index of the first token that is not a number."""
    for i, tok in enumerate(tokens):
        try:
            float(tok)
        except ValueError:
            return i
    raise AssertionError("numpy refused a token that float() accepts")  # pragma: no cover


def _check_unique(path: Path, frame: np.ndarray, ped: np.ndarray, row_line: np.ndarray) -> None:
    order = np.lexsort((np.arange(len(frame)), ped, frame))           # by frame, ped, then file order
    f, p = frame[order], ped[order]
    dup = np.flatnonzero((f[1:] == f[:-1]) & (p[1:] == p[:-1]))
    if len(dup):
        # report the duplicate that appears first in the file
        second = order[dup + 1]
        k = int(np.argmin(second))
        first_line, line = row_line[order[dup[k]]], row_line[second[k]]
        raise AmdInputError(path, f"line {line}: duplicate row for frame {frame[second[k]]}, pedestrian "
                                  f"{ped[second[k]]} (first at line {first_line})")
