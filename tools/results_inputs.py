"""Inputs of tools/make_results.py: the files the reproduce scripts wrote (report.json of `amd evaluate`,
metrics.csv / config.toml of `amd train`, timings.tsv, benchmarks/predict.py's output) and cell formatting."""

from __future__ import annotations

import csv
import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import tomllib

SCENES = ("eth", "hotel", "univ", "zara1", "zara2")
ERROR_SUBSETS = [("Top 1%", "top_1pct"), ("Top 2%", "top_2pct"), ("Top 3%", "top_3pct"), ("Top 4%", "top_4pct"),
                 ("Top 5%", "top_5pct"), ("Rest", "rest"), ("All", "all")]
RISK_SUBSETS = [("Risk Top 1%", "risk_top_1pct"), ("Risk Top 2%", "risk_top_2pct"),
                ("Risk Top 3%", "risk_top_3pct"), ("All", "all")]
STATE_SUBSETS = [("RA", "rapid_acceleration"), ("RD", "rapid_deceleration"), ("SLC", "sharp_lane_change"),
                 ("ST", "sharp_turn"), ("Normal", "normal"), ("All", "all")]
ABLATION_ORDER = [("A", "base"), ("B", "noTA"), ("C", "noMoCo"), ("D", "noIC"), ("E", "noDCL"), ("F", "full")]
ABLATION_COMPONENTS = {"base": "× × × ×", "noTA": "× ✓ ✓ ✓", "noMoCo": "✓ × ✓ ✓", "noIC": "✓ ✓ × ✓",
                       "noDCL": "✓ ✓ ✓ ×", "full": "✓ ✓ ✓ ✓"}
NOT_RUN = "not yet run"
EMPTY = {"n": 0}                # a subset the evaluated part has no sample of: "-"


# ----------------------------------------------------------------------------------------------- inputs

@dataclass
class Report:
    """One report.json of `amd evaluate`: records by (model, part, horizon, k, subset)."""

    path: Path
    records: dict = field(default_factory=dict)
    inputs: list = field(default_factory=list)

    @classmethod
    def load(cls, path: Path) -> Report | None:
        if not path.is_file():
            return None
        data = json.loads(path.read_text())
        recs = {(r["model"], r["part"], round(float(r["horizon_s"]), 6), int(r["k"]), r["subset"]): r
                for r in data["records"]}
        return cls(path, recs, data["inputs"])

    def k_of(self, model: str) -> int:
        return max(int(i["num_modes"]) for i in self.inputs if i["model"] == model)

    def has(self, model: str) -> bool:
        return any(i["model"] == model for i in self.inputs)

    def get(self, model: str, part: str, horizon: float, subset: str, k: int | None = None) -> dict | None:
        if not self.has(model):
            return None
        k = self.k_of(model) if k is None else min(k, self.k_of(model))
        r = self.records.get((model, part, round(horizon, 6), k, subset))
        if r is None:
            return None
        if not r["n"] or r["minADE"] is None:
            return EMPTY
        return r

    def model_for_ablation(self, ablation: str) -> str | None:
        for i in self.inputs:
            meta = i.get("meta") or {}
            if i["model"] not in ("cv", "kalman") and (meta.get("ablation") or "full") == ablation:
                return i["model"]
        return None

    def ranking(self, model: str) -> str:
        """How `model`'s predictions ranked their modes, from the predictions' metadata (docs/evaluate.md)."""
        metas = [i.get("meta") or {} for i in self.inputs if i["model"] == model]
        rankings = sorted({(m.get("ranking", "probability"), m.get("miss_cost_m"), m.get("miss_radius_m"))
                           for m in metas})
        text = " / ".join(f"for the miss rate (--ranking miss: the endpoint error plus {c:g} m per miss of {r:g} m)"
                          if name == "miss" else f"by {name}" for name, c, r in rankings)
        text += ", over the scene and its mirror image" if any(m.get("mirror") for m in metas) else ""
        return text + (", their 2K modes merged into K (--aggregate on)" if any(m.get("aggregate") for m in metas) else "")

    def samples(self, model: str, part: str) -> int:
        return sum(int(i["samples"]) for i in self.inputs if i["model"] == model and i["part"] == part)


def read_timings(out: Path | None) -> list[tuple[str, float, str]]:
    path = out / "timings.tsv" if out else None
    if not path or not path.is_file():
        return []
    rows = []
    for line in path.read_text().splitlines():
        name, seconds, cmd = line.split("\t", 2)
        rows.append((name, float(seconds), cmd))
    return rows


def read_metrics(run: Path) -> list[dict]:
    path = run / "metrics.csv"
    if not path.is_file():
        return []
    with path.open() as f:
        return [{k: float(v) if v not in ("", None) else math.nan for k, v in row.items()} for row in csv.DictReader(f)]


def read_config(run: Path) -> dict:
    path = run / "config.toml"
    return tomllib.loads(path.read_text()) if path.is_file() else {}


def ablation_settings(sched: dict, prefix: str = "") -> str:
    """The `amd train` settings an tools/ablations.sh run gave every variant ("--set K=V ..." from its
    schedule.json), after `prefix`; "" when it gave none."""
    settings = str(sched.get("settings", "")).strip()
    return prefix + settings if settings else ""


def read_json(path: Path) -> dict:
    return json.loads(path.read_text()) if path.is_file() else {}


def parse_benchmark(path: Path | None) -> dict:
    """AMD and CV latency / throughput at one torch thread from benchmarks/predict.py's output."""
    if not path or not path.is_file():
        return {}
    text = path.read_text()
    out = {"text": text}
    head = re.search(r"predict: (.*)", text)
    out["setup"] = head.group(1).strip() if head else ""
    for name in ("AMD", "CV"):
        m = re.search(rf"{name}\s+latency median ([\d.]+) ms\s+p95 ([\d.]+) ms\s+throughput ([\d,]+) scenes/s", text)
        if m:
            out[name] = {"median_ms": float(m.group(1)), "p95_ms": float(m.group(2)),
                         "throughput": float(m.group(3).replace(",", ""))}
    return out


# ----------------------------------------------------------------------------------------------- formatting

def pair(r: dict | None) -> str:
    if r is None:
        return NOT_RUN
    return "-" if not r.get("n", 1) else f"{r['minADE']:.2f}/{r['minFDE']:.2f}"


def ppair(p) -> str:
    return "-" if p is None else f"{p[0]:.2f}/{p[1]:.2f}"


def val(r: dict | None, metric: str) -> str:
    if r is None:
        return NOT_RUN
    return "-" if r.get(metric) is None else f"{r[metric]:.2f}"


def table(columns: list[str], rows: list[list]) -> str:
    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines) + "\n"


def mean_pair(rs: list[dict | None]) -> dict | None:
    if not rs or any(r is None for r in rs):
        return None
    if any(not r.get("n", 1) for r in rs):
        return EMPTY
    return {"minADE": sum(r["minADE"] for r in rs) / len(rs), "minFDE": sum(r["minFDE"] for r in rs) / len(rs)}


def mean_std(rs: list[dict]) -> str:
    """minADE/minFDE over several runs as mean±std (sample std); one run: its pair; an empty subset: "-"."""
    if any(not r.get("n", 1) for r in rs):
        return "-"
    if len(rs) < 2:
        return pair(rs[0] if rs else None)
    (ma, sa), (mf, sf) = (mean_sd([r[k] for r in rs]) for k in ("minADE", "minFDE"))
    return f"{ma:.3f}±{sa:.3f}/{mf:.3f}±{sf:.3f}"


def seed_effect(variant: list[float], full: list[float], borrow_sd: bool = False) -> tuple[float, float]:
    """(mean(variant) - mean(full), two standard errors of that difference): Welch, over the seeds of each. With
    `borrow_sd` a one-seed variant takes full's sd, as one seed has no spread of its own."""
    (mv, sv), (mf, sf) = mean_sd(variant), mean_sd(full)
    if borrow_sd and len(variant) == 1:
        sv = sf
    return mv - mf, 2 * math.sqrt(sv**2 / len(variant) + sf**2 / len(full))


def mean_sd(xs: list[float]) -> tuple[float, float]:
    """(mean, sample standard deviation; 0 for one value)."""
    m = sum(xs) / len(xs)
    return m, math.sqrt(sum((x - m) ** 2 for x in xs) / (len(xs) - 1)) if len(xs) > 1 else 0.0


def fmt_s(seconds: float) -> str:
    return f"{seconds / 60:.1f} min" if seconds >= 90 else f"{seconds:.0f} s"
