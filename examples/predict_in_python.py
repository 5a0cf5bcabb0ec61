"""Predict a table of tracks from Python with a shipped model (amdcli.api), as a planner or notebook would.

    .venv/bin/python examples/predict_in_python.py [TRACKS.csv|parquet] [--model eth-ucy-all]

Without a file, two pedestrians walking past each other are made up here. Prints the end of each agent's first-ranked
path and writes nothing.
"""

from __future__ import annotations

import argparse

import numpy as np
import pyarrow as pa

import amdcli.api as amd


def example_tracks() -> pa.Table:
    """Two walkers, 3.6 s at 2.5 Hz: one along +x, one along -x 2 m beside it."""
    t = np.arange(10) * 0.4
    return pa.table({"timestamp": np.r_[t, t], "agent_id": ["anna"] * 10 + ["ben"] * 10,
                     "x": np.r_[1.3 * t, 6.0 - 1.1 * t], "y": np.r_[np.zeros(10), np.full(10, 2.0)]})


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("tracks", nargs="?", default=None, help="a CSV or Parquet track file (default: made up here)")
    ap.add_argument("--model", default="eth-ucy-all", help="a shipped model (`amd models`), a run folder or cv")
    args = ap.parse_args(argv)
    predictor = amd.load(args.model)
    table = predictor.predict(args.tracks if args.tracks else example_tracks())
    first = table.filter(pa.compute.equal(table.column("mode"), 0))       # mode 0: the first of the ranking
    for row in first.select(["agent_id", "agent_type", "timestamp", "pred_timestamp", "pred_x", "pred_y",
                             "prob"]).to_pylist():
        print(f"{row['agent_id']} ({row['agent_type']}), seen at {row['timestamp']:g} s: at "
              f"{row['pred_timestamp'][-1]:g} s near ({row['pred_x'][-1]:.2f}, {row['pred_y'][-1]:.2f}) m, "
              f"first of {table.num_rows // first.num_rows} modes (model probability {row['prob']:.2f})")

if __name__ == "__main__":
    main()
