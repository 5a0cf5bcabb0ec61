"""`amd info PATH`: what a file or folder of the pipeline is, from its own metadata (nothing is computed).

Knows the preprocessed root (manifest.json), a part folder, any amdcli Parquet file (its kind, stage,
schema version, rows and metadata), a run folder (config, epochs, the last metrics row, its recipe), a
checkpoint, a shipped model, a raw track file, a recipe.toml or other TOML config, a cluster folder and an
evaluation report (report.json / report.html).
"""

from __future__ import annotations

import csv
import json
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

from amdcli.data.manifest import AGENTS, LANES, MANIFEST, TAILS, find_root, read_manifest
from amdcli.data.schema import table_metadata
from amdcli.errors import AmdInputError

RUN_CONFIG = "config.toml"
RECIPE = "recipe.toml"
METRICS = "metrics.csv"
RUN_FILES = ("best.pt", "last.pt", METRICS)
# The config keys a run summary shows (the whole config is in RUN_DIR/config.toml).
RUN_KEYS = ("ablation", "epochs", "batch_size", "seed", "data.train_part", "data.val_part", "model.hidden_dim",
            "model.num_modes", "contrastive.queue_size", "contrastive.n_clusters", "loss.lambda1", "loss.lambda2")
METRIC_KEYS = ("epoch", "step", "total", "val_min_ade", "val_min_fde", "samples_per_s", "wall_s")


@dataclass
class Info:
    """What a path is: a one-line kind, then (key, value) rows, then optional tables (title, columns, rows)."""

    path: Path
    kind: str
    rows: list[tuple[str, str]] = field(default_factory=list)
    tables: list[tuple[str, list[str], list[list]]] = field(default_factory=list)


def describe(path: Path) -> Info:
    """The Info of `path`; a path that is none of the pipeline's files or folders is refused."""
    path = Path(path)
    if not path.exists():
        raise AmdInputError(path, "no such file or folder")
    if path.is_dir():
        if (path / MANIFEST).is_file():
            return _dataset(path)
        if (path / AGENTS).is_file():
            return _part(path)
        if (path / RUN_CONFIG).is_file() and any((path / f).is_file() for f in RUN_FILES):
            return _run(path)
        if (path / "clusters.parquet").is_file():
            info = _parquet(path / "clusters.parquet")
            return Info(path, "cluster folder (amd cluster)", info.rows, info.tables)
        if (path / "report.json").is_file():
            return _report(path)
        raise AmdInputError(path, "not a folder amdcli wrote (no manifest.json, agents.parquet, run config.toml, "
                                  "clusters.parquet or report.json)")
    if path.name == MANIFEST:
        return _dataset(path.parent)
    if path.name == "report.json":
        return _report(path.parent)
    from amdcli.preprocess.raw_tracks import is_raw_tracks

    if path.suffix.lower() in (".csv", ".parquet", ".pq") and is_raw_tracks(path):
        return _tracks(path)
    if path.suffix == ".parquet":
        return _parquet(path)
    if path.suffix == ".pt":
        return _checkpoint(path)
    if path.suffix == ".amdw":
        return _shipped(path)
    if path.name == METRICS:
        return Info(path, "training metrics (metrics.csv)", tables=[_metrics_table(path)])
    if path.name == RECIPE:
        return _recipe(path)
    if path.suffix == ".toml":
        return _toml(path)
    if path.name == "report.html":
        return _report(path.parent)
    raise AmdInputError(path, "not a file amdcli reads (a track file, .parquet, .pt, .amdw, manifest.json, "
                              "report.json, report.html, metrics.csv, recipe.toml or a .toml config)")


def _recipe(path: Path) -> Info:
    """A run's prediction recipe (artifact/recipe.py): how `amd predict`'s auto options predict with it."""
    from amdcli.artifact.recipe import read_recipe

    recipe = read_recipe(path).to_dict()
    return Info(path, "prediction recipe (amd train; amd predict's auto options take it)",
                [(k, _fmt(v)) for k, v in recipe.items()])


def _toml(path: Path) -> Info:
    """A config file (`--config`, or the config.toml saved beside an output): its settings, flattened."""
    try:
        cfg = _flat(tomllib.loads(path.read_text()))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise AmdInputError(path, f"not valid TOML ({exc})") from None
    return Info(path, "config (TOML: --config, or saved beside an output)", [(k, _fmt(v)) for k, v in cfg.items()])


def _tracks(path: Path) -> Info:
    """A raw track file `amd predict` reads: agents, time span and step, types, and what it would predict."""
    from amdcli.preprocess.raw_tracks import read_tracks

    tracks = read_tracks(path)
    kinds, counts = np.unique(tracks.agent_type.astype(str), return_counts=True)
    t0, t1 = float(tracks.time_s.min()), float(tracks.time_s.max())
    rows = [("rows", str(len(tracks.time_s))), ("agents", str(len(tracks.agent_names))),
            ("time", f"{t0:g} .. {t1:g} s"), ("step", f"{tracks.step_s:g} s"),
            ("agent types", ", ".join(f"{k} {c}" for k, c in zip(kinds, counts))),
            ("headings", "given" if tracks.heading is not None else "from motion"),
            ("models for it", f"{tracks.dataset} (amd predict {path.name})")]
    rows += [("note", n) for n in tracks.notes]
    return Info(path, "raw track file (amd predict INPUT)", rows)


def _shipped(path: Path) -> Info:
    """A shipped model file: its name, data, window, contract, provenance and recorded test figures."""
    from amdcli.artifact.shipped_file import read_shipped

    state = read_shipped(path)
    contract, prov = state.get("contract") or {}, state.get("provenance") or {}
    rows = [("name", str(state.get("name"))), ("dataset", _fmt(contract.get("dataset"))),
            ("held-out scene", _fmt(contract.get("scene"))),
            ("window", f"{state.get('history_steps')} + {state.get('future_steps')} steps of {state.get('dt_s')} s"),
            ("modes", _fmt(contract.get("num_modes"))), ("ensemble runs", str(1 + len(state.get("members") or []))),
            ("trained on", _fmt(prov.get("train_part"))), ("commit", _fmt(prov.get("commit"))),
            ("predict settings", _fmt(state.get("predict") or {})), ("test parts", _fmt(state["metrics"].get("parts")))]
    return Info(path, "shipped model (amdcli/zoo, amd models)", rows)


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, (dict, list)):
        return json.dumps(v)
    return str(v)


def _dataset(root: Path) -> Info:
    m = read_manifest(root)
    source = m.get("source", {})
    rows = [("dataset", m.get("dataset", "?")), ("stage", m.get("stage", "preprocess")),
            ("schema version", str(m.get("schema_version"))), ("written by amdcli", str(m.get("amdcli_version"))),
            ("source", f"{source.get('path', '?')} ({source.get('layout', '?')} layout)")]
    parts = [[name, p.get("samples", "?"), p.get("agent_rows", "?"), p.get("lane_rows", "-"),
              "yes" if (root / name / TAILS).is_file() else "no"] for name, p in m.get("parts", {}).items()]
    return Info(root, "preprocessed data set", rows,
                [("parts", ["part", "samples", "agent rows", "lane rows", "tails"], parts)])


def _part(part: Path) -> Info:
    root = find_root(part)
    name = part.resolve().relative_to(root).as_posix()
    counts = read_manifest(root).get("parts", {}).get(name, {})
    meta = table_metadata(pq.read_schema(part / AGENTS))
    rows = [("data set", str(root)), ("part", name), ("schema version", str(meta.get("schema_version"))),
            ("samples", str(counts.get("samples", "?"))), ("agent rows", str(pq.read_metadata(part / AGENTS).num_rows)),
            ("history / future steps", f"{meta.get('history_steps')} / {meta.get('future_steps')}"),
            ("dt (s)", str(meta.get("dt_s")))]
    rows += [(f, "yes" if (part / f).is_file() else "no") for f in (LANES, TAILS)]
    return Info(part, "part of a preprocessed data set", rows)


def _parquet(path: Path) -> Info:
    try:
        schema = pq.read_schema(path)
        n = pq.read_metadata(path).num_rows
    except Exception as exc:  # pyarrow raises several kinds for a file that is not Parquet
        raise AmdInputError(path, f"not a Parquet file ({type(exc).__name__})") from None
    meta = table_metadata(schema)
    if not meta:
        raise AmdInputError(path, "a Parquet file without amdcli metadata (not written by amdcli)")
    rows = [("kind", str(meta.pop("kind", "?"))), ("stage", str(meta.pop("stage", "?"))),
            ("schema version", str(meta.pop("schema_version", "?"))), ("rows", str(n)),
            ("columns", ", ".join(schema.names))]
    rows += [(k, _fmt(v)) for k, v in meta.items() if k != "thresholds"]
    return Info(path, f"{rows[0][1]} table (Parquet)", rows)


def _flat(d: dict, prefix: str = "") -> dict[str, object]:
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def _metrics_table(path: Path) -> tuple[str, list[str], list[list]]:
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    shown = [k for k in METRIC_KEYS if rows and k in rows[0]]
    cells = [[_fmt(float(r[k])) if r[k] not in ("", None) else "-" for k in shown] for r in rows[-5:]]
    return (f"metrics.csv: last {len(cells)} of {len(rows)} epochs", shown, cells)


def _run(run: Path) -> Info:
    try:
        cfg = _flat(tomllib.loads((run / RUN_CONFIG).read_text()))
    except tomllib.TOMLDecodeError as exc:
        raise AmdInputError(run / RUN_CONFIG, f"not valid TOML ({exc})") from None
    rows = [(k, _fmt(cfg[k])) for k in RUN_KEYS if k in cfg]
    from amdcli.workspace.runs import read_run_marker

    marker = read_run_marker(run)
    if marker is not None:
        rows.append(("finished", f"yes ({marker.get('finished', 'run.json')})"))
        rows += [(f"run.json {k}", _fmt(v)) for k, v in marker.items() if k != "finished"]
    else:
        state = "not a JSON object" if (run / "run.json").is_file() else "no run.json"
        rows.append(("finished", f"no ({state}): continue with amd train --out {run} --resume"))
    rows += [(f, "yes" if (run / f).is_file() else "no") for f in ("best.pt", "last.pt", "pseudo_labels.parquet")]
    if (run / RECIPE).is_file():
        from amdcli.artifact.recipe import read_recipe

        r = read_recipe(run / RECIPE)
        rows.append(("predicts by", f"{RECIPE}: ranking {r.ranking}, mirror {'on' if r.mirror else 'off'}, "
                                    f"aggregate {'on' if r.aggregate else 'off'}, speed_norm {r.speed_norm}"))
    tables = [_metrics_table(run / METRICS)] if (run / METRICS).is_file() else []
    return Info(run, "training run folder (amd train)", rows, tables)


def _checkpoint(path: Path) -> Info:
    from amdcli.artifact.checkpoint import read_checkpoint

    ckpt = read_checkpoint(path)
    rows = [(k, _fmt(ckpt.get(k))) for k in ("ablation", "train_part", "val_part", "epoch", "step", "best_score",
                                              "history_steps", "future_steps", "dt_s") if k in ckpt]
    model = ckpt.get("config", {}).get("model", {})
    rows += [(f"model.{k}", _fmt(v)) for k, v in model.items()]
    return Info(path, "AMD checkpoint", rows)


def _report(folder: Path) -> Info:
    try:
        report = json.loads((folder / "report.json").read_text())
    except json.JSONDecodeError as exc:
        raise AmdInputError(folder / "report.json", f"not valid JSON ({exc.msg})") from None
    inputs = [[i.get("model"), i.get("part"), i.get("samples"), i.get("num_modes")] for i in report.get("inputs", [])]
    rows = [("tables", ", ".join(t.get("key", "?") for t in report.get("tables", []))),
            ("figures", str(len(report.get("figures", [])))),
            ("report.html", "yes (open it in a browser)" if (folder / "report.html").is_file() else "no")]
    return Info(folder, "evaluation report (amd evaluate)", rows,
                [("inputs", ["model", "part", "samples", "K"], inputs)])
