"""`amd predict` as a library function: agents.parquet -> predictions.parquet (+ its resolved config)."""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import torch

from amdcli.atomic import write_parquet
from amdcli.config import save_config
from amdcli.console import phase, print_summary
from amdcli.data.frames import to_global
from amdcli.data.samples import SampleSet
from amdcli.data.schema import AGENT_TYPES, table_metadata
from amdcli.device import resolve_device
from amdcli.threads import set_threads
from amdcli.errors import AmdInputError
from amdcli.artifact.recipe import PredictionRecipe
from amdcli.predict.mode_ranking import RANKINGS
from amdcli.predict.predictions_io import predictions_table
from amdcli.predict.predictors import BASELINE_SCALE_M, MODELS, AMDPredictor, ModeForecast, predict_baseline
from amdcli.predict.speed_norm import SpeedReference, faster_only, window_factors


@dataclass
class PredictConfig:
    """What `amd predict` reads from --config / --set (CLI options override these); each `auto` (and -1) takes
    the model's prediction recipe (artifact/recipe.py, resolve_recipe)."""

    model: str = "amd"          # amd | cv | kalman
    ranking: str = "auto"       # which AMD modes come first: coverage | miss | probability (predict/mode_ranking.py)
                                # | auto (the recipe's: coverage for a run, miss for the shipped nuScenes model)
    miss_cost_m: float = -1.0   # the miss ranking: metres of endpoint error a miss costs (-1: the model's recipe,
                                # MISS_COST_M unless it records another)
    miss_radius_m: float = -1.0  # ... and the endpoint distance that counts as one (-1: the recipe's, MISS_RADIUS_M)
    mirror: str = "auto"        # cover the modes of the scene and of its mirror image: on | off | auto (= on for a
                                # model trained with contrastive.augment.random_mirror, under the coverage ranking
                                # or to aggregate, as its recipe says)
    aggregate: str = "auto"     # the K modes predicted = the mirrored prediction's 2K modes merged by k-means
                                # (predict/mode_aggregation.py): on | off | auto (the recipe's)
    speed_norm: str = "auto"    # scale a window whose speed lies outside the training scenes' range to the training
                                # speed (predict/speed_norm.py): on | fast (only windows faster than the range) | off
                                # | auto (the recipe's)
    batch_size: int = 256
    device: str = "cpu"
    threads: int = 0            # torch threads; 0 = the cores free now (amdcli/threads.py), OMP_NUM_THREADS where set


MIRROR_CHOICES = ("auto", "on", "off")
AGGREGATE_CHOICES = MIRROR_CHOICES
SPEED_NORM_CHOICES = ("auto", "on", "fast", "off")
RANKING_CHOICES = ("auto", *RANKINGS)
RECIPE_MISS = -1.0          # miss_cost_m / miss_radius_m: take the recipe's


def recipe_meta(r: PredictionRecipe) -> dict:
    """What the predictions file records of the recipe it was predicted by."""
    out = {"ranking": r.ranking, "mirror": r.mirror, "aggregate": r.aggregate, "speed_norm": r.speed_norm}
    if r.ranking == "miss":
        out["miss_cost_m"], out["miss_radius_m"] = r.miss
    return out


def resolve_recipe(cfg: PredictConfig, predictor: AMDPredictor) -> PredictionRecipe:
    """`cfg` against the model's recipe (artifact/recipe.py), once: each `auto` takes the recipe's value; the
    mirrored view joins where the model trained on mirrored scenes and the ranking uses both views (coverage, or
    miss with the modes merged). Refuses what cannot be combined."""
    recipe = predictor.recipe
    ranking = recipe.ranking if cfg.ranking == "auto" else cfg.ranking
    wants_merge = cfg.aggregate == "on" or (cfg.aggregate == "auto" and recipe.aggregate)
    if cfg.mirror != "auto":
        mirror = cfg.mirror == "on"
    else:
        mirror = recipe.mirror and (ranking == "coverage" or (ranking == "miss" and wants_merge))
    if cfg.aggregate == "on" and not mirror:
        raise AmdInputError(None, 'aggregate = "on" needs the mirrored prediction (mirror on, or auto for a '
                                  'model trained on mirrored scenes, with the coverage or miss ranking)')
    speed = recipe.speed_norm if cfg.speed_norm == "auto" else cfg.speed_norm
    if speed != "off" and not recipe.speed_reference:
        raise AmdInputError(predictor.checkpoint, "records no training speed for speed_norm (a run trained before "
                                                  "recipes recorded one does not); predict with --speed-norm off")
    miss = (recipe.miss_cost_m if cfg.miss_cost_m == RECIPE_MISS else cfg.miss_cost_m,
            recipe.miss_radius_m if cfg.miss_radius_m == RECIPE_MISS else cfg.miss_radius_m)
    return recipe.with_settings(ranking=ranking, mirror=mirror, aggregate=mirror and wants_merge, speed_norm=speed,
                                miss_cost_m=miss[0], miss_radius_m=miss[1])


SPEED_HINT_SHARE = 0.9     # the share of windows outside the training speeds that suggests another time step or unit


def speed_factors(samples: SampleSet, predictor: AMDPredictor, mode: str, quiet: bool) -> np.ndarray | None:
    """[S] the factor speed normalisation `mode` scales each window by (None for off); how many windows were
    scaled, and how many lie outside the training scenes' range but were left, is said on the console."""
    from amdcli.console import console                      # looked up when called (tests swap the console)

    if not predictor.recipe.speed_reference:
        return None
    outside = window_factors(samples, SpeedReference.from_dict(predictor.recipe.speed_reference))
    applied = None if mode == "off" else faster_only(outside) if mode == "fast" else outside
    n_scaled = 0 if applied is None else int((applied != 1.0).sum())
    # a window's own speed is noisy (a handful of agents): only a share like a wrong rate or unit is worth a hint
    slower, faster = int((outside > 1.0).sum()), int((outside < 1.0).sum())
    odd = max(slower, faster) >= SPEED_HINT_SHARE * len(outside)
    if not quiet and (n_scaled or odd):
        then = (f"{n_scaled} scaled to the training speed" if n_scaled
                else "check their time step and units (--speed-norm on scales them)")
        console.print(f"speed: {max(slower, faster) if odd else slower + faster} of {len(outside)} windows move "
                      f"{'slower' if slower > faster else 'faster'} than the training scenes' range; {then}",
                      highlight=False)
    return applied


def config_path_for(out: Path) -> Path:
    """predictions.parquet -> predictions.config.toml beside it."""
    out = Path(out)
    return out.with_name(f"{out.stem}.config.toml")


def make_predictor(cfg: PredictConfig, checkpoint: Path | list[Path] | None) -> AMDPredictor | None:
    """The AMD predictor for --model amd (None for a baseline), refusing inconsistent options first."""
    if cfg.model not in MODELS:
        raise AmdInputError(None, f"unknown model {cfg.model!r} (choose from {', '.join(MODELS)})")
    if cfg.ranking not in RANKING_CHOICES:
        raise AmdInputError(None, f"unknown ranking {cfg.ranking!r} (choose from {', '.join(RANKING_CHOICES)})")
    if (cfg.miss_cost_m < 0 and cfg.miss_cost_m != RECIPE_MISS) or (0 >= cfg.miss_radius_m != RECIPE_MISS):
        raise AmdInputError(None, "config: miss_cost_m must be >= 0 and miss_radius_m > 0 (or -1: the model's)")
    if cfg.mirror not in MIRROR_CHOICES:
        raise AmdInputError(None, f"unknown mirror {cfg.mirror!r} (choose from {', '.join(MIRROR_CHOICES)})")
    if cfg.aggregate not in AGGREGATE_CHOICES:
        raise AmdInputError(None, f"unknown aggregate {cfg.aggregate!r} (choose from {', '.join(AGGREGATE_CHOICES)})")
    if cfg.speed_norm not in SPEED_NORM_CHOICES:
        raise AmdInputError(None, f"unknown speed_norm {cfg.speed_norm!r} (choose from "
                                  f"{', '.join(SPEED_NORM_CHOICES)})")
    if cfg.mirror == "on" and cfg.ranking == "probability":
        raise AmdInputError(None, 'mirror = "on" needs the coverage or miss ranking, not "probability"')
    if cfg.model != "amd":
        if checkpoint is not None:
            first = checkpoint[0] if isinstance(checkpoint, (list, tuple)) else checkpoint
            raise AmdInputError(first, f"--checkpoint only applies to --model amd, not {cfg.model}")
        return None
    if checkpoint is None:
        raise AmdInputError(None, "--model amd needs --checkpoint RUN_DIR/best.pt (or --model cv|kalman)")
    set_threads(cfg.threads)
    predictor = AMDPredictor(checkpoint, resolve_device(cfg.device))
    resolve_recipe(cfg, predictor)                                   # refuse what cannot be combined, before any work
    return predictor


def load_samples(input_path: Path, predictor: AMDPredictor | None) -> SampleSet:
    """The input's samples (a part, or a scene file whose lanes come from the lanes.parquet beside it),
    capped at the neighbours / lanes the checkpoint was trained with (data.max_*). The baselines read
    only the targets' histories, so they skip the lanes (most of the load time on nuScenes)."""
    if predictor is None:
        return SampleSet.from_part(Path(input_path), lanes=False)
    from amdcli.data.samples import sample_limits

    limits = sample_limits(predictor.recipe.max_neighbors, predictor.recipe.max_lanes)
    return SampleSet.from_part(Path(input_path), **limits)


def forecast(samples: SampleSet, cfg: PredictConfig, predictor: AMDPredictor | None,
             show_progress: bool = True) -> tuple[ModeForecast, str, dict]:
    """Run the configured predictor: (forecast in the target frame, model name, metadata extras)."""
    if predictor is not None:
        r = resolve_recipe(cfg, predictor)
        factor = speed_factors(samples, predictor, r.speed_norm, not show_progress)
        fc = predictor.predict(samples, r, cfg.batch_size, show_progress, factor)
        extra = {"checkpoint": str(predictor.checkpoint), "ablation": predictor.meta.get("ablation") or "full",
                 "epoch": predictor.meta.get("epoch"), **recipe_meta(r)}
        if factor is not None:
            extra["speed_scaled_windows"] = int((factor != 1.0).sum())
        if predictor.meta.get("members"):
            extra["members"] = list(predictor.meta["members"])           # an ensemble of runs: every checkpoint
        return fc, predictor.name, extra
    return predict_baseline(cfg.model, samples), cfg.model, {"checkpoint": "", "baseline_scale_m": BASELINE_SCALE_M}


def check_out(out: Path, overwrite: bool) -> None:
    """Refuse an --out that is a folder, exists without --overwrite, or is not an earlier predictions file."""
    out = Path(out)
    if out.is_dir():
        raise AmdInputError(out, "is a folder; give the predictions.parquet file to write")
    if not out.exists():
        return
    if not overwrite:
        raise AmdInputError(out, "already exists; pass --overwrite to replace it")
    try:
        kind = table_metadata(pq.read_schema(out)).get("kind")
    except Exception:  # not Parquet, or metadata that is not JSON
        kind = None
    if kind != "predictions":
        raise AmdInputError(out, "is not a predictions file of `amd predict` (--overwrite only replaces one); "
                                 "choose another --out")


def predictions_for(samples: SampleSet, cfg: PredictConfig, predictor: AMDPredictor | None,
                    show_progress: bool = False) -> tuple[pa.Table, ModeForecast, np.ndarray, str]:
    """The predictions table of `samples` (the documented format, with each target's agent_id and agent_type),
    and the forecast, its global positions [S, K, T_f, 2] and the model's name: what both `amd predict` paths and
    the Python API (amdcli.api) write or return."""
    fc, name, extra = forecast(samples, cfg, predictor, show_progress=show_progress)
    origin = samples.arrays["origin"][:, None, None]                         # [S, 1, 1, 2]
    rotation = samples.arrays["rotation"][:, None, None]                     # [S, 1, 1]
    xy = to_global(fc.loc, origin, rotation)                                 # [S, K, T_f, 2]
    ranked = fc.model_prob is not None                      # a ranking weight orders the modes, not `prob`
    table = predictions_table(samples.sample_id, fc.mode_prob, xy, fc.loc, fc.scale, model=name, dt_s=samples.dt_s,
                              rank_weight=fc.prob if ranked else None, source=str(samples.source),
                              history_steps=samples.history_steps, **extra)
    k = fc.prob.shape[1]
    types = np.asarray(AGENT_TYPES, object)[samples.arrays["target_type"]]
    table = (table.append_column("agent_id", pa.array(np.repeat(samples.target_agent_id.astype(str), k)))
                  .append_column("agent_type", pa.array(np.repeat(types.astype(str), k))))
    return table, fc, xy, name


def write_predictions(table: pa.Table, out: Path, cfg: PredictConfig) -> None:
    """The predictions file and its resolved config beside it (predictions.config.toml)."""
    write_parquet(table, Path(out))
    save_config(cfg, config_path_for(out))


def run_predict(input_path: Path, out: Path, cfg: PredictConfig, checkpoint: Path | list[Path] | None = None,
                quiet: bool = False, overwrite: bool = False) -> dict:
    """Predict every sample of `input_path` (a part folder or any agents.parquet) and write `out`."""
    if cfg.batch_size < 1:
        raise AmdInputError(None, f"batch_size must be >= 1, got {cfg.batch_size}")
    check_out(out, overwrite)
    started = time.perf_counter()
    what = " + ".join(map(str, checkpoint)) if isinstance(checkpoint, (list, tuple)) else checkpoint or cfg.model
    with phase(f"loading {what} and {input_path}", not quiet):
        predictor = make_predictor(cfg, checkpoint)
        samples = load_samples(input_path, predictor)
    table, fc, _, name = predictions_for(samples, cfg, predictor, show_progress=not quiet)
    write_predictions(table, out, cfg)
    summary = {"model": name, "samples": len(samples), "modes": int(fc.prob.shape[1]),
               "future_steps": samples.future_steps, "seconds": time.perf_counter() - started, "out": str(out)}
    if not quiet:
        print_summary(f"amd predict -> {out}", ["model", "samples", "modes", "future steps", "seconds"],
                      [(name, summary["samples"], summary["modes"], summary["future_steps"], summary["seconds"])])
    return summary
