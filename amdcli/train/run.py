"""`amd train` as one library call: resolve the config (a resumed run starts from its own), fit, summarise."""

from __future__ import annotations

from pathlib import Path

import pyarrow.parquet as pq
import typer

from amdcli.console import err_console, print_summary
from amdcli.data.manifest import AGENTS, find_root
from amdcli.data.schema import table_metadata
from amdcli.device import resolve_device
from amdcli.artifact.checkpoint import LAST, read_checkpoint
from amdcli.train.config import TrainConfig, resolve_train_config
from amdcli.train.dataset_defaults import train_defaults
from amdcli.train.distributed import DistInfo, init_from_env, launched_by_torchrun, shutdown
from amdcli.train.launch import auto_processes, count_samples, run_workers
from amdcli.train.loop import FitResult, fit
from amdcli.train.parts import RunParts, select_parts
from amdcli.train.run_folder import discard_unstarted, resume_command, run_files_state
from amdcli.train.run_lock import run_lock
from amdcli.workspace.data_sets import default_data, manifest_dataset
from amdcli.workspace.runs import RUN_MARKER, new_run_dir, resume_run_dir, run_base, write_run_marker


def train_config_for(out: Path, config_path: Path | None, overrides: list[str], resume: bool,
                     dataset: str = "") -> TrainConfig:
    """The run's config: on --resume the checkpoint's resolved config, else the data set's defaults
    (train/dataset_defaults.py); then --config and --set on top."""
    base = train_defaults(dataset)
    if resume and (Path(out) / LAST).is_file():
        base = read_checkpoint(Path(out) / LAST)["config"]
    return resolve_train_config(config_path, overrides, base=base)


def _saved_world_size(out: Path) -> int | None:
    """The number of processes the run in `out` trained with (its last.pt), None without one."""
    last = Path(out) / LAST
    return int(read_checkpoint(last).get("rank_rng", {}).get("world_size", 1)) if last.is_file() else None


def default_out(parts: RunParts, dataset: str, ablation: str, resume: bool, overwrite: bool) -> Path:
    """runs/<dataset>[-<split>]-<ablation>: the newest such run on --resume, that folder on --overwrite,
    else a new numbered one where it already holds a run (workspace/runs.py)."""
    base = run_base(dataset, parts.train_name, ablation)
    if resume:
        return resume_run_dir(base)
    return Path("runs") / base if overwrite else new_run_dir(base)


def _mark_finished(out: Path, data_dir: Path, dataset: str, parts: RunParts, cfg: TrainConfig,
                   result: FitResult) -> None:
    meta = table_metadata(pq.read_schema(parts.train_dir / AGENTS))
    write_run_marker(out, dataset=dataset, data=str(find_root(data_dir)), train_part=parts.train_name,
                     val_part=parts.val_name, ablation=cfg.ablation, history_steps=meta.get("history_steps"),
                     future_steps=meta.get("future_steps"), dt_s=meta.get("dt_s"), epochs=result.epochs,
                     steps=result.steps)


def run_training(data_dir: Path | None, out: Path | None, config_path: Path | None = None,
                 overrides: list[str] | None = None, *, resume: bool = False, overwrite: bool = False,
                 init_labels: Path | None = None, device: str = "cpu", quiet: bool = False) -> FitResult | None:
    """Train on DATA (default: the one data set in data/) into OUT (default: runs/<dataset>-<ablation>).

    On a CPU with several cores and no torchrun, the training runs in worker processes (train/launch.py)
    and this returns None (the run folder holds the result); otherwise it returns the FitResult."""
    data_dir = Path(data_dir) if data_dir is not None else default_data()
    dataset = manifest_dataset(find_root(data_dir))
    overrides = list(overrides or [])
    if out is None:
        first = train_config_for(Path("."), config_path, overrides, False, dataset)
        parts = select_parts(data_dir, first.data.train_part, first.data.val_part)
        out = default_out(parts, dataset, first.ablation, resume, overwrite)
        if not quiet:
            err_console.print(f"{'resuming' if resume else 'training'} {parts.train_name} of {data_dir} "
                              f"-> {out}", highlight=False)
    out = Path(out)
    try:
        with run_lock(out):
            return _train_in(data_dir, out, dataset, config_path, overrides, resume, overwrite, init_labels, device,
                             quiet)
    except KeyboardInterrupt:
        if not launched_by_torchrun() and (out / LAST).is_file():
            err_console.print(f"interrupted; continue with: {resume_command(data_dir, out)}", highlight=False,
                              soft_wrap=True)
        raise



def _train_in(data_dir: Path, out: Path, dataset: str, config_path: Path | None, overrides: list[str], resume: bool,
              overwrite: bool, init_labels: Path | None, device: str, quiet: bool) -> FitResult | None:
    cfg = train_config_for(out, config_path, overrides, resume, dataset)
    parts = select_parts(data_dir, cfg.data.train_part, cfg.data.val_part)
    if not launched_by_torchrun():
        world = auto_processes(cfg.processes, count_samples(parts.train_dir, cfg.data.limit_train), cfg.batch_size,
                               device, _saved_world_size(out) if resume else None)
        if world > 1:
            if not quiet:
                err_console.print(f"training in {world} processes of one thread (one per core; "
                                  f"--set processes=1 for one)", highlight=False)
            code = run_workers(world, dict(data_dir=data_dir, out=out, config_path=config_path, overrides=overrides,
                                           resume=resume, overwrite=overwrite, init_labels=init_labels,
                                           device=device, quiet=quiet), run_training)
            if code == 130:
                raise KeyboardInterrupt              # the command says how to resume
            if code:
                raise typer.Exit(code)
            return None
    if overwrite and not resume:
        (out / RUN_MARKER).unlink(missing_ok=True)      # not finished again until this run is
    dev = resolve_device(device)
    info: DistInfo = init_from_env(dev)
    created, before = not out.exists(), run_files_state(out)
    try:
        result = fit(data_dir, out, cfg, resume=resume, overwrite=overwrite, init_labels=init_labels,
                     device=dev, quiet=quiet)
    except BaseException:
        if info.is_main:
            discard_unstarted(out, before, created)    # no run folder left that cannot be resumed
        raise
    finally:
        shutdown(info)
    if info.is_main:
        _mark_finished(out, data_dir, dataset, parts, cfg, result)
    if info.is_main and not quiet:
        last = result.metrics[-1] if result.metrics else {}
        rows = [("ablation", cfg.ablation), ("epochs", result.epochs), ("steps", result.steps),
                ("final loss", last.get("total", float("nan"))),
                ("val minADE (last)", last.get("val_min_ade", float("nan"))),
                ("val minFDE (last)", last.get("val_min_fde", float("nan"))),
                ("best score", result.best_score), ("samples/s (last epoch)", last.get("samples_per_s", 0.0)),
                ("processes", info.world_size), ("weights", result.weights_hash), ("run folder", str(result.run_dir))]
        print_summary(f"amd train -> {out}", ["", "value"], rows)
    return result
