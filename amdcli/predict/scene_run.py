"""`amd predict SCENE` on raw tracks: track file -> samples at the model's rate -> <scene>.predictions.parquet.

The predictions file is the documented format (predictions_io.py) plus, per row, `agent_id`, `timestamp`
(the time stamp predicted from, seconds, the input's clock) and `pred_timestamp` [T_f] (the time of every
predicted step); positions are in the input's frame.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pyarrow as pa

from amdcli.console import err_console, print_summary
from amdcli.data.samples import SampleSet
from amdcli.data.schema import agents_table, table_metadata
from amdcli.errors import AmdInputError
from amdcli.preprocess.raw_tracks import DATASET_WINDOWS, VEHICLE_TYPES, RawTracks, SceneWindow, read_tracks, scene_rows


def scene_out_path(scene: Path) -> Path:
    """scene.parquet -> scene.predictions.parquet beside it."""
    return Path(scene).with_name(f"{Path(scene).stem}.predictions.parquet")


def plot_path(out: Path) -> Path:
    """The --plot PNG of a predictions file: <out stem>.png beside it."""
    return Path(out).with_suffix(".png")


def check_plot_out(out: Path, overwrite: bool) -> None:
    """Refuse a plot path that is the predictions file itself, or an existing file (without --overwrite, or that
    is not a PNG)."""
    png = plot_path(out)
    if png == Path(out):
        raise AmdInputError(out, "is where --plot would write its PNG; give --out a .parquet name")
    if png.exists():
        if not overwrite:
            raise AmdInputError(png, "already exists (the plot of --plot); pass --overwrite to replace it")
        with open(png, "rb") as f:
            if f.read(8) != b"\x89PNG\r\n\x1a\n":
                raise AmdInputError(png, "is not a PNG (--overwrite only replaces an earlier plot); choose another --out")


def model_window(tracks: RawTracks, meta: dict | None) -> SceneWindow:
    """The window of the checkpoint (`meta`), with the neighbour rule of its data set; a baseline's: the data
    set's own (DATASET_WINDOWS) for these agents."""
    base = DATASET_WINDOWS[tracks.dataset]
    if not meta:
        return base
    data = (meta.get("config") or {}).get("data", {})
    cap = int(data.get("max_neighbors", -1))
    return SceneWindow(int(meta["history_steps"]), int(meta["future_steps"]), float(meta.get("dt_s") or base.dt_s),
                       cap if cap >= 0 else base.max_neighbors, base.current_only, base.radius_m)


def scene_samples(tracks: RawTracks, window: SceneWindow, scene: str) -> tuple[SampleSet, float]:
    """The scene's samples as a SampleSet (no lanes), through the internal agents table; and the time predicted from."""
    rows, now = scene_rows(tracks, window, scene)
    samples = SampleSet.from_tables(agents_table(rows, window.dt_s), None, tracks.source,
                                    max_neighbors=window.max_neighbors or None)
    return samples, now


def predict_tracks(tracks: RawTracks, cfg, predictor, quiet: bool = True) -> tuple[pa.Table, np.ndarray, object, SampleSet]:
    """Predict every agent of `tracks` that is present at the last time stamp: (the predictions table, with the
    time predicted from and each step's time; global positions [S, K, T_f, 2]; the forecast; the samples)."""
    from amdcli.predict.run import predictions_for

    window = model_window(tracks, predictor.meta if predictor is not None else None)
    samples, now = scene_samples(tracks, window, tracks.source.stem)
    if not quiet:
        for note in tracks.notes:
            err_console.print(f"note: {tracks.source}: {note}", highlight=False, soft_wrap=True)
        if {str(t) for t in tracks.agent_type} & VEHICLE_TYPES:
            err_console.print("note: no map for a raw scene: vehicles are predicted with no lanes", highlight=False)
    table, fc, xy, _ = predictions_for(samples, cfg, predictor, show_progress=not quiet)
    k, t_f = fc.prob.shape[1], samples.future_steps
    future_t = now + window.dt_s * np.arange(1, t_f + 1)                     # [T_f]
    table = (table.append_column("timestamp", pa.array(np.full(len(samples) * k, now)))
                  .append_column("pred_timestamp", pa.FixedSizeListArray.from_arrays(
                      pa.array(np.tile(future_t, len(samples) * k)), t_f)))
    return table, xy, fc, samples


def run_predict_scene(scene: Path, out: Path | None, cfg, choose, fps: float | None = None, plot: bool = False,
                      quiet: bool = False) -> dict:
    """Predict every agent of a raw track file; `choose(dataset, scene)` gives the AMD predictor (None: baseline)."""
    from amdcli.predict.run import write_predictions

    started = time.perf_counter()
    scene = Path(scene)
    tracks = read_tracks(scene, fps)
    predictor = choose(tracks.dataset, None)
    table, xy, fc, samples = predict_tracks(tracks, cfg, predictor, quiet)
    name, now = table_metadata(table)["model"], float(table.column("timestamp")[0].as_py())
    out = Path(out) if out is not None else scene_out_path(scene)
    write_predictions(table, out, cfg)
    if plot:
        from amdcli.predict.scene_plot import plot_scene

        plot_scene(tracks, xy, fc.mode_prob, samples.target_agent_id, plot_path(out), name)
    k = fc.prob.shape[1]
    summary = {"model": name, "agents": len(samples), "modes": k, "future_steps": samples.future_steps,
               "timestamp": now, "seconds": time.perf_counter() - started, "out": str(out)}
    if not quiet:
        print_summary(f"amd predict -> {out}", ["model", "agents", "modes", "at (s)", "seconds"],
                      [(name, len(samples), k, f"{now:g}", summary["seconds"])])
    return summary
