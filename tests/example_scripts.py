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
