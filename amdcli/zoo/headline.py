"""The few figures `amd models` shows per shipped model, picked from its recorded `amd evaluate` records.

nuScenes: minADE_5, minADE_10, minFDE_1 and MR_5 at the longest horizon (6 s), all samples.
ETH/UCY: minADE_K / minFDE_K (best of K, K = 20) at the full horizon on all samples and on the Top 1 %.
A model scored on several parts shows its pooled records (part "all parts").
"""

from __future__ import annotations

from amdcli.artifact.index import VEHICLE_DATASETS, ZooModel

POOLED = "all parts"


def _records(model: ZooModel) -> tuple[str, list[dict]]:
    records = model.metrics.get("records", [])
    parts = model.test_parts
    part = POOLED if len(parts) > 1 and any(r["part"] == POOLED for r in records) else (parts[0] if parts else "")
    return part, [r for r in records if r["part"] == part]


def _value(records: list[dict], horizon: float, k: int, subset: str, metric: str) -> float | None:
    hit = next((r for r in records if abs(float(r["horizon_s"]) - horizon) < 1e-6 and int(r["k"]) == k
                and r["subset"] == subset), None)
    return None if hit is None or hit.get(metric) is None else float(hit[metric])


def _fmt(v: float | None) -> str:
    return "-" if v is None else f"{v:.2f}"


def headline(model: ZooModel) -> tuple[str, str]:
    """(the test part the figures are on, one short line of figures)."""
    part, records = _records(model)
    if not records:
        return part or "-", "no test metrics recorded"
    horizon = max(float(r["horizon_s"]) for r in records)
    k_max = max(int(r["k"]) for r in records)
    if model.dataset in VEHICLE_DATASETS:
        cells = [("ADE5", _value(records, horizon, min(5, k_max), "all", "minADE")),
                 ("ADE10", _value(records, horizon, min(10, k_max), "all", "minADE")),
                 ("FDE1", _value(records, horizon, 1, "all", "minFDE")),
                 ("MR5", _value(records, horizon, min(5, k_max), "all", "MR"))]
        return part, f"{horizon:g} s " + " ".join(f"{n} {_fmt(v)}" for n, v in cells)
    ade, fde = (_value(records, horizon, k_max, "all", m) for m in ("minADE", "minFDE"))
    tade, tfde = (_value(records, horizon, k_max, "top_1pct", m) for m in ("minADE", "minFDE"))
    return part, f"K{k_max} {_fmt(ade)}/{_fmt(fde)}, top1% {_fmt(tade)}/{_fmt(tfde)}"
