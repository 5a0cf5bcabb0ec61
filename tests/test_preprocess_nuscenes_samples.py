"""Shared nuScenes logic: samples (windows, masks, neighbours, target frame) and lane segments, hand-computed."""

from __future__ import annotations

import numpy as np
import pytest

from amdcli.data.frames import to_global, to_local
from amdcli.preprocess.lane_segments import (LanePool, concat_lanes, cut_segments, polylines_to_pool,
                                             lane_relevance, resample_chains, segment_pairs, select_lanes,
                                             side_pairs, target_reach)
from amdcli.data.schema import AgentRows
from amdcli.preprocess.nuscenes import NuScenesConfig, SceneTracks, concat_agents, detect_layout, scene_samples
from amdcli.errors import AmdInputError


def tracks_of(xy, present, target, yaw=None) -> SceneTracks:
    xy, present = np.asarray(xy, float), np.asarray(present, bool)
    a, f = present.shape
    return SceneTracks(scene_id=np.full(a, "scene-0001", object), frame0=np.full(a, 10),
                       agent_id=np.array([f"a{i}" for i in range(a)], object),
                       agent_type=np.array(["car"] * a, object), xy=xy,
                       yaw=np.zeros((a, f)) if yaw is None else np.asarray(yaw, float), present=present,
                       length=np.full((a, f), 4.0), width=np.full((a, f), 2.0), target=np.asarray(target, bool))


def line_track(f, x0, y0, vx, vy):
    t = np.arange(f)
    return np.stack([x0 + vx * t, y0 + vy * t], -1)


def test_windows_masks_and_target_frame():
    f = 20
    xy = np.stack([line_track(f, 0, 0, 1, 0), line_track(f, 0, 5, 1, 0), line_track(f, 0, 80, 1, 0)])
    present = np.ones((3, f), bool)
    present[1, :3] = False
    target = np.zeros((3, f), bool)
    target[0, 2] = target[0, 10] = True
    yaw = np.full((3, f), 0.25)
    rows = scene_samples(tracks_of(xy, present, target, yaw), NuScenesConfig(history_steps=5, future_steps=12))
    # two samples; at frame 2 agent 1 is absent (not a neighbour); at frame 10 it is (5 m), agent 2 is 80 m away
    assert rows.sample_id.tolist() == ["scene-0001_012_a0", "scene-0001_020_a0", "scene-0001_020_a0"]
    assert rows.is_target.tolist() == [True, True, False]
    assert rows.agent_id.tolist() == ["a0", "a0", "a1"]
    assert rows.frame.tolist() == [12, 20, 20]
    # sample at frame 2: history frames -2..2, the first two before the scene starts
    assert rows.hist_mask[0].tolist() == [False, False, True, True, True]
    assert rows.hist_xy[0, 2:, 0].tolist() == [0.0, 1.0, 2.0]
    assert rows.fut_xy[0, :, 0].tolist() == list(np.arange(3.0, 15.0))
    # sample at frame 10: future frames 11..22, the scene ends at 19
    assert rows.fut_mask[1].tolist() == [True] * 9 + [False] * 3
    assert rows.origin[1].tolist() == [10.0, 0.0] and rows.origin[2].tolist() == [10.0, 0.0]
    assert rows.rotation.tolist() == [0.25] * 3
    assert rows.hist_heading[1].tolist() == [0.25] * 5
    assert rows.hist_xy[2, :, 1].tolist() == [5.0] * 5


def test_neighbours_nearest_first_capped_and_radius():
    f = 3
    dists = [30.0, 10.0, 49.0, 51.0, 20.0]
    xy = np.stack([line_track(f, 0, 0, 1, 0)] + [line_track(f, 0, d, 1, 0) for d in dists])
    target = np.zeros((6, f), bool)
    target[0, 1] = True
    present = np.ones((6, f), bool)
    rows = scene_samples(tracks_of(xy, present, target), NuScenesConfig(neighbor_radius_m=50.0, max_neighbors=3))
    assert rows.agent_id.tolist() == ["a0", "a2", "a5", "a1"]  # 10, 20, 30 m; 49 m cut by the cap, 51 m by radius
    rows = scene_samples(tracks_of(xy, present, target), NuScenesConfig(neighbor_radius_m=50.0, max_neighbors=10))
    assert rows.agent_id.tolist() == ["a0", "a2", "a5", "a1", "a3"]


def test_neighbours_never_cross_scenes():
    xy = np.stack([line_track(3, 0, 0, 1, 0), line_track(3, 0, 1, 1, 0), line_track(3, 0, 2, 1, 0)])
    target = np.zeros((3, 3), bool)
    target[0, 1] = target[2, 1] = True
    tr = tracks_of(xy, np.ones((3, 3), bool), target)
    tr.scene_id = np.array(["scene-0001", "scene-0002", "scene-0001"], object)
    tr.frame0 = np.array([0, 5, 0])
    rows = scene_samples(tr, NuScenesConfig())
    assert rows.agent_id.tolist() == ["a0", "a2", "a2", "a0"]                  # a1 is 1 m away but elsewhere
    assert rows.sample_id.tolist() == ["scene-0001_001_a0"] * 2 + ["scene-0001_001_a2"] * 2
    assert rows.scene_id.tolist() == ["scene-0001"] * 4


def test_given_sample_tokens_are_used():
    xy = np.stack([line_track(4, 0, 0, 1, 0)])
    target = np.array([[False, True, False, False]])
    tr = tracks_of(xy, np.ones((1, 4), bool), target)
    tr.sample_token = np.array([["a", "inst_sample", "b", "c"]], object)
    assert scene_samples(tr, NuScenesConfig()).sample_id.tolist() == ["inst_sample"]


def test_concat_agents_keeps_order():
    xy = np.stack([line_track(4, 0, 0, 1, 0)])
    target = np.array([[False, True, True, False]])
    rows = scene_samples(tracks_of(xy, np.ones((1, 4), bool), target), NuScenesConfig())
    both = concat_agents([rows, rows])
    assert both.sample_id.tolist() == rows.sample_id.tolist() * 2
    assert both.hist_xy.shape == (4, 5, 2)


def test_resample_at_fixed_spacing_and_drop_short():
    xy = np.array([[0, 0], [5, 0], [5, 5.0], [100, 100], [100, 101], [0, 10], [0, 13.0]])
    chain = np.array([0, 0, 0, 1, 1, 2, 2])
    nodes, ch, kept = resample_chains(xy, chain, 2.0, 2.5)
    # chain 0 (10 m, an L): 5 steps of 2 m round the corner; chain 1 (1 m) dropped; chain 2 (3 m): 2 steps of 1.5 m
    assert kept.tolist() == [0, 2] and ch.tolist() == [0] * 6 + [1] * 3
    assert np.allclose(nodes[:6], [[0, 0], [2, 0], [4, 0], [5, 1], [5, 3], [5, 5]])
    assert np.allclose(nodes[6:], [[0, 10], [0, 11.5], [0, 13]])


def test_cut_segments_share_end_nodes():
    nodes = np.stack([np.arange(12.0), np.zeros(12)], -1)
    seg, mask, seg_chain, chained = cut_segments(nodes, np.zeros(12, int), 5)
    assert seg.shape == (3, 5, 2)  # nodes 0-4, 4-8, 8-11
    assert seg[1, 0, 0] == seg[0, 4, 0] == 4.0 and seg[2, 0, 0] == 8.0
    assert mask.sum(1).tolist() == [5, 5, 4]
    assert chained.tolist() == [[0, 1], [1, 2]] and seg_chain.tolist() == [0, 0, 0]


def test_touch_and_side_pairs():
    x = np.arange(5.0) * 2
    segs = np.stack([np.stack([x, np.zeros(5)], -1), np.stack([x + 8, np.zeros(5)], -1),
                     np.stack([x, np.full(5, 3.5)], -1), np.stack([np.full(5, 4.0), x + 20], -1)])
    mask = np.ones((4, 5), bool)
    assert segment_pairs(segs, mask, 1.0).tolist() == [[0, 1]]
    assert side_pairs(segs, mask, np.arange(4), 4.0).tolist() == [[0, 2]]  # segment 3 is perpendicular, far


def test_select_lanes_nearest_within_radius_with_sub_adjacency():
    x = np.arange(3.0)
    segs = np.stack([np.stack([x + 10 * i, np.zeros(3)], -1) for i in range(5)])     # at 0, 10, 20, 30, 40 m
    pool = LanePool(segs, np.ones((5, 3), bool), np.array(["lane_divider"] * 5, object),
                    np.array([[0, 1], [1, 2], [2, 3], [3, 4]]), np.zeros(5, np.int64))
    lanes = select_lanes(pool, np.array(["s0", "s1"], object), np.array([[21.0, 0.0], [1.0, 100.0]]), 15.0, 2)
    # s0: segments 2 (0 m) and 1 (9 m); 3 is at 9 m too but the cap keeps the first two; s1: none within 15 m
    assert lanes.sample_id.tolist() == ["s0", "s0"]
    assert lanes.lane_index.tolist() == [0, 1]
    assert lanes.node_xy[:, 0, 0].tolist() == [20.0, 10.0]
    assert lanes.adj_offsets.tolist() == [0, 1, 2] and lanes.adj_values.tolist() == [1, 0]
    both = concat_lanes([lanes, lanes])
    assert both.adj_offsets.tolist() == [0, 1, 2, 3, 4] and both.adj_values.tolist() == [1, 0, 1, 0]


def _short_segments(starts, types=None):
    """Segments of 3 nodes 1 m apart along +x, starting at each (x, y) of `starts`."""
    starts = np.asarray(starts, float)
    segs = starts[:, None] + np.stack([np.arange(3.0), np.zeros(3)], -1)[None]         # [G, 3, 2]
    types = np.array(types or ["lane_divider"] * len(starts), object)
    return LanePool(segs, np.ones((len(starts), 3), bool), types, np.zeros((0, 2), np.int64),
                    np.arange(len(starts)))


def test_lane_relevance_is_the_distance_to_the_reach_corridor():
    # target at (0, 0) heading +x with a 30 m reach; segments ahead at 20 m, behind at -22 m (nodes -22..-20),
    # beside at y = 4, and ahead beyond the reach at 40 m (10 m past it)
    pool = _short_segments([[20, 0], [-22, 0], [0, 4], [40, 0]])
    d = lane_relevance(pool, np.zeros((1, 2)), np.zeros(1), np.array([30.0]), 5.0)
    np.testing.assert_allclose(d[0], [0.0, 20.0, 4.0, 10.0])
    # the same scene seen by a target heading -x (pi): ahead and behind swap
    d = lane_relevance(pool, np.zeros((1, 2)), np.array([np.pi]), np.array([30.0]), 5.0)
    np.testing.assert_allclose(d[0], [20.0, 0.0, 4.0, 40.0], atol=1e-9)


def test_select_lanes_drops_a_lane_behind_before_one_ahead():
    # one lane 15 m behind, one 15 m ahead, both 15 m from the target: with one lane allowed the one ahead stays
    pool = _short_segments([[-17, 0], [15, 0]])
    lanes = select_lanes(pool, np.array(["s"], object), np.zeros((1, 2)), 50.0, 1, np.zeros(1), np.array([30.0]))
    assert lanes.node_xy[:, 0, 0].tolist() == [15.0]
    # by plain distance (no heading) the nearer node wins: the lane behind ends at -15 m, the one ahead starts at 15 m
    plain = select_lanes(pool, np.array(["s"], object), np.zeros((1, 2)), 50.0, 2)
    assert plain.node_xy[:, 0, 0].tolist() == [-17.0, 15.0]


def test_select_lanes_ranks_boundaries_after_lanes():
    # a boundary right beside the target and a divider 6 m to its side: with a 10 m penalty the divider comes first
    pool = _short_segments([[0, 1], [0, 6]], ["drivable_boundary", "lane_divider"])
    lanes = select_lanes(pool, np.array(["s"], object), np.zeros((1, 2)), 50.0, 2, np.zeros(1), np.array([20.0]),
                         10.0)
    assert lanes.lane_type.tolist() == ["lane_divider", "drivable_boundary"]


def test_target_reach_from_the_last_step():
    hist = np.array([[[0, 0], [5, 0]], [[0, 0], [0.5, 0]], [[0, 0], [0, 0]]], float)   # 10, 1, 0 m/s at dt 0.5
    mask = np.array([[True, True], [True, True], [False, True]])
    rows = AgentRows(sample_id=np.zeros(3, object), scene_id=np.zeros(3, object), frame=np.zeros(3, np.int64),
                     agent_id=np.zeros(3, object), is_target=np.ones(3, bool), agent_type=np.zeros(3, object),
                     hist_xy=hist, hist_mask=mask, fut_xy=np.zeros((3, 1, 2)), fut_mask=np.ones((3, 1), bool),
                     origin=hist[:, -1], rotation=np.zeros(3))
    np.testing.assert_allclose(target_reach(rows, 0.5, 6.0, 20.0), [60.0, 20.0, 20.0])


def test_polylines_to_pool_types_follow_kept_chains():
    xy = np.array([[0, 0], [1, 0.0], [0, 5], [30, 5.0]])
    pool = polylines_to_pool(xy, np.array([0, 0, 1, 1]), np.array(["road_divider", "lane_divider"], object), 2.0, 10, 4.0)
    assert pool.lane_type.tolist() == ["lane_divider", "lane_divider"] and pool.chain.tolist() == [1, 1]
    assert pool.pairs.tolist() == [[0, 1]]


def test_detect_layout(tmp_path):
    (tmp_path / "a" / "label" / "train").mkdir(parents=True)
    (tmp_path / "b" / "v1.0-mini").mkdir(parents=True)
    (tmp_path / "c").mkdir()
    assert detect_layout(tmp_path / "a") == "agentformer"
    assert detect_layout(tmp_path / "b") == "devkit"
    with pytest.raises(AmdInputError, match="unknown nuScenes layout"):
        detect_layout(tmp_path / "c")
    with pytest.raises(AmdInputError, match="no such folder"):
        detect_layout(tmp_path / "d")


def test_round_trip_on_real_rows(nuscenes_pred_raw):
    """global -> target frame -> global is exact to 1e-5 m on real rows; masks agree with the raw file."""
    from amdcli.preprocess.nuscenes_agentformer import label_tracks, read_label_file

    path = nuscenes_pred_raw / "label" / "train" / "scene-0301.txt"
    rows = scene_samples(label_tracks(read_label_file(path), "scene-0301"), NuScenesConfig())
    pts = np.concatenate([rows.hist_xy, rows.fut_xy], 1)                            # [R, T, 2]
    local = to_local(pts, rows.origin[:, None], rows.rotation[:, None])
    back = to_global(local, rows.origin[:, None], rows.rotation[:, None])
    assert np.abs(back - pts).max() < 1e-5
    t = rows.is_target
    assert np.abs(local[t, 4]).max() < 1e-9                                          # target at the origin now
    raw = np.loadtxt(path, usecols=(0, 1, 13, 15))
    present = {(int(f), int(a)): (x, y) for f, a, x, y in raw}
    for r in np.flatnonzero(t)[:25]:
        frames = rows.frame[r] + np.arange(-4, 13)
        mask = np.r_[rows.hist_mask[r], rows.fut_mask[r]]
        assert mask.tolist() == [(int(f), int(rows.agent_id[r])) in present for f in frames]
        for k in np.flatnonzero(mask):
            assert tuple(pts[r, k]) == present[(int(frames[k]), int(rows.agent_id[r]))]
