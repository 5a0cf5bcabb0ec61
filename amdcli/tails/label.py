"""Orchestration of `amd label-tail`: every part of a preprocessed folder -> tails.parquet (+ config, figure).

One row per sample (schema in docs/long-tail.md and notes/interfaces.md), computed in vectorised chunks
of samples. All parts are computed before anything is written, and each file is written atomically, so
a bad input leaves no partial output.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
from rich.console import Group

from amdcli.atomic import atomic_output_dir, write_parquet
from amdcli.config import save_config, to_dict
from amdcli.console import console, phase, progress, summary_tables
from amdcli.data.manifest import TAILS, part_dirs
from amdcli.data.samples import SampleSet
from amdcli.data.schema import AGENT_TYPES, with_metadata
from amdcli.errors import AmdInputError
from amdcli.tails.config import TailConfig, validate
from amdcli.tails.prediction_error import kalman_errors, predictions_min_fde
from amdcli.tails.time_to_collision import disc_radius, min_ttc_and_gap
from amdcli.tails.top_k import RISK_K_PERCENT, TOP_K_PERCENT, top_k_flags
from amdcli.tails.vehicle_state import TAGS, state_tags

TAILS_CONFIG = "tails.toml"
TAILS_FIGURE = "tails.png"
PEDESTRIAN = AGENT_TYPES.index("pedestrian")


@dataclass
class PartTails:
    """The labels of one part: the tails table and where it came from."""

    name: str
    source: Path          # the part folder
    table: pa.Table

    def count(self, column: str) -> int:
        return int(np.asarray(self.table.column(column).to_numpy(zero_copy_only=False), bool).sum())


def load_agents(part_dir: Path) -> SampleSet:
    """A part's samples without its lanes (the tails need none; nuScenes lanes are ~70% of the load time).

    The agent arrays are those of SampleSet.from_part (its agents half), so both see the same samples.
    """
    return SampleSet.from_part(part_dir, lanes=False)


def _chunk_labels(a: dict[str, np.ndarray], dt_s: float, cfg: TailConfig) -> dict[str, np.ndarray]:
    """Kalman errors, min TTC and state tags of one chunk of samples (arrays as in SampleSet.arrays)."""
    h = cfg.prediction_error.horizon_steps or None                                 # None: the whole future
    kade, kfde = kalman_errors(a["target_hist"], a["target_hist_mask"], a["target_fut"][:, :h],
                               a["target_fut_mask"][:, :h], cfg.prediction_error.kalman)
    nbr_mask = a["nbr_hist_mask"] & a["nbr_mask"][..., None]                      # [S, N, T_h]
    ttc, gap = min_ttc_and_gap(a["target_hist"], a["target_hist_mask"], disc_radius(a["target_size"], a["target_type"], cfg.risk),
                  a["nbr_hist"], nbr_mask, disc_radius(a["nbr_size"], a["nbr_type"], cfg.risk), dt_s,
                  cfg.risk.along_history)
    track = np.concatenate([a["target_hist"], a["target_fut"]], axis=1)            # [S, T_h + T_f, 2]
    track_mask = np.concatenate([a["target_hist_mask"], a["target_fut_mask"]], axis=1)
    ped = a["target_type"] == PEDESTRIAN                                           # [S]
    veh_tags = state_tags(track, track_mask, dt_s, cfg.vehicle_state.vehicle)
    ped_tags = state_tags(track, track_mask, dt_s, cfg.vehicle_state.pedestrian) if ped.any() else veh_tags
    out = {"kalman_ade": kade, "kalman_fde": kfde, "min_ttc_s": ttc, "min_gap_m": gap}
    out.update({tag: np.where(ped, ped_tags[tag], veh_tags[tag]) for tag in TAGS})
    return out


def label_samples(samples: SampleSet, cfg: TailConfig, score: np.ndarray | None = None,
                  bar=None, task=None) -> dict[str, np.ndarray]:
    """Every tails column of one part -> {column: [S] array}; `score` overrides the Kalman FDE ranking."""
    keys = ("target_hist", "target_hist_mask", "target_fut", "target_fut_mask", "target_type", "target_size",
            "nbr_hist", "nbr_hist_mask", "nbr_mask", "nbr_type", "nbr_size")
    n = len(samples)
    parts = []
    for start in range(0, n, cfg.chunk_samples):                                   # chunks bound memory
        sl = slice(start, start + cfg.chunk_samples)
        parts.append(_chunk_labels({k: samples.arrays[k][sl] for k in keys}, samples.dt_s, cfg))
        if bar is not None:
            bar.advance(task, min(cfg.chunk_samples, n - start))
    cols = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    sid = samples.sample_id
    cols["score"] = cols["kalman_fde"] if score is None else np.asarray(score, np.float64)
    top = top_k_flags(cols["score"], sid, TOP_K_PERCENT)
    with np.errstate(divide="ignore"):
        cols["inv_ttc"] = 1.0 / cols["min_ttc_s"]
    risk = top_k_flags(cols["inv_ttc"], sid, RISK_K_PERCENT, eligible=np.isfinite(cols["min_ttc_s"]),
                       secondary=-cols["min_gap_m"])                              # deeper overlap = riskier
    cols.update({f"top_{k}pct": top[k] for k in TOP_K_PERCENT})
    cols["rest"] = ~top[5]
    cols.update({f"risk_top_{k}pct": risk[k] for k in RISK_K_PERCENT})
    cols["normal"] = ~np.any([cols[t] for t in TAGS], axis=0)
    return cols


COLUMNS = ("sample_id", "score", "kalman_ade", "kalman_fde", *[f"top_{k}pct" for k in TOP_K_PERCENT], "rest",
           "min_ttc_s", "inv_ttc", "min_gap_m", *[f"risk_top_{k}pct" for k in RISK_K_PERCENT], *TAGS, "normal")


def tails_table(sample_id: np.ndarray, cols: dict[str, np.ndarray], cfg: TailConfig, part: str, dt_s: float,
                score_source: str) -> pa.Table:
    data = {"sample_id": pa.array(np.asarray(sample_id).astype(str), pa.string())}
    for c in COLUMNS[1:]:
        v = cols[c]
        data[c] = pa.array(v, pa.bool_() if v.dtype == bool else pa.float64())
    return with_metadata(pa.table(data), "tails", "label-tail", score_source=score_source, part=part,
                         dt_s=dt_s, samples=len(sample_id), thresholds=to_dict(cfg))


def label_tail(path: Path, cfg: TailConfig, out: Path | None = None, by: Path | None = None,
               overwrite: bool = False, quiet: bool = False) -> dict[str, PartTails]:
    """Label every part under `path` (a preprocessed root or one part); write beside agents.parquet or under `out`."""
    validate(cfg)
    parts = part_dirs(Path(path))
    if out is None and not overwrite:
        existing = [d / TAILS for d in parts.values() if (d / TAILS).exists()]
        if existing:
            raise AmdInputError(existing[0], "already labelled; pass --overwrite to replace it (or --out DIR)")
    sets = {}
    with progress(transient=True) as bar:
        task = bar.add_task("loading", total=len(parts), info="", visible=not quiet)
        for name, d in parts.items():
            bar.update(task, info=name)
            sets[name] = load_agents(d)
            bar.advance(task)
    with phase(f"ranking by {by}", not quiet and by is not None):
        scores, source = _scores_by(by, sets, cfg) if by is not None else ({}, "kalman")
    results: dict[str, PartTails] = {}
    with progress(transient=True) as bar:
        task = bar.add_task("label-tail", total=sum(len(s) for s in sets.values()), info="", visible=not quiet)
        for name, samples in sets.items():
            bar.update(task, info=name)
            cols = label_samples(samples, cfg, scores.get(name), bar, task)
            table = tails_table(samples.sample_id, cols, cfg, name, samples.dt_s, source)
            results[name] = PartTails(name, parts[name], table)
    if out is None:
        _write_all(results, lambda r: r.source, cfg, quiet)
    else:
        with atomic_output_dir(Path(out), overwrite, stage="label-tail", inputs=[path, by]) as tmp:
            _write_all(results, lambda r: tmp / r.name, cfg, quiet)
    if not quiet:
        console.print(summary(results, f"amd label-tail ({source}) -> {out or 'beside agents.parquet'}"))
    return results


def _write_all(results: dict[str, PartTails], folder_of, cfg: TailConfig, quiet: bool) -> None:
    """Every part's files, with a bar (the figures take a while on many parts)."""
    with progress(transient=True) as bar:
        task = bar.add_task("writing", total=len(results), info="", visible=not quiet)
        for res in results.values():
            bar.update(task, info=f"{res.name}: {TAILS}" + (f", {TAILS_FIGURE}" if cfg.figures else ""))
            _write_part(res, folder_of(res), cfg)
            bar.advance(task)


def _write_part(res: PartTails, folder: Path, cfg: TailConfig) -> None:
    write_parquet(res.table, folder / TAILS)
    save_config(cfg, folder / TAILS_CONFIG)
    if cfg.figures:
        from amdcli.tails.figures import tails_figure

        tails_figure(res.table, f"{res.name} ({res.table.num_rows} samples)", folder / TAILS_FIGURE)


def _scores_by(by: Path, sets: dict[str, SampleSet], cfg: TailConfig) -> tuple[dict[str, np.ndarray], str]:
    """minFDE of a predictions file per part; the file must cover exactly the samples of the parts."""
    from amdcli.data.ids import positions
    from amdcli.predict.predictions_io import load_predictions

    pred = load_predictions(Path(by))
    pid = pred.sample_id.astype(str)
    t_f = int(pred.meta["future_steps"])
    h = cfg.prediction_error.horizon_steps or None
    scores, total = {}, 0
    for name, samples in sets.items():
        if t_f != samples.future_steps:
            raise AmdInputError(by, f"predicts {t_f} future steps, part '{name}' has {samples.future_steps}")
        sid = samples.sample_id.astype(str)
        rows, found = positions(pid, sid)                                         # [S] prediction row per sample
        if not found.all():
            raise AmdInputError(by, f"does not match the samples: {int((~found).sum())} of the {len(sid)} samples "
                                    f"of part '{name}' have no prediction (e.g. {sid[~found][0]!r})")
        total += len(sid)
        scores[name] = predictions_min_fde(pred.local[rows][:, :, :h], samples.arrays["target_fut"][:, :h],
                                           samples.arrays["target_fut_mask"][:, :h], cfg.prediction_error.by_k)
    if total != len(pid):
        raise AmdInputError(by, f"does not match the samples: it has {len(pid)} samples, the parts "
                                f"{', '.join(sets)} have {total}")
    return scores, f"predictions:{pred.model}"


SUMMARY_ROWS = (*[(f"top_{k}pct", f"Top {k}%") for k in TOP_K_PERCENT], ("rest", "Rest"),
                *[(f"risk_top_{k}pct", f"Risk {k}% (lowest TTC)") for k in RISK_K_PERCENT],
                ("rapid_acceleration", "RA rapid acceleration"), ("rapid_deceleration", "RD rapid deceleration"),
                ("sharp_lane_change", "SLC sharp lane change"), ("sharp_turn", "ST sharp turn"), ("normal", "Normal"))


def summary(results: dict[str, PartTails], title: str) -> Group:
    """Rich tables, one column per part (as many parts per table as fit the terminal): samples,
    mean Kalman FDE, then the count and share of every tag."""
    return Group(*_summary_tables(results, title))


def _summary_tables(results: dict[str, PartTails], title: str):
    rows = [("samples", *[str(r.table.num_rows) for r in results.values()]),
            ("mean Kalman FDE (m)", *[f"{np.nanmean(r.table.column('kalman_fde').to_numpy()):.2f}"
                                      for r in results.values()])]
    for col, label in SUMMARY_ROWS:
        rows.append((label, *[f"{r.count(col)} ({100 * r.count(col) / max(r.table.num_rows, 1):.1f}%)"
                              for r in results.values()]))
    return summary_tables(title, ("tag", *results), rows, keep=1, width=console.width)
