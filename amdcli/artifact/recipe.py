"""The prediction recipe: how a trained model predicts, frozen with its weights.

`amd train` writes it as `recipe.toml` beside `config.toml` and into every checkpoint (`recipe`); a shipped
model embeds the same object, with the settings chosen for it on its validation data (tools/ship_model.py).
`amd predict` resolves its options against it once (predict/run.py `resolve_recipe`): each option left at
`auto` takes the recipe's value. So the same weights with the same recipe predict alike as a run and as a
shipped file. A file written before recipes existed gets the recipe its recorded settings meant (`recipe_of`).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

from amdcli.atomic import atomic_path

RECIPE = "recipe.toml"
RANKINGS = ("probability", "coverage", "miss")
SPEED_NORMS = ("on", "fast", "off")
MISS_COST_M = 20.0       # what a miss costs in metres of endpoint error (chosen on the nuScenes hold-out)
MISS_RADIUS_M = 2.0      # the nuScenes MR_k threshold


@dataclass(frozen=True)
class PredictionRecipe:
    """What a model predicts with: its ranking and views, and the data contract it was trained on."""

    history_steps: int
    future_steps: int
    dt_s: float
    ranking: str = "coverage"      # which modes come first (predict/mode_ranking.py)
    mirror: bool = False           # the mirrored scene joins, where the ranking uses both views (a model trained on
                                   # mirrored scenes, contrastive.augment.random_mirror)
    aggregate: bool = False        # the K modes are the mirrored prediction's 2K merged by k-means
    speed_norm: str = "off"        # on | fast | off (predict/speed_norm.py)
    miss_cost_m: float = MISS_COST_M
    miss_radius_m: float = MISS_RADIUS_M
    max_neighbors: int = -1        # the caps the model was trained with (data.max_*; -1: none)
    max_lanes: int = -1
    speed_reference: dict | None = None   # the training windows' speed (speed_norm.SpeedReference.to_dict)

    def __post_init__(self):
        if self.ranking not in RANKINGS:
            raise ValueError(f"unknown ranking {self.ranking!r} (choose from {', '.join(RANKINGS)})")
        if self.speed_norm not in SPEED_NORMS:
            raise ValueError(f"unknown speed_norm {self.speed_norm!r} (choose from {', '.join(SPEED_NORMS)})")

    @property
    def miss(self) -> tuple[float, float]:
        return self.miss_cost_m, self.miss_radius_m

    def with_settings(self, **settings) -> "PredictionRecipe":
        return replace(self, **settings)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, value: dict[str, Any]) -> "PredictionRecipe":
        known = {k: v for k, v in value.items() if k in cls.__dataclass_fields__}
        return cls(**known)


def _mirrored(config: dict) -> bool:
    return bool(config.get("contrastive", {}).get("augment", {}).get("random_mirror", False))


def training_recipe(config: dict, history_steps: int, future_steps: int, dt_s: float,
                    speed_reference: dict | None = None) -> PredictionRecipe:
    """The recipe `amd train` records: the coverage ranking, the mirrored view for a model trained on mirrored
    scenes, no merging, no speed normalisation; the window and caps of `config` (a resolved TrainConfig dict)."""
    data = config.get("data", {})
    return PredictionRecipe(int(history_steps), int(future_steps), float(dt_s), mirror=_mirrored(config),
                            max_neighbors=int(data.get("max_neighbors", -1)), max_lanes=int(data.get("max_lanes", -1)),
                            speed_reference=speed_reference)


def recipe_of(state: dict[str, Any], configs: list[dict] | None = None) -> PredictionRecipe:
    """A checkpoint's or shipped file's recipe; for one written before recipes, the one its records meant: its
    `predict` settings ({"aggregate": "on", "ranking": "miss", ...}) on the training recipe, the mirrored view
    only where every member (`configs`) trained mirrored."""
    if state.get("recipe"):
        return PredictionRecipe.from_dict(state["recipe"])
    configs = configs or [state.get("config") or {}]
    base = training_recipe(configs[0], state.get("history_steps") or 0, state.get("future_steps") or 0,
                           state.get("dt_s") or 0.0, state.get("speed_reference"))
    recorded = state.get("predict") or {}
    return base.with_settings(mirror=all(_mirrored(c) for c in configs),
                              ranking=recorded.get("ranking", "coverage"),
                              aggregate=recorded.get("aggregate") == "on",
                              speed_norm=recorded.get("speed_norm", "off"))


def recipe_toml(recipe: PredictionRecipe) -> str:
    """The recipe as TOML (no speed reference table where there is none)."""
    import json

    lines = ["# how this model predicts: `amd predict` options left at auto take these (amdcli/artifact/recipe.py)"]
    ref = None
    for key, value in recipe.to_dict().items():
        if key == "speed_reference":
            ref = value
        elif isinstance(value, bool):
            lines.append(f"{key} = {'true' if value else 'false'}")
        else:
            lines.append(f"{key} = {json.dumps(value)}")
    if ref:
        lines += ["", "[speed_reference]"] + [f"{k} = {json.dumps(v)}" for k, v in ref.items()]
    return "\n".join(lines) + "\n"


def write_recipe(recipe: PredictionRecipe, path: Path) -> None:
    with atomic_path(Path(path)) as tmp:
        Path(tmp).write_text(recipe_toml(recipe))


def read_recipe(path: Path) -> PredictionRecipe:
    import tomllib

    from amdcli.errors import AmdInputError

    try:
        return PredictionRecipe.from_dict(tomllib.loads(Path(path).read_text()))
    except (tomllib.TOMLDecodeError, TypeError, ValueError) as exc:
        raise AmdInputError(Path(path), f"not a prediction recipe ({exc})") from None
