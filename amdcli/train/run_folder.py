"""The run folder: config.toml, recipe.toml (how the model predicts), metrics.csv, last.pt, best.pt, pseudo_labels.parquet, loss_curve.png.

A new run refuses a folder that already holds one (unless overwrite); `--resume` reads its last.pt and
refuses a checkpoint whose architecture, ablation or training data do not match. Only rank 0 writes.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from amdcli.config import save_config, to_dict
from amdcli.data.manifest import AGENTS, MANIFEST
from amdcli.data.samples import SampleSet
from amdcli.errors import AmdInputError
from amdcli.outputs import refuse_inputs
from amdcli.artifact.checkpoint import (BEST, LAST, architecture_mismatch, load_state_checked, read_checkpoint,
                                     restore_rng, save_checkpoint)
from amdcli.data.samples import sample_limits
from amdcli.artifact.recipe import RECIPE, PredictionRecipe, training_recipe, write_recipe
from amdcli.train.config import DataConfig, TrainConfig
from amdcli.train.distributed import DistInfo, barrier
from amdcli.train.metrics_log import METRICS, write_metrics
from amdcli.train.parts import RunParts, holdout_scenes
from amdcli.train.plots import LOSS_CURVE, plot_loss_curve
from amdcli.train.pseudo_labels import PSEUDO_LABELS, write_label_history
from amdcli.train.state import RunState

CONFIG = "config.toml"
RUN_FILES = (CONFIG, RECIPE, METRICS, LAST, BEST, PSEUDO_LABELS, LOSS_CURVE)


def _limited(samples: SampleSet, limit: int) -> SampleSet:
    if limit <= 0 or limit >= len(samples):
        return samples
    return samples.subset(np.unique(np.linspace(0, len(samples) - 1, limit).round().astype(np.int64)))


def load_sets(parts: RunParts, data: DataConfig) -> tuple[SampleSet, SampleSet | None]:
    """The train and validation SampleSets (an unknown schema is refused by SampleSet.from_part)."""
    kw = sample_limits(data.max_neighbors, data.max_lanes)
    train = SampleSet.from_part(parts.train_dir, **kw)
    val = None
    if parts.holdout:                                   # the hold-out scenes validate and do not train
        held = holdout_scenes(train.scene_id, parts.held_out)
        if held.all() or not held.any():
            named = ",".join(parts.held_out)
            if not parts.held_out:
                raise AmdInputError(parts.train_dir, f"a scene hold-out needs several scenes; the part has "
                                                     f"{len(np.unique(train.scene_id))} (name a --val-part)")
            if held.all():
                raise AmdInputError(parts.train_dir, f"holding out the scenes {named} leaves nothing to train on")
            raise AmdInputError(parts.train_dir, f"no scene id starts with {named} (scenes: "
                                                 f"{', '.join(np.unique(train.scene_id.astype(str))[:12])})")
        train, val = train.subset(np.flatnonzero(~held)), train.subset(np.flatnonzero(held))
    elif parts.val_dir:
        val = SampleSet.from_part(parts.val_dir, **kw)
    train = _limited(train, data.limit_train)
    val = _limited(val, data.limit_val) if val is not None else None
    if val is not None and (val.history_steps, val.future_steps) != (train.history_steps, train.future_steps):
        raise AmdInputError(parts.val_dir, f"has history/future steps {(val.history_steps, val.future_steps)}, "
                                           f"the train part {(train.history_steps, train.future_steps)}")
    return train, val


def run_recipe(cfg: TrainConfig, train: SampleSet) -> PredictionRecipe:
    """The prediction recipe a run records (artifact/recipe.py): its window, caps and the training windows'
    speed (for `amd predict --speed-norm`; none where too few targets move)."""
    from amdcli.predict.speed_norm import speed_reference

    try:
        speed = speed_reference(train).to_dict()
    except ValueError:
        speed = None
    return training_recipe(to_dict(cfg), train.history_steps, train.future_steps, train.dt_s, speed)


class RunFolder:
    def __init__(self, path: Path, main: bool):
        self.path, self.main = Path(path), main

    def save(self, name: str, checkpoint: dict) -> None:
        if self.main:
            save_checkpoint(checkpoint, self.path / name)

    def restore(self, saved: dict, model: torch.nn.Module, moco: torch.nn.Module, optimizer, scheduler,
                generator: torch.Generator, info: DistInfo) -> RunState:
        """Put the networks, optimiser, scheduler and RNGs back where last.pt left them."""
        path = self.path / LAST
        load_state_checked(model, saved["model"], path, "checkpoint weights")
        load_state_checked(moco, saved["moco"], path, "checkpoint MoCo state")
        try:
            optimizer.load_state_dict(saved["optimizer"])
            scheduler.load_state_dict(saved["scheduler"])
        except (ValueError, KeyError, RuntimeError) as exc:
            raise AmdInputError(path, f"optimiser state does not match this config ({exc})") from None
        restore_rng(saved["rng"], generator)
        ranks = saved.get("rank_rng", {})
        if ranks.get("world_size") == info.world_size:
            # clone: a row of the gathered [W, N] states is a view at an offset into their storage, which
            # set_rng_state does not honour (rank 1 crashed with a segmentation fault on --resume)
            torch.set_rng_state(ranks["torch"][info.rank].clone())
            generator.set_state(ranks["generator"][info.rank].clone())
        return RunState.from_dict(saved)

    def write_recipe(self, recipe: PredictionRecipe) -> None:
        if self.main:
            write_recipe(recipe, self.path / RECIPE)

    def write_epoch_outputs(self, state: RunState, train: SampleSet, cfg: TrainConfig) -> None:
        """metrics.csv, loss_curve.png and pseudo_labels.parquet, each rewritten whole from the state."""
        if not self.main:
            return
        write_metrics(state.metrics, self.path / METRICS)
        if state.metrics:
            plot_loss_curve(state.metrics, self.path / LOSS_CURVE, f"amd train ({cfg.ablation})")
        if state.label_history:
            write_label_history(state.label_epochs, state.label_matrix(), train.sample_id, self.path / PSEUDO_LABELS)


def check_run(out: Path, cfg: TrainConfig, train: SampleSet, parts: RunParts, *, resume: bool,
              overwrite: bool) -> dict | None:
    """Read-only checks of the run folder (every rank); returns the checkpoint to resume from."""
    out = Path(out)
    refuse_inputs(out, [parts.train_dir, parts.val_dir])
    if (out / MANIFEST).is_file() or (out / AGENTS).is_file():
        raise AmdInputError(out, "is a preprocessed data folder, not a run folder; choose another --out")
    if not resume:
        if out.exists() and any((out / f).exists() for f in RUN_FILES) and not overwrite:
            raise AmdInputError(out, "already holds a run; pass --resume to continue it or --overwrite to start over")
        return None
    if not (out / LAST).is_file():
        raise AmdInputError(out, f"nothing to resume: no {LAST} here (start the run without --resume)")
    saved = read_checkpoint(out / LAST)
    diff = architecture_mismatch(saved, to_dict(cfg.model), train.history_steps, train.future_steps)
    if diff:
        raise AmdInputError(out / LAST, f"checkpoint architecture does not match the config: {diff}")
    if saved.get("ablation") != cfg.ablation:
        raise AmdInputError(out / LAST, f"checkpoint is of ablation {saved.get('ablation')!r}, "
                                        f"the config says {cfg.ablation!r}")
    if len(saved["pseudo_labels"]) != len(train) or saved.get("train_part") != parts.train_name:
        raise AmdInputError(out / LAST, f"checkpoint was trained on {len(saved['pseudo_labels'])} samples of "
                                        f"part {saved.get('train_part')!r}, the data gives {len(train)} of "
                                        f"{parts.train_name!r}")
    return saved


def prepare_run(out: Path, cfg: TrainConfig, *, resume: bool, info: DistInfo) -> RunFolder:
    """Rank 0 clears a run being started over and writes the resolved config.toml; all ranks wait."""
    out = Path(out)
    barrier(info)
    if info.is_main:
        if not resume:
            for name in RUN_FILES:
                (out / name).unlink(missing_ok=True)
        out.mkdir(parents=True, exist_ok=True)
        save_config(cfg, out / CONFIG)
    barrier(info)
    return RunFolder(out, info.is_main)


def run_files_state(out: Path) -> dict[str, tuple[int, int]]:
    """(inode, mtime) of each run file in `out`, to tell later which of them this process wrote."""
    state = {}
    for name in RUN_FILES:
        try:
            st = (Path(out) / name).stat()
        except OSError:
            continue
        state[name] = (st.st_ino, st.st_mtime_ns)
    return state


def discard_unstarted(out: Path, before: dict[str, tuple[int, int]], created: bool) -> None:
    """After a failure before the first last.pt: remove the run files this process wrote (so the folder
    is not "already holding a run" with "nothing to resume"), and `out` itself if it made it and it is empty."""
    out = Path(out)
    if (out / LAST).is_file():
        return                                     # training started: --resume continues it
    for name, st in run_files_state(out).items():
        if before.get(name) != st:
            (out / name).unlink(missing_ok=True)
    if created and out.is_dir() and not any(out.iterdir()):
        out.rmdir()


def resume_command(data_dir: Path, out: Path) -> str:
    """The command that continues the run in `out` (its config and schedule come from its last.pt)."""
    import shlex

    return f"amd train {shlex.quote(str(data_dir))} --out {shlex.quote(str(out))} --resume"
