"""Load a script of examples/ or tools/ as a module, to call its main(argv) in-process."""

from __future__ import annotations

import importlib.util
from pathlib import Path
from types import ModuleType

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
TOOLS = EXAMPLES.parent / "tools"


def load_example(name: str) -> ModuleType:
    """examples/NAME.py (or tools/NAME.py) as a module (not on sys.path: they are scripts, not a package)."""
    path = EXAMPLES / f"{name}.py"
    spec = importlib.util.spec_from_file_location(name, path if path.is_file() else TOOLS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def regenerate_section(tmp_path: Path, section: str, before: str, after: str) -> str:
    """docs/results.md's record `section` built by tools/make_results.py from the records under `tmp_path`, into a
    results file that holds the headings `before` and `after` only; returns the file's text."""
    out = tmp_path / "results.md"
    out.write_text(f"# R\n\n{before}\n\nold\n\n{after}\n\nnext\n")
    load_example("make_results").main(["--ablations", str(tmp_path / "univ"), "--sections", section,
                                       "--out", str(out)])
    return out.read_text()
