"""Which AMD checkpoint `amd predict` uses when none is typed: the newest fitting run, else a shipped model."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from amdcli.errors import AmdInputError
from amdcli.workspace.runs import RUNS_DIR, RunInfo, newest_run


@dataclass
class ModelChoice:
    checkpoint: Path
    label: str                 # what predict prints: "run runs/nuscenes-full" / "shipped model <name>"
    run: RunInfo | None = None


def choose_checkpoint(dataset: str | None, scene: str | None = None,
                      window: tuple[int, int, float] | None = None, runs: Path = RUNS_DIR) -> ModelChoice:
    """The newest finished run in runs/ that fits, else the shipped model for (dataset, scene), else refuse."""
    run = newest_run(dataset, scene, window, runs)
    if run is not None:
        return ModelChoice(run.checkpoint, f"run {run.path}", run)
    try:
        from amdcli.artifact.index import for_data
    except ImportError:
        for_data = None
    shipped = for_data(dataset, scene) if for_data is not None and dataset else None
    if shipped is not None:
        return ModelChoice(Path(shipped.path), f"shipped model {shipped.name}")
    wanted = ", ".join(f"{k} {v}" for k, v in (("data set", dataset or "unknown"), ("scene", scene)) if v)
    raise AmdInputError(None, f"no model fits this input ({wanted}): no finished run in {runs}/ and no shipped "
                              "model for it; train one with `amd train`, or give --checkpoint RUN/best.pt "
                              "or --model cv")
