"""A stand-in for a command that example scripts call (`amd`, python): it logs its arguments and writes its --out."""

from __future__ import annotations

from pathlib import Path


def write_stub(path: Path, calls: Path, label: str = "") -> Path:
    """Write an executable at `path` that appends "[label ]ARGS" to `calls` and creates its --out: a file for a
    .parquet name, else a folder holding report.json (as `amd evaluate` writes)."""
    prefix = f"{label} " if label else ""
    path.write_text(f'#!/usr/bin/env bash\necho "{prefix}$*" >> {calls}\n'
                    'while [[ $# -gt 0 ]]; do\n'
                    '  if [[ "$1" == --out && "$2" == *.parquet ]]; then touch "$2"\n'
                    '  elif [[ "$1" == --out ]]; then mkdir -p "$2"; touch "$2/report.json"; fi; shift\n'
                    'done\n')
    path.chmod(0o755)
    return path
