"""The parameters of `amd preprocess nuscenes`, shared by both layout readers (nuscenes_agentformer.py,
nuscenes_devkit.py) and the raster lanes."""

from __future__ import annotations

from dataclasses import dataclass

from amdcli.errors import AmdInputError

DT_S = 0.5  # nuScenes keyframes are 2 Hz


@dataclass
class NuScenesConfig:
    """Parameters of `amd preprocess nuscenes` (TOML / --set keys); docs/data-format.md justifies the defaults."""

    history_steps: int = 5          # 4 past frames + current = 2 s
    future_steps: int = 12          # 6 s
    neighbor_radius_m: float = 50.0
    max_neighbors: int = 32
    lanes: bool = True              # false: write no lanes.parquet (and need no map files)
    lane_radius_m: float = 50.0
    max_lanes: int = 16             # the most relevant segments kept per sample (lane_segments.lane_relevance)
    lane_min_reach_m: float = 20.0  # the reach corridor ahead of a slow or standing target, at least
    lane_boundary_penalty_m: float = 10.0  # drivable-area boundaries rank as if this much farther away
    nodes_per_lane: int = 10        # P
    lane_spacing_m: float = 2.0     # distance between consecutive nodes
    lane_min_length_m: float = 4.0  # shorter raster polylines are dropped as noise
    lane_touch_m: float = 1.0       # segments with nodes this close are adjacent
    lane_side_m: float = 4.0        # devkit centrelines: side-by-side neighbours (middle nodes this close)
    workers: int = 2                # processes over scenes (1 = in-process)

    def check(self) -> None:
        """Refuse out-of-range values, naming every one."""
        bad = [k for k, ok in (("history_steps", self.history_steps >= 1), ("future_steps", self.future_steps >= 1),
                               ("max_neighbors", self.max_neighbors >= 0), ("max_lanes", self.max_lanes >= 1),
                               ("nodes_per_lane", self.nodes_per_lane >= 2),
                               ("lane_spacing_m", self.lane_spacing_m > 0),
                               ("neighbor_radius_m", self.neighbor_radius_m >= 0),
                               ("lane_radius_m", self.lane_radius_m > 0), ("workers", self.workers >= 1),
                               ("lane_min_reach_m", self.lane_min_reach_m >= 0),
                               ("lane_boundary_penalty_m", self.lane_boundary_penalty_m >= 0)) if not ok]
        if bad:
            raise AmdInputError(None, f"config: {', '.join(bad)} out of range (see docs/data-format.md#nuscenes)")
