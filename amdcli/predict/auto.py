"""What `amd predict` does when paths are not typed: which input kind, which checkpoint, which output file.

INPUT is a raw track file (CSV, or Parquet that is not an amdcli table: scene_run.py) or a preprocessed part
(a part folder or an agents.parquet). With --model amd and no --checkpoint, the newest finished run in runs/
that fits the input (its data set, ETH/UCY split, window) is used, else the shipped model for the data set
(workspace/models.py); predict prints which. With no --out, a part's predictions go to
preds/<part>-<model>.parquet, a scene's beside it as <scene>.predictions.parquet.
"""

from __future__ import annotations

from pathlib import Path

import pyarrow.parquet as pq

from amdcli.console import err_console
from amdcli.data.manifest import AGENTS, find_root, part_dirs
from amdcli.data.schema import table_metadata
from amdcli.errors import AmdInputError
from amdcli.preprocess.raw_tracks import is_raw_tracks
from amdcli.predict.run import PredictConfig, check_out, make_predictor, run_predict
from amdcli.workspace.data_sets import manifest_dataset
from amdcli.workspace.models import choose_checkpoint
from amdcli.workspace.predictions import PREDS_DIR


def resolve_checkpoint(cfg: PredictConfig, checkpoint: Path | list[Path] | None, dataset: str | None,
                       scene: str | None, window: tuple[int, int, float] | None,
                       quiet: bool) -> Path | list[Path] | None:
    """The typed --checkpoint (a shipped model's name -> its file; a list: an ensemble), else (for --model amd)
    the newest fitting run or the shipped model, said on stderr."""
    if checkpoint is not None:
        from amdcli.artifact.index import resolve_checkpoint as shipped_or_path

        if cfg.model != "amd":
            return checkpoint
        if isinstance(checkpoint, (list, tuple)):
            return [shipped_or_path(c) for c in checkpoint]
        return shipped_or_path(checkpoint)
    if cfg.model != "amd":
        return checkpoint
    choice = choose_checkpoint(dataset, scene, window)
    if not quiet:
        err_console.print(f"using {choice.label} ({choice.checkpoint})", highlight=False, soft_wrap=True)
    return choice.checkpoint


def part_context(input_path: Path) -> tuple[str | None, str | None, tuple[int, int, float] | None, str]:
    """(dataset, ETH/UCY split, (T_h, T_f, dt_s), part name) of a preprocessed part or agents.parquet."""
    path = Path(input_path)
    agents = path / AGENTS if path.is_dir() else path
    if not agents.is_file():
        raise AmdInputError(path, f"not a part folder, agents.parquet or track file (no {AGENTS} here); "
                                  "give a part, e.g. data/nuscenes/val")
    try:
        meta = table_metadata(pq.read_schema(agents))
    except Exception:  # a foreign file: SampleSet.from_part reports it
        meta = {}
    window = None
    if {"history_steps", "future_steps", "dt_s"} <= set(meta):
        window = (int(meta["history_steps"]), int(meta["future_steps"]), float(meta["dt_s"]))
    try:
        dataset = manifest_dataset(find_root(agents.parent)) or None
        name = next(iter(part_dirs(agents.parent)))
    except AmdInputError:
        return None, None, window, agents.parent.name
    split = name.rpartition("/")[0] if dataset == "eth-ucy" else ""
    return dataset, split or None, window, name


def model_tag(checkpoint: Path | list[Path]) -> str:
    """A run's folder name, or a shipped model's name (its .amdw file's stem); an ensemble's joined by '+'."""
    from amdcli.artifact.shipped_file import SHIPPED_SUFFIX

    if isinstance(checkpoint, (list, tuple)):
        return "+".join(model_tag(c) for c in checkpoint)
    path = Path(checkpoint)
    return path.stem if path.suffix == SHIPPED_SUFFIX else path.resolve().parent.name


def default_out(input_path: Path, part: str, model_tag: str) -> Path:
    """preds/<part>-<model>.parquet for a part; <file>.predictions.parquet beside a lone agents file."""
    path = Path(input_path)
    if path.is_file() and path.name != AGENTS:
        return path.with_name(f"{path.stem}.predictions.parquet")
    return PREDS_DIR / f"{part.replace('/', '-')}-{model_tag}.parquet"


def predict_input(input_path: Path, out: Path | None, cfg: PredictConfig, checkpoint: Path | list[Path] | None = None,
                  fps: float | None = None, plot: bool = False, quiet: bool = False, overwrite: bool = False) -> dict:
    """`amd predict`: a raw scene or a preprocessed part, with the defaults above."""
    input_path = Path(input_path)
    if cfg.batch_size < 1:
        raise AmdInputError(None, f"batch_size must be >= 1, got {cfg.batch_size}")
    if is_raw_tracks(input_path):
        from amdcli.predict.scene_run import check_plot_out, run_predict_scene, scene_out_path

        out = Path(out) if out is not None else scene_out_path(input_path)
        check_out(out, overwrite)                    # the default path too: nothing is replaced unasked
        if plot:
            check_plot_out(out, overwrite)

        def choose(dataset: str, scene: str | None):
            return make_predictor(cfg, resolve_checkpoint(cfg, checkpoint, dataset, scene, None, quiet))

        return run_predict_scene(input_path, out, cfg, choose, fps=fps, plot=plot, quiet=quiet)
    if plot:
        raise AmdInputError(input_path, "--plot is for a raw track file (a part has `amd evaluate`'s figures)")
    dataset, split, window, part = part_context(input_path)
    ckpt = resolve_checkpoint(cfg, checkpoint, dataset, split, window, quiet)
    if out is None:
        tag = model_tag(ckpt) if ckpt is not None else cfg.model
        out = default_out(input_path, part, tag)
    return run_predict(input_path, out, cfg, ckpt, quiet=quiet, overwrite=overwrite)
