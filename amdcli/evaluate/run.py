"""`amd evaluate` as a library function: prediction files + the preprocessed parts -> report folder."""

from __future__ import annotations

from collections import Counter
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from amdcli.atomic import atomic_output_dir
from amdcli.config import save_config
from amdcli.console import console, err_console
from amdcli.data.manifest import find_root, part_dirs, read_manifest
from amdcli.errors import AmdInputError
from amdcli.data.ids import positions
from amdcli.evaluate.ground_truth import GroundTruth, load_ground_truth, target_ids
from amdcli.evaluate.offroad import map_folder, offroad_by_scene, sample_scenes
from amdcli.evaluate.report import print_tables, write_report
from amdcli.evaluate.scores import (SampleScores, add_offroad, aggregate, horizon_steps, ks_for, pool,
                                    score_samples)
from amdcli.evaluate.subsets import ERROR_SUBSETS, find_tails, read_tails, subset_masks
from amdcli.evaluate.tables import POOLED, ModelInfo, paper_tables
from amdcli.predict.predictions_io import Predictions, load_predictions

NUSCENES_HORIZONS_S = (2.0, 4.0, 6.0)
VIEWER = "report.html"


@dataclass
class EvaluateConfig:
    """What `amd evaluate` reads from --config / --set."""

    ks: list[int] = field(default_factory=lambda: [1, 5, 10])   # each model also gets k = its K
    miss_threshold_m: float = 2.0
    horizons_s: list[float] = field(default_factory=list)        # empty: 2/4/6 s on nuScenes, else the full horizon
    table1_horizon_s: float = 0.0                                # 0: 2 s on nuScenes (as the paper), else full
    figures: bool = True
    offroad: bool = True        # nuScenes: the off-road rate per k, where the raw rasters are found (evaluate/offroad.py)
    figure_cases: int = 6
    viewer_cases: int = 50      # report.html: each model's worst (one per agent) and as many tail cases (0: none)
    seed: int = 0


@dataclass
class Scored:
    scores: SampleScores
    pred: Predictions
    gt: GroundTruth
    rows: np.ndarray            # [S] row of each predicted sample in gt (and in the part's SampleSet)
    path: Path


def _dataset(parts: dict[str, Path]) -> str:
    try:
        return str(read_manifest(find_root(next(iter(parts.values())))).get("dataset", ""))
    except AmdInputError:
        return ""


def _match_part(pred: Predictions, path: Path, ids: dict[str, np.ndarray]) -> str:
    """The part holding every sample of a prediction file."""
    hits = {}
    for name, part_ids in ids.items():
        found = positions(part_ids, pred.sample_id)[1]
        if found.all():
            return name
        hits[name] = int(found.sum())
    best = max(hits, key=hits.get)
    have = hits[best]
    raise AmdInputError(path, f"its {len(pred.sample_id)} samples do not match the samples of any part given "
                              f"with --data (closest: '{best}' holds {have} of them)")


def _horizons(cfg: EvaluateConfig, dataset: str, full_s: float) -> tuple[list[float], float]:
    if cfg.horizons_s:
        horizons = sorted(round(float(h), 6) for h in cfg.horizons_s)
    elif dataset == "nuscenes":
        horizons = [h for h in NUSCENES_HORIZONS_S if h <= full_s + 1e-9] or [full_s]
    else:
        horizons = [full_s]
    if abs(horizons[-1] - full_s) > 1e-6 and not cfg.horizons_s:
        horizons.append(full_s)
    t1 = cfg.table1_horizon_s or (min(horizons) if dataset == "nuscenes" else horizons[-1])
    if not any(abs(t1 - h) < 1e-9 for h in horizons):
        horizons = sorted(set(horizons) | {t1})
    return horizons, t1


def score_files(pred_paths: list[Path], data: Path, cfg: EvaluateConfig, tails: Path | None = None):
    """Load, match and score every prediction file: (list of Scored, horizons, table-1 horizon, parts)."""
    if not pred_paths:
        raise AmdInputError(None, "give at least one predictions.parquet")
    seen: dict[Path, Path] = {}
    for p in map(Path, pred_paths):
        if p.resolve() in seen:
            raise AmdInputError(p, f"is given twice (as {seen[p.resolve()]} too); each file counts as one model")
        seen[p.resolve()] = p
    parts = part_dirs(Path(data))
    ids = {name: target_ids(d) for name, d in parts.items()}
    dataset = _dataset(parts)
    maps = map_folder(find_root(next(iter(parts.values())))) if cfg.offroad and dataset == "nuscenes" else None
    preds = [(Path(p), load_predictions(Path(p))) for p in pred_paths]
    matched = [(path, pred, _match_part(pred, path, ids)) for path, pred in preds]
    gts = {name: load_ground_truth(name, parts[name]) for name in dict.fromkeys(m[2] for m in matched)}
    full_s = round(min(g.future_steps * g.dt_s for g in gts.values()), 6)
    horizons, t1 = _horizons(cfg, dataset, full_s)
    labels = Counter((pred.model, part) for _, pred, part in matched)      # files per (model, part)
    out = []
    for path, pred, part in matched:
        gt = gts[part]
        if int(pred.meta["future_steps"]) != gt.future_steps or abs(float(pred.meta.get("dt_s", gt.dt_s)) - gt.dt_s) > 1e-9:
            raise AmdInputError(path, f"predicts {pred.meta['future_steps']} steps at dt {pred.meta.get('dt_s')} s, "
                                      f"but part '{part}' has {gt.future_steps} steps at dt {gt.dt_s} s")
        rows = gt.index_of(pred.sample_id, path)
        if len(rows) < len(gt.sample_id):
            err_console.print(f"note: {path} covers {len(rows)} of the {len(gt.sample_id)} samples of '{part}'")
        try:
            steps = horizon_steps(tuple(horizons), gt.dt_s, gt.future_steps)
        except ValueError as exc:
            raise AmdInputError(path, str(exc)) from None
        tails_path = find_tails(parts[part], part, tails)
        masks = subset_masks(read_tails(tails_path) if tails_path else None, pred.sample_id, tails_path)
        name = pred.model if labels[(pred.model, part)] == 1 else f"{pred.model}:{path.stem}"
        metrics = score_samples(pred.xy, gt.fut[rows], gt.fut_mask[rows], steps,
                                ks_for(pred.num_modes, tuple(cfg.ks)), cfg.miss_threshold_m)
        if maps is not None:
            scenes = sample_scenes(parts[part], pred.sample_id)
            add_offroad(metrics, offroad_by_scene(pred.xy, scenes, maps, steps))
        out.append(Scored(SampleScores(name, part, pred.num_modes, pred.sample_id, metrics, masks, pred.meta),
                          pred, gt, rows, path))
    return out, horizons, t1, parts


def _models(scored: list[Scored]) -> list[ModelInfo]:
    models: dict[str, ModelInfo] = {}
    for s in scored:
        m = models.setdefault(s.scores.model, ModelInfo(s.scores.model, s.scores.num_modes, [],
                                                          s.pred.meta.get("ablation")))
        m.parts.append(s.scores.part)
    return list(models.values())


def _ablation_flags() -> dict[str, tuple[bool, ...]]:
    try:
        from amdcli.ablations import ABLATIONS
    except ImportError:
        return {}
    return {name: (f.ta, f.moco, f.ic, f.dcl) for name, f in ABLATIONS.items()}


NOT_TAGS = ("all", "rest", "normal")
SUBSET_CASES = 10           # report.html: the worst of each tail subset, besides the worst overall


def _tier(sub: dict[str, np.ndarray], i: int) -> str:
    """The narrowest Top k % error tier sample i is in ("" for none)."""
    return next((label for label, key in ERROR_SUBSETS if key.startswith("top_") and key in sub and sub[key][i]), "")


def _subset_worst(fde: np.ndarray, mask: np.ndarray, agents: np.ndarray, n: int) -> np.ndarray:
    """The n worst samples of a subset by minFDE, one per target agent (its worst frame)."""
    idx = np.flatnonzero(mask & np.isfinite(fde))
    idx = idx[np.argsort(-fde[idx], kind="stable")]
    _, first = np.unique(np.asarray(agents)[idx].astype(str), return_index=True)
    return idx[np.sort(first)][:n]


def _viewer_cases(picks: list, sets: dict, n: int, full_s: float) -> list[dict]:
    """report.html's cases: every model's n worst and n tail cases, each with every model scored on its part."""
    from amdcli.evaluate.viewer import case_record, mode_record

    wanted: dict[str, dict[str, dict]] = {}                     # part -> sample id -> agent, why
    for s, _, agents, worst, tails, extra in picks:
        groups = [("among the worst", worst[:n]), ("a tail case", tails[:n])]
        for why, idx in groups + [(f"among the worst in {k}", i) for k, i in extra]:
            for i in idx:
                e = wanted.setdefault(s.gt.part, {}).setdefault(str(s.pred.sample_id[i]),
                                                                 {"agent": str(agents[i]), "why": []})
                e["why"].append(f"{why} of {s.scores.model}")
    cases = []
    for part, entries in wanted.items():
        ids = np.array(list(entries), object)
        rows, _ = positions(sets[part].sample_id, ids)
        scoring = [(s, fde, *positions(s.pred.sample_id, ids)) for s, fde, *_ in picks if s.gt.part == part]
        for j, sid in enumerate(ids):
            by_model, first = {}, None
            for s, fde, pos, found in scoring:
                if found[j]:
                    i = int(pos[j])
                    ade = s.scores.metrics[(full_s, s.scores.num_modes)]["minADE"]
                    by_model[s.scores.model] = mode_record(s.pred.local[i], s.pred.mode_prob[i], ade[i], fde[i])
                    first = first or (s, i)
            sub = first[0].scores.subsets
            tags = sorted(k for k, m in sub.items() if k not in NOT_TAGS and not k.startswith("top_") and m[first[1]])
            cases.append(case_record(sets[part], int(rows[j]),
                                     {"sample_id": str(sid), "agent": entries[sid]["agent"], "part": part,
                                      "tier": _tier(sub, first[1]), "tags": tags, "why": entries[sid]["why"]},
                                     by_model))
    return cases


def _figures(scored: list[Scored], out: Path, cfg: EvaluateConfig, full_s: float, tables: list) -> list[str]:
    """Worst and a sample of tail cases, per model on its first part: PNGs in figures/, and report.html with
    the tables and the cases of every model side by side (evaluate/viewer.py)."""
    from amdcli.evaluate.figures import case_samples, pick_cases, plot_cases, target_agents
    from amdcli.evaluate.viewer import write_viewer

    picks, done = [], set()
    n_view = max(cfg.figure_cases if cfg.figures else 0, cfg.viewer_cases)
    for s in scored:
        if s.scores.model in done:
            continue
        done.add(s.scores.model)
        fde = s.scores.metrics[(full_s, s.scores.num_modes)]["minFDE"]
        sub = s.scores.subsets
        tail = sub.get("top_5pct")
        if tail is None:
            cols = [c for c in sub if c not in NOT_TAGS]
            tail = np.any([sub[c] for c in cols], axis=0) if cols else None
        agents = target_agents(s.gt.path, s.pred.sample_id)
        worst, tails = pick_cases(fde, tail, n_view, cfg.seed, agents)
        # report.html steps through the worst of each tail subset too
        extra = [(k, _subset_worst(fde, m, agents, SUBSET_CASES)) for k, m in sub.items()
                 if cfg.viewer_cases and k not in NOT_TAGS]
        picks.append((s, fde, agents, worst, tails, extra))
    wanted: dict[str, list] = {}
    for s, _, _, worst, tails, extra in picks:
        idx = np.r_[worst, tails, *[i for _, i in extra]].astype(np.int64)
        wanted.setdefault(s.gt.part, []).extend(s.pred.sample_id[idx])
    sets = {part: case_samples(next(s.gt.path for s, *_ in picks if s.gt.part == part),
                               np.unique(np.array(ids, object).astype(str)).astype(object))
            for part, ids in wanted.items() if ids}
    picks = [p for p in picks if p[0].gt.part in sets]
    files = []
    for s, fde, _, worst, tails, _ in picks if cfg.figures and cfg.figure_cases else []:
        samples = sets[s.gt.part]
        safe = s.scores.model.replace("/", "-").replace(":", "-")
        for kind, idx in (("worst", worst[:cfg.figure_cases]), ("tail", tails[:cfg.figure_cases])):
            if len(idx) == 0:
                continue
            rows, _ = positions(samples.sample_id, s.pred.sample_id[idx])
            titles = [f"{s.pred.sample_id[i]}  minFDE {fde[i]:.2f} m" for i in idx]
            path = plot_cases(samples, rows, s.pred.local[idx], s.pred.mode_prob[idx], titles,
                              out / "figures" / f"{safe}_{kind}.png",
                              f"{s.scores.model} on {s.gt.part}: {kind} cases (K={s.scores.num_modes})")
            files.append(f"figures/{path.name}")
    if cfg.viewer_cases and picks:
        cases = _viewer_cases(picks, sets, cfg.viewer_cases, full_s)
        write_viewer(out / VIEWER, f"amd evaluate (minADE/minFDE over K at {full_s:g} s)",
                     [s.scores.model for s, *_ in picks], cases,
                     [{"title": t.title, "columns": t.columns, "rows": t.rows, "note": t.note} for t in tables])
        files.append(VIEWER)
    return files


def run_evaluate(pred_paths: list[Path], data: Path, out: Path, cfg: EvaluateConfig, tails: Path | None = None,
                 overwrite: bool = False, quiet: bool = False) -> dict:
    """Score every prediction file against its part, write report.md/.csv/.json (+ figures) to `out`."""
    if cfg.miss_threshold_m <= 0 or any(k < 1 for k in cfg.ks) or min(cfg.figure_cases, cfg.viewer_cases) < 0:
        raise AmdInputError(None, "config: miss_threshold_m must be > 0, ks >= 1, figure_cases and viewer_cases "
                                  ">= 0")
    scored, horizons, t1, _ = score_files(pred_paths, data, cfg, tails)
    models = _models(scored)
    records = [r for s in scored for r in aggregate(s.scores)]
    for m in models:
        if len(m.parts) > 1:
            records += aggregate(pool([s.scores for s in scored if s.scores.model == m.name], POOLED))
    ks = tuple(sorted(set(cfg.ks)))
    tables = paper_tables(records, models, horizons, t1, ks, _ablation_flags())
    inputs = [{"path": str(s.path), "model": s.scores.model, "part": s.scores.part, "samples": len(s.rows),
               "num_modes": s.scores.num_modes, "meta": s.pred.meta} for s in scored]
    with atomic_output_dir(Path(out), overwrite, stage="evaluate", inputs=[*pred_paths, data, tails]) as tmp:
        wants = (cfg.figures and cfg.figure_cases) or cfg.viewer_cases
        figures = _figures(scored, tmp, cfg, horizons[-1], tables) if wants else []
        write_report(tmp, tables, records, inputs, asdict(cfg) | {"horizons_s": horizons, "table1_horizon_s": t1},
                     figures)
        save_config(cfg, tmp / "config.toml")
    if not quiet:
        print_tables(tables)
        n = sum(not f.endswith(".html") for f in figures)
        console.print(f"report: {Path(out) / 'report.md'} (+ report.csv, report.json"
                      f"{f', {n} figure' + ('s' if n != 1 else '') if n else ''}"
                      f"{f', {VIEWER} to look through the tables and cases' if VIEWER in figures else ''})")
        untagged = sorted({s.scores.part for s in scored if set(s.scores.subsets) <= {"all"}})
        if untagged:
            from amdcli.console import err_console

            err_console.print(f"note: no tails.parquet for {', '.join(untagged)}: Tables 1-3 (the Top 1-5 %, "
                              f"risk and vehicle-state subsets) need one; run `amd label-tail {data}` first",
                              highlight=False, soft_wrap=True)
    return {"records": records, "tables": tables, "out": str(out), "figures": figures, "horizons_s": horizons}
