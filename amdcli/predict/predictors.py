"""Predictors behind `amd predict`: the AMD model from a checkpoint, and the CV / Kalman baselines.

Each returns a `ModeForecast` in the target frame; `amdcli.predict.run` maps it to the global frame
and writes predictions.parquet. The baselines are single-mode (probability 1) with a constant Laplace
scale of BASELINE_SCALE_M metres on both axes at every step (they have no uncertainty model).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import torch

from amdcli.baselines import constant_velocity, kalman_cv
from amdcli.console import progress
from amdcli.data.samples import SampleSet
from amdcli.errors import AmdInputError
from amdcli.predict.mode_aggregation import aggregate_modes
from amdcli.predict.mode_ranking import MISS_COST_M, MISS_RADIUS_M, pooled_mixture, rank_modes
from amdcli.predict.speed_norm import scaled_samples

BASELINE_SCALE_M = 1.0
BASELINES: dict[str, Callable[[np.ndarray, np.ndarray, int], np.ndarray]] = {
    "cv": constant_velocity,
    "kalman": kalman_cv,
}
MODELS = ("amd", *BASELINES)


@dataclass
class ModeForecast:
    """K modes per sample in the target frame; modes in any order (run.py sorts them)."""

    prob: np.ndarray    # [S, K] float64, sums to 1: what ranks the modes (predict/mode_ranking.py)
    loc: np.ndarray     # [S, K, T_f, 2] float64
    scale: np.ndarray   # [S, K, T_f, 2] float64
    model_prob: np.ndarray | None = None  # [S, K] the model's own mode probabilities, where `prob` is not

    @property
    def mode_prob(self) -> np.ndarray:
        """[S, K] the model's own mode probabilities (`prob` where no `model_prob` is set)."""
        return self.prob if self.model_prob is None else self.model_prob


def predict_baseline(name: str, samples: SampleSet) -> ModeForecast:
    """CV or Kalman extrapolation of every target's history (vectorised over samples)."""
    hist = samples.arrays["target_hist"].astype(np.float64)                 # [S, T_h, 2]
    mask = samples.arrays["target_hist_mask"]                               # [S, T_h]
    fut = BASELINES[name](hist, mask, samples.future_steps)[:, None]        # [S, 1, T_f, 2]
    return ModeForecast(np.ones((len(samples), 1)), fut, np.full_like(fut, BASELINE_SCALE_M))


def forecast_batch(model: torch.nn.Module, batch, ranking: str, mirror: bool = False, aggregate: bool = False,
                   nested: tuple[int, ...] | list[int] = (), miss: tuple[float, float] = (MISS_COST_M, MISS_RADIUS_M),
                   speed_factor: torch.Tensor | None = None):
    """One batch through an eval-mode AMD model (or ModelEnsemble), its modes ranked (mode_ranking.rank_modes,
    within the model's `nested` sets, `loss.nested_modes`; the miss ranking at `miss` = (cost_m, radius_m));
    with `mirror` the coverage is of the pooled modes of the scene and of its mirror image, and with
    `aggregate` (mirror only) the K modes are those pooled modes merged by k-means (mode_aggregation.py); an
    ensemble's M x K modes are always merged so; with `speed_factor` [B] the batch's input positions were
    scaled by it (speed_norm.py) and the modes are scaled back before they are ranked: -> (weight [B, K],
    loc [B, K, T_f, 2], scale [B, K, T_f, 2], model_prob [B, K]), float64, target frame."""
    from amdcli.augment.trajectory_augmentation import mirror as mirror_scene, reflect_y

    if aggregate and not mirror:
        raise ValueError("aggregating the modes needs the mirrored prediction")
    unscale = 1.0 if speed_factor is None else 1.0 / speed_factor.double()[:, None, None, None]  # [B, 1, 1, 1]

    def run(scene):    # -> mode probabilities [B, J], loc and scale [B, J, T_f, 2] in metres of the input scene
        out = model(scene)
        return torch.softmax(out.logits.double(), -1), out.loc.double() * unscale, out.scale.double() * unscale

    k = model.cfg.num_modes
    # J = K modes for one model, M x K for an ensemble of M
    prob, loc, scale = run(batch)                                                    # [B, J], [B, J, T_f, 2] x2
    mixture, mix_scale = None, scale
    if mirror:
        m_prob, m_loc, m_scale = run(mirror_scene(batch, torch.ones(len(batch), dtype=torch.bool, device=loc.device)))
        mixture = pooled_mixture(prob, loc, m_prob, reflect_y(m_loc))               # [B, 2J], [B, 2J, T_f, 2]
        mix_scale = torch.cat([scale, m_scale], 1)                                   # [B, 2J, T_f, 2] (y-symmetric)
    if aggregate or loc.shape[1] > k:
        mixture = mixture if mixture is not None else (prob, loc)
        prob, loc, scale = aggregate_modes(*mixture, mix_scale, loc[:, :k], scale[:, :k])  # [B, K], [B, K, T_f, 2] x2
    cover = mixture if ranking == "coverage" else None
    return rank_modes(ranking, prob, loc, scale, cover, nested, miss)


class AMDPredictor:
    """An AMD checkpoint in eval mode on `device`; `predict` runs batched inference over a SampleSet."""

    def __init__(self, checkpoint: Path | list[Path], device: torch.device | str = "cpu"):
        """`checkpoint`: a run's checkpoint, a shipped model, or a list of several (an ensemble)."""
        from amdcli.artifact.load import load_model

        self.device = torch.device(device)
        many = isinstance(checkpoint, (list, tuple))
        self.model, self.meta = load_model([Path(c) for c in checkpoint] if many else Path(checkpoint), self.device)
        self.checkpoint = Path(self.meta["checkpoint"])

    @property
    def name(self) -> str:
        ablation = self.meta.get("ablation")
        return "amd" if ablation in (None, "", "full") else f"amd-{ablation}"

    def check_compatible(self, samples: SampleSet) -> None:
        """Refuse data whose history / future length or time step differ from the checkpoint's."""
        want = (self.meta.get("history_steps"), self.meta.get("future_steps"))
        have = (samples.history_steps, samples.future_steps)
        if tuple(want) != have:
            raise AmdInputError(samples.source, f"has history/future steps {have}, but checkpoint "
                                                f"{self.checkpoint} was trained on {tuple(want)}")
        dt = self.meta.get("dt_s")
        if dt is not None and abs(float(dt) - samples.dt_s) > 1e-9:
            raise AmdInputError(samples.source, f"has dt_s {samples.dt_s}, but checkpoint {self.checkpoint} "
                                                f"was trained at dt_s {dt}")

    @property
    def configs(self) -> list[dict]:
        """The config of each member (one for a single model)."""
        return list(self.meta.get("member_configs") or []) or [self.meta.get("config") or {}]

    @property
    def nested_modes(self) -> list[int]:
        """The nested best-of-k sets the model was trained with (`loss.nested_modes`), kept first by the ranking;
        none for an ensemble, whose merged modes are no member's own."""
        configs = self.configs
        return list(configs[0].get("loss", {}).get("nested_modes", [])) if len(configs) == 1 else []

    @property
    def recipe(self):
        """The model's prediction recipe (artifact/recipe.py): what `amd predict`'s auto options take."""
        return self.meta["recipe"]

    @torch.inference_mode()
    def predict(self, samples: SampleSet, recipe=None, batch_size: int = 256, show_progress: bool = True,
                speed_factor: np.ndarray | None = None) -> ModeForecast:
        """Batched inference by `recipe` (a resolved PredictionRecipe; default the model's own): its modes
        ordered by its ranking, with its mirror the model also predicts each mirrored scene, whose modes join
        the mixture the coverage ranking covers, and with its aggregation the K modes are that mixture merged by
        k-means (mode_aggregation.py). With `speed_factor` [S] each sample's inputs are scaled by it about the
        target and its modes scaled back (speed_norm.py)."""
        recipe = self.recipe if recipe is None else recipe
        self.check_compatible(samples)
        if speed_factor is not None:
            samples = scaled_samples(samples, speed_factor)
            factor = torch.as_tensor(speed_factor, dtype=torch.float64)           # [S]
        s = len(samples)
        probs, locs, scales, model_probs = [], [], [], []
        nested = self.nested_modes
        with progress(transient=True) as bar:
            task = bar.add_task("predict", total=s, info="", visible=show_progress)
            for start in range(0, s, batch_size):
                batch = samples.batch(np.arange(start, min(start + batch_size, s)), self.device)
                f = None if speed_factor is None else factor[start:start + len(batch)].to(self.device)
                ranked = forecast_batch(self.model, batch, recipe.ranking, recipe.mirror, recipe.aggregate, nested,
                                        recipe.miss, f)
                for acc, value in zip((probs, locs, scales, model_probs), ranked):
                    acc.append(value.cpu())
                bar.advance(task, len(batch))
        prob, loc, scale, model_prob = (torch.cat(acc).numpy() for acc in (probs, locs, scales, model_probs))
        return ModeForecast(prob, loc, scale, None if recipe.ranking == "probability" else model_prob)
