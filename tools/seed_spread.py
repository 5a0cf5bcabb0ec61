"""The spread between seeds of each shipped recipe, from the records `ZOO_SEED=S ZOO_RECORD=DIR tools/train_zoo.sh`
writes (DIR/NAME-seedS/report/report.json, schedule.json): each seed's test figures, and their mean ± std
(sample std), beside the shipped model's own recorded figures; a shipped ETH/UCY model is its recipe's seed 0 (unless
a seed-0 retrain does not reproduce it). ETH/UCY: minADE_20 / minFDE_20 at the full horizon
on all samples of the test part; nuScenes (vehicles): minADE_5 / minFDE_1 / MR_5 at 6 s.

    .venv/bin/python tools/seed_spread.py docs/seeds
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from results_inputs import mean_sd  # noqa: E402

from amdcli.artifact.index import ETH_UCY_SCENES, VEHICLE_DATASETS  # noqa: E402

RECORDS = Path(__file__).resolve().parents[1] / "docs" / "seeds"   # where the seed records are kept in git
LEAVE_ONE_OUT = tuple(f"eth-ucy-{scene}" for scene in ETH_UCY_SCENES)
MEAN = "eth-ucy mean of 5 scenes"   # the ETH/UCY headline: per seed, the mean of the five leave-one-out recipes


def is_vehicle(recipe: str) -> bool:
    """Whether a recipe (named after its data set: nuscenes, nuscenes-nest5, eth-ucy-hotel) is of vehicles."""
    return recipe.split("-")[0] in VEHICLE_DATASETS


def figures(records: list[dict], part: str, vehicle: bool) -> list[float]:
    """The headline figures of one report on `part`, all samples at the longest horizon."""
    rows = [r for r in records if r["part"] == part and r["subset"] == "all"]
    h = max(float(r["horizon_s"]) for r in rows)
    at = {int(r["k"]): r for r in rows if abs(float(r["horizon_s"]) - h) < 1e-6}
    if vehicle:
        return [at[5]["minADE"], at[1]["minFDE"], at[5]["MR"]]
    k = max(at)
    return [at[k]["minADE"], at[k]["minFDE"]]


def labels(recipe: str) -> tuple[str, ...]:
    """The names of `figures`' values for a recipe."""
    return ("minADE_5", "minFDE_1", "MR_5") if is_vehicle(recipe) else ("minADE_20", "minFDE_20")


def seed_figures(root: Path) -> dict[str, dict[int, list[float]]]:
    """{recipe: {seed: figures}} of every record under `root`."""
    out: dict[str, dict[int, list[float]]] = {}
    for d in sorted(Path(root).glob("*-seed*")):
        schedule = json.loads((d / "schedule.json").read_text())
        report = json.loads((d / "report" / "report.json").read_text())
        name = schedule["recipe"]
        out.setdefault(name, {})[int(schedule["seed"])] = figures(
            report["records"], schedule["test_part"], is_vehicle(name))
    return out


REPRODUCES_M = 0.005   # a seed-0 retrain reproduces the shipped model within this (its weights are float16)


def reproduction(spread: dict[str, dict[int, list[float]]],
                 shipped: dict[str, list[float]]) -> dict[str, list[float]]:
    """{recipe: |retrain - shipped| per figure} of each pedestrian recipe retrained at seed 0 (the check that the
    code of the day trains what ships; nuScenes' seed 0 is of the single-run recipe, not of the shipped ensemble)."""
    return {name: [abs(a - b) for a, b in zip(seeds[0], shipped[name])]
            for name, seeds in spread.items() if 0 in seeds and name in shipped and not is_vehicle(name)}


def with_shipped_seed0(spread: dict[str, dict[int, list[float]]],
                       shipped: dict[str, list[float]]) -> tuple[dict[str, dict[int, list[float]]], set[str]]:
    """Each pedestrian recipe's seeds with seed 0 the shipped model (docs/experiments.md, "Seeds of the shipped
    recipes"), unless a retrain at seed 0 failed to reproduce its shipped model: then the spread is of the retrains
    alone, and a recipe with no seed-0 retrain has no seed 0 yet. Also the recipes whose seed 0 is shipped."""
    failed = any(max(d) > REPRODUCES_M for d in reproduction(spread, shipped).values())
    out, from_shipped = {}, set()
    for name, seeds in spread.items():
        seeds = dict(seeds)
        if not failed and name in shipped and not is_vehicle(name):
            seeds[0] = shipped[name]
            from_shipped.add(name)
        out[name] = dict(sorted(seeds.items()))
    return out, from_shipped


def reproduction_lines(spread: dict[str, dict[int, list[float]]], shipped: dict[str, list[float]]) -> str:
    """One sentence per seed-0 retrain: its figures against the shipped model's, and whether it reproduces them."""
    lines = []
    for name, diff in reproduction(spread, shipped).items():
        figs = ", ".join(f"{label} {a:.4f} against {b:.4f}" for label, a, b
                         in zip(labels(name), spread[name][0], shipped[name]))
        ok = max(diff) <= REPRODUCES_M
        lines.append(f"- {name} retrained at seed 0: {figs} shipped; "
                     + (f"it reproduces the shipped model within {REPRODUCES_M} m, so seed 0 is the shipped model"
                        if ok else f"it does not reproduce it within {REPRODUCES_M} m, so every recipe's seed 0 "
                        "is retrained and the spread is of the retrains"))
    return "\n".join(lines) + ("\n" if lines else "")


def scene_mean(seeds: dict[str, dict[int, list[float]]]) -> dict[int, list[float]]:
    """{seed: figures averaged over the five leave-one-out recipes} for each seed all five have ({} until then)."""
    if not all(n in seeds for n in LEAVE_ONE_OUT):
        return {}
    common = set.intersection(*(set(seeds[n]) for n in LEAVE_ONE_OUT))
    return {s: _average([seeds[n][s] for n in LEAVE_ONE_OUT]) for s in sorted(common)}


def _average(rows: list[list[float]]) -> list[float]:
    """The mean of each figure over `rows`."""
    return [sum(col) / len(rows) for col in zip(*rows)]


def _mean_std(xs: list[float]) -> str:
    m, sd = mean_sd(xs)
    return f"{m:.4f} ± {sd:.4f}" if len(xs) > 1 else f"{m:.4f}"


def _spread_of(seeds: dict[int, list[float]]) -> str:
    """Each figure's mean ± std over the seeds, joined by " / "."""
    return " / ".join(_mean_std(list(col)) for col in zip(*(seeds[s] for s in sorted(seeds))))


def table(spread: dict[str, dict[int, list[float]]], shipped: dict[str, list[float]] | None = None,
          from_shipped: set[str] = frozenset()) -> str:
    """One row per recipe and figure; seed 0 marked "(shipped)" for the recipes in `from_shipped`."""
    shipped = shipped or {}
    lines = ["| recipe | figures | seeds | mean ± std over the seeds | each seed | shipped model |", "|---" * 6 + "|"]
    for name in sorted(spread, key=lambda n: (n == MEAN, n)):
        seeds = spread[name]
        names = [f"{s} (shipped)" if s == 0 and name in from_shipped else str(s) for s in sorted(seeds)]
        for i, label in enumerate(labels(name)):
            values = [seeds[s][i] for s in sorted(seeds)]
            ship = f"{shipped[name][i]:.4f}" if name in shipped else "-"
            lines.append(f"| {name} | {label} | {', '.join(names)} | {_mean_std(values)} | "
                         f"{', '.join(f'{v:.4f}' for v in values)} | {ship} |")
    return "\n".join(lines) + "\n"


def with_mean(spread: dict[str, dict[int, list[float]]], shipped: dict[str, list[float]]
              ) -> tuple[dict[str, dict[int, list[float]]], dict[str, list[float]], set[str]]:
    """`with_shipped_seed0`'s seeds, shipped figures and shipped-seed-0 recipes, plus the MEAN row once all five
    leave-one-out recipes share seeds (the ETH/UCY headline)."""
    seeds, from_shipped = with_shipped_seed0(spread, shipped)
    mean = scene_mean(seeds)
    if mean:
        seeds[MEAN] = mean
        if all(n in shipped for n in LEAVE_ONE_OUT):
            shipped = {**shipped, MEAN: _average([shipped[n] for n in LEAVE_ONE_OUT])}
        if all(n in from_shipped for n in LEAVE_ONE_OUT):
            from_shipped = from_shipped | {MEAN}
    return seeds, shipped, from_shipped


def report(spread: dict[str, dict[int, list[float]]], shipped: dict[str, list[float]]) -> str:
    """The table with each shipped ETH/UCY model as its recipe's seed 0 and, once all five leave-one-out recipes
    share seeds, their mean per seed (the ETH/UCY headline, README's mean row); then the reproduction checks."""
    seeds, shipped_all, from_shipped = with_mean(spread, shipped)
    checks = reproduction_lines(spread, shipped)
    return table(seeds, shipped_all, from_shipped) + ("\n" + checks if checks else "")


def mean_sentence(spread: dict[str, dict[int, list[float]]], shipped: dict[str, list[float]]) -> str:
    """README's line on the ETH/UCY average over seeds ("" until all five leave-one-out recipes share seeds)."""
    seeds, _, from_shipped = with_mean(spread, shipped)
    if MEAN not in seeds or len(seeds[MEAN]) < 2:
        return ""
    figs = _spread_of(seeds[MEAN])
    zero = "the shipped models are seed 0" if MEAN in from_shipped else "seed 0 is a retrain"
    checked = ", ".join(n.removeprefix("eth-ucy-") for n in reproduction(spread, shipped))
    if MEAN in from_shipped and checked:
        zero += f", which a retrain of {checked} reproduces within {REPRODUCES_M} m"
    return (f"Over seeds {', '.join(map(str, seeds[MEAN]))} ({zero}; seed 0 fixed before any run) the ETH/UCY "
            f"average minADE20/minFDE20 is {figs} m (mean ± std; "
            "[docs/results.md](docs/results.md#seeds-the-spread-of-each-shipped-recipe-test)).")


def vehicle_sentence(spread: dict[str, dict[int, list[float]]], shipped: dict[str, list[float]]) -> str:
    """README's line on the nuScenes single-run recipe over seeds beside the shipped ensemble ("" under 2 seeds)."""
    seeds = spread.get("nuscenes", {})
    if len(seeds) < 2:
        return ""
    figs = _spread_of(seeds)
    ship = ""
    if "nuscenes" in shipped:
        ship = ("; the shipped ensemble, chosen over one run on the scene hold-out of train by a rule written first: "
                + " / ".join(f"{v:.4f}" for v in shipped["nuscenes"]))
    return (f"One run of the nuScenes recipe over seeds {', '.join(map(str, sorted(seeds)))} gives "
            f"minADE5 / minFDE1 / MR5 {figs} on val (mean ± std{ship}).")


def shipped_figures(names: list[str]) -> dict[str, list[float]]:
    """The shipped models' recorded test figures, for the recipes that are shipped models' names."""
    from amdcli.zoo import list_models

    out = {}
    for model in list_models():
        if model.name in names and model.metrics.get("records") and model.test_parts:
            out[model.name] = figures(model.metrics["records"], model.test_parts[0],
                                      is_vehicle(model.name))
    return out


def load(root: Path = RECORDS) -> tuple[dict[str, dict[int, list[float]]], dict[str, list[float]]]:
    """`seed_figures` of the records under `root` ({} where there are none) and the shipped models' figures."""
    spread = seed_figures(root) if Path(root).is_dir() else {}
    return spread, shipped_figures(list(spread))


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("root", type=Path, help="the folder of the seed records (docs/seeds)")
    print(report(*load(ap.parse_args(argv).root)))


if __name__ == "__main__":
    main()
