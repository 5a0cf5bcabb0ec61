"""Helpers of the bad-input tests (tests/test_bad_input_*.py): run the CLI, expect one error line, exit 2."""

from __future__ import annotations

import hashlib
from pathlib import Path

from typer.testing import CliRunner

from amdcli.cli import app

runner = CliRunner()


def invoke(*args):
    return runner.invoke(app, [str(a) for a in args])


def one_error_line(res, *needles: str) -> str:
    """Exit code 2, exactly one line on stderr starting with `error:` holding every needle, no traceback."""
    assert res.exit_code == 2, (res.exit_code, res.output, res.exception)
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:"), res.stderr
    assert "Traceback" not in res.output
    for n in needles:
        assert n in lines[0], (n, lines[0])
    return lines[0]


def tree_digest(root: Path) -> dict[str, str]:
    """{relative path: sha1} of every file under root, to show an input is left intact."""
    root = Path(root)
    return {p.relative_to(root).as_posix(): hashlib.sha1(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}
