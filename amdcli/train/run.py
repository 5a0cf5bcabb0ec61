"""`amd train` as one library call: resolve the config (a resumed run starts from its own), fit, summarise."""

from __future__ import annotations

from pathlib import Path

import torch

from amdcli.console import console, summary_table
from amdcli.train.checkpoint import LAST, read_checkpoint
from amdcli.train.config import TrainConfig, resolve_train_config
from amdcli.train.distributed import DistInfo, init_from_env, shutdown
from amdcli.train.loop import FitResult, fit


def train_config_for(out: Path, config_path: Path | None, overrides: list[str], resume: bool) -> TrainConfig:
    """The run's config: on --resume the checkpoint's resolved config, then --config and --set on top."""
    base = None
    if resume and (Path(out) / LAST).is_file():
        base = read_checkpoint(Path(out) / LAST)["config"]
    return resolve_train_config(config_path, overrides, base=base)


def run_training(data_dir: Path, out: Path, config_path: Path | None = None, overrides: list[str] | None = None,
                 *, resume: bool = False, overwrite: bool = False, init_labels: Path | None = None,
                 device: str = "cpu", quiet: bool = False) -> FitResult:
    cfg = train_config_for(out, config_path, list(overrides or []), resume)
    dev = torch.device(device)
    info: DistInfo = init_from_env(dev)
    try:
        result = fit(data_dir, out, cfg, resume=resume, overwrite=overwrite, init_labels=init_labels,
                     device=dev, quiet=quiet)
    finally:
        shutdown(info)
    if info.is_main and not quiet:
        last = result.metrics[-1] if result.metrics else {}
        rows = [("ablation", cfg.ablation), ("epochs", result.epochs), ("steps", result.steps),
                ("final loss", last.get("total", float("nan"))),
                ("val minADE (last)", last.get("val_min_ade", float("nan"))),
                ("val minFDE (last)", last.get("val_min_fde", float("nan"))),
                ("best score", result.best_score), ("samples/s (last epoch)", last.get("samples_per_s", 0.0)),
                ("processes", info.world_size), ("weights", result.weights_hash), ("run folder", str(result.run_dir))]
        console.print(summary_table(f"amd train -> {out}", ["", "value"], rows))
    return result
