"""The spread between seeds of each shipped recipe, from the records `ZOO_SEED=S ZOO_RECORD=DIR tools/train_zoo.sh`
writes (DIR/NAME-seedS/report/report.json, schedule.json): each seed's test figures, and their mean ± std
(sample std), beside the shipped model's own recorded figures. ETH/UCY: minADE_20 / minFDE_20 at the full horizon
on all samples of the test part; nuScenes (vehicles): minADE_5 / minFDE_1 / MR_5 at 6 s.

    .venv/bin/python tools/seed_spread.py docs/seeds
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from amdcli.artifact.index import VEHICLE_DATASETS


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


def _mean_std(xs: list[float]) -> str:
    m = sum(xs) / len(xs)
    if len(xs) < 2:
        return f"{m:.4f}"
    return f"{m:.4f} ± {math.sqrt(sum((x - m) ** 2 for x in xs) / (len(xs) - 1)):.4f}"


def table(spread: dict[str, dict[int, list[float]]], shipped: dict[str, list[float]] | None = None) -> str:
    shipped = shipped or {}
    lines = ["| recipe | figures | seeds | mean ± std over the seeds | each seed | shipped model |", "|---" * 6 + "|"]
    for name, seeds in sorted(spread.items()):
        labels = ("minADE_5", "minFDE_1", "MR_5") if is_vehicle(name) else ("minADE_20", "minFDE_20")
        for i, label in enumerate(labels):
            values = [seeds[s][i] for s in sorted(seeds)]
            ship = f"{shipped[name][i]:.4f}" if name in shipped else "-"
            lines.append(f"| {name} | {label} | {', '.join(map(str, sorted(seeds)))} | {_mean_std(values)} | "
                         f"{', '.join(f'{v:.4f}' for v in values)} | {ship} |")
    return "\n".join(lines) + "\n"


def shipped_figures(names: list[str]) -> dict[str, list[float]]:
    """The shipped models' recorded test figures, for the recipes that are shipped models' names."""
    from amdcli.zoo import list_models

    out = {}
    for model in list_models():
        if model.name in names and model.metrics.get("records") and model.test_parts:
            out[model.name] = figures(model.metrics["records"], model.test_parts[0],
                                      is_vehicle(model.name))
    return out


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("root", type=Path, help="the folder of the seed records (docs/seeds)")
    spread = seed_figures(ap.parse_args(argv).root)
    print(table(spread, shipped_figures(list(spread))))


if __name__ == "__main__":
    main()
