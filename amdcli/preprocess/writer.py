"""Write a preprocessed folder: parts of agents/lanes tables plus manifest.json, atomically, with a summary."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from amdcli.atomic import atomic_output_dir, write_parquet
from amdcli.config import save_config
from amdcli.console import err_console, print_summary
from amdcli.data.manifest import AGENTS, LANES, write_manifest
from amdcli.data.schema import AgentRows, LaneRows, agents_table, lanes_table
from amdcli.errors import AmdInputError


@dataclass
class Part:
    """One part of the output, e.g. name "eth/test" or "val"."""

    name: str
    agents: AgentRows
    lanes: LaneRows | None = None


def report_laneless(part: Part, source: Path) -> int:
    """Warn (one line on stderr) about scenes none of whose targets got a lane, e.g. from a raster of the
    wrong size or agents outside it; returns the number of such scenes."""
    t = part.agents.is_target
    scene, sid = part.agents.scene_id[t].astype(str), part.agents.sample_id[t].astype(str)
    has_lane = np.isin(sid, part.lanes.sample_id.astype(str))
    scenes, inv = np.unique(scene, return_inverse=True)
    empty = np.bincount(inv, weights=has_lane, minlength=len(scenes)) == 0   # [scenes] no target has a lane
    if empty.any():
        err_console.print(f"warning: {source}: part '{part.name}': {int(empty.sum())} of {len(scenes)} scenes have "
                          f"no lane near any target (first {scenes[empty][0]}; a map of the wrong size, or agents "
                          f"outside it?); {int((~has_lane).sum())} of {len(sid)} samples have no lanes",
                          highlight=False, soft_wrap=True, markup=False)
    return int(empty.sum())


def write_preprocessed(out: Path, parts: Iterable[Part], *, dataset: str, source: Path, layout: str,
                       params: dict, dt_s: float, config: Any = None, overwrite: bool = False,
                       quiet: bool = False) -> dict:
    """Write every part under a temporary folder, then the manifest and the resolved `config` (as
    config.toml); rename onto `out` at the end.

    `parts` may be a generator, so adapters can stream one part at a time. Returns the manifest's parts.
    """
    counts: dict[str, dict] = {}
    with atomic_output_dir(out, overwrite, stage="preprocess", inputs=[source]) as tmp:
        for part in parts:
            n_samples = int(part.agents.is_target.sum())
            if n_samples == 0:
                raise AmdInputError(source, f"part '{part.name}' has no samples (every scene shorter than one window?)")
            write_parquet(agents_table(part.agents, dt_s), tmp / part.name / AGENTS)
            counts[part.name] = {"samples": n_samples, "agent_rows": int(len(part.agents.sample_id))}
            if part.lanes is not None:
                write_parquet(lanes_table(part.lanes), tmp / part.name / LANES)
                counts[part.name]["lane_rows"] = int(len(part.lanes.sample_id))
                report_laneless(part, source)
        if not counts:
            raise AmdInputError(source, "no parts found to preprocess")
        write_manifest(tmp, dataset, source, layout, params, counts)
        if config is not None:
            save_config(config, tmp / "config.toml")
    if not quiet:
        rows = [(name, c["samples"], c["agent_rows"], c.get("lane_rows", "-")) for name, c in counts.items()]
        print_summary(f"amd preprocess {dataset} -> {out}", ["part", "samples", "agent rows", "lane rows"], rows)
    return counts
