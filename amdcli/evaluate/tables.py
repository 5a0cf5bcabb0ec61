"""The paper's result tables (Tables 1-6) built from evaluation records, one row per model.

Cells of long-tail tables are "minADE/minFDE" over all K modes of the model (the paper's convention:
minADE20/minFDE20 on ETH/UCY); Table 4 spells out its k. "-" marks a subset with no samples.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from amdcli.evaluate.scores import ks_for
from amdcli.evaluate.subsets import ALL, ERROR_SUBSETS, RISK_SUBSETS, STATE_SUBSETS

ETH_UCY_SCENES = ("eth", "hotel", "univ", "zara1", "zara2")
# Table 6's model letters for the ablation names of amdcli.ablations.
ABLATION_LETTERS = {"base": "A", "noTA": "B", "noMoCo": "C", "noIC": "D", "noDCL": "E", "full": "F"}
ABLATION_COMPONENTS = ("TA", "MoCo-DT", "IC", "DCL")
POOLED = "all parts"                  # the part name of a model's records pooled over its parts


@dataclass
class PaperTable:
    key: str
    title: str
    columns: list[str]
    rows: list[list] = field(default_factory=list)
    note: str = ""
    keep: int = 1            # leading columns that label a row (repeated when the terminal splits the table)


@dataclass
class ModelInfo:
    """What the tables need to know of a model beyond its records."""

    name: str
    num_modes: int
    parts: list[str]
    ablation: str | None = None


class Records:
    """Records indexed by (model, part, horizon_s, k, subset)."""

    def __init__(self, records: list[dict]):
        self.index = {(r["model"], r["part"], r["horizon_s"], r["k"], r["subset"]): r for r in records}

    def get(self, model: str, part: str, horizon: float, k: int, subset: str) -> dict | None:
        r = self.index.get((model, part, horizon, k, subset))
        return r if r is not None and r["n"] > 0 else None

    def has_subset(self, subset: str) -> bool:
        return any(key[4] == subset for key in self.index)


def pair(r: dict | None) -> str:
    if r is None or not math.isfinite(r["minADE"]):
        return "-"
    return f"{r['minADE']:.2f}/{r['minFDE']:.2f}"


def value(r: dict | None, metric: str) -> str:
    return "-" if r is None or not math.isfinite(r[metric]) else f"{r[metric]:.2f}"


def _subset_table(key, title, subsets, recs, models, part_of, horizons, with_horizon, note=""):
    cols = ["model"] + (["horizon (s)"] if with_horizon else []) + [label for label, _ in subsets]
    table = PaperTable(key, title, cols, note=note, keep=2 if with_horizon else 1)
    for m in models:
        for h in horizons:
            row = [m.name] + ([f"{h:g}"] if with_horizon else [])
            table.rows.append(row + [pair(recs.get(m.name, part_of(m), h, m.num_modes, c)) for _, c in subsets])
    return table


def paper_tables(records: list[dict], models: list[ModelInfo], horizons: list[float], table1_horizon: float,
                 ks: tuple[int, ...], ablation_flags: dict[str, tuple[bool, ...]] | None = None) -> list[PaperTable]:
    """Every table the evaluated data supports (Table 2 needs risk columns, Table 5 the ETH/UCY splits, ...)."""
    recs = Records(records)
    full = max(horizons)

    def part_of(m: ModelInfo) -> str:
        return m.parts[0] if len(m.parts) == 1 else POOLED

    k_note = "best of each model's K modes"
    tables = []
    if recs.has_subset("top_1pct"):
        tables.append(_subset_table("table1", f"Table 1: long tail by prediction error, minADE/minFDE at "
                                    f"{table1_horizon:g} s", ERROR_SUBSETS, recs, models, part_of, [table1_horizon],
                                    False, k_note))
    if recs.has_subset("risk_top_1pct"):
        tables.append(_subset_table("table2", "Table 2: risk (lowest TTC) subsets, minADE/minFDE per horizon",
                                    RISK_SUBSETS, recs, models, part_of, horizons, True, k_note))
    if recs.has_subset("rapid_acceleration"):
        tables.append(_subset_table("table3", "Table 3: vehicle-state subsets, minADE/minFDE per horizon",
                                    STATE_SUBSETS, recs, models, part_of, horizons, True, k_note))
    t4 = PaperTable("table4", f"Table 4: all samples at {full:g} s", ["model", "K", "minADE_5", "minADE_10",
                                                                       "minFDE_1", "MR_5"],
                    note="k is clipped to a model's K (a 1-mode baseline's minADE_5 is its ADE)")
    for m in models:
        g = lambda k: recs.get(m.name, part_of(m), full, min(k, m.num_modes), ALL)  # noqa: E731
        t4.rows.append([m.name, m.num_modes, value(g(5), "minADE"), value(g(10), "minADE"), value(g(1), "minFDE"),
                        value(g(5), "MR")])
    tables.append(t4)
    scenes = [s for s in ETH_UCY_SCENES if any(p.split("/")[0] == s for m in models for p in m.parts)]
    if scenes:
        t5 = PaperTable("table5", f"Table 5: ETH/UCY per scene, minADE/minFDE at {full:g} s",
                        ["model"] + [s.upper() for s in scenes] + ["AVG"], note=k_note + "; AVG = mean of the scenes")
        for m in models:
            by_scene = {p.split("/")[0]: p for p in m.parts}
            cells = [recs.get(m.name, by_scene[s], full, m.num_modes, ALL) if s in by_scene else None for s in scenes]
            avg = None
            if all(c is not None for c in cells):
                avg = {"minADE": sum(c["minADE"] for c in cells) / len(cells),
                       "minFDE": sum(c["minFDE"] for c in cells) / len(cells)}
            t5.rows.append([m.name] + [pair(c) for c in cells] + [pair(avg)])
        tables.append(t5)
    ablated = [m for m in models if m.ablation]
    if len({m.ablation for m in ablated}) >= 2 and recs.has_subset("top_1pct"):
        t6 = PaperTable("table6", f"Table 6: ablations, minADE/minFDE at {table1_horizon:g} s",
                        ["model", "ablation", *ABLATION_COMPONENTS] + [label for label, _ in ERROR_SUBSETS], note=k_note,
                        keep=2)
        for m in sorted(ablated, key=lambda m: ABLATION_LETTERS.get(m.ablation, "Z")):
            flags = (ablation_flags or {}).get(m.ablation)
            marks = ["✓" if f else "×" for f in flags] if flags else ["?"] * len(ABLATION_COMPONENTS)
            letter = ABLATION_LETTERS.get(m.ablation, "")
            t6.rows.append([f"{letter} {m.name}".strip(), m.ablation, *marks] +
                           [pair(recs.get(m.name, part_of(m), table1_horizon, m.num_modes, c)) for _, c in ERROR_SUBSETS])
        tables.append(t6)
    overall = PaperTable("overall", f"All samples per part at {full:g} s", ["model", "part", "k", "n", "minADE",
                                                                             "minFDE", "MR"],
                         note="k is clipped to a model's K", keep=2)
    for m in models:
        for p in m.parts + ([POOLED] if len(m.parts) > 1 else []):
            for k in ks_for(m.num_modes, ks):
                r = recs.get(m.name, p, full, k, ALL)
                overall.rows.append([m.name, p, k, r["n"] if r else 0, value(r, "minADE"), value(r, "minFDE"),
                                     value(r, "MR")])
    tables.append(overall)
    return tables
