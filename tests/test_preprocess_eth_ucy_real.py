"""`amd preprocess eth-ucy` on the real ETH/UCY files, checked against the independent reference in the test."""

from __future__ import annotations

import hashlib
import json

import numpy as np
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from amdcli.cli import app
from amdcli.data.frames import to_global, to_local
from amdcli.data.schema import fixed_to_numpy, string_column
from amdcli.preprocess.eth_ucy import EthUcyConfig, discover_parts, window_files
from conftest import real_data
from eth_ucy_reference import load_rows, observed_distance, position_table, reference_windows

# a small real tree: test = every file of eth/test (the whole part), train/val = a crowded and a quiet scene
TREE = {"test": [("eth", "test", None)],
        "train": [("eth", "val", "students003_val.txt"), ("eth", "train", "uni_examples_train.txt")],
        "val": [("zara1", "test", "crowds_zara01.txt")]}


@pytest.fixture(scope="module")
def real_run(tmp_path_factory):
    src = real_data("eth_ucy")
    root = tmp_path_factory.mktemp("eth_ucy_real")
    files = {}
    for subset, picks in TREE.items():
        (root / "real" / subset).mkdir(parents=True)
        for split, sub, name in picks:
            for f in sorted((src / split / sub).glob(name or "*.txt")):
                (root / "real" / subset / f.name).symlink_to(f)
                files[f"real/{subset}/{f.stem}"] = f
    res = CliRunner().invoke(app, ["preprocess", "eth-ucy", str(root / "real"), "--out", str(root / "out")])
    assert res.exit_code == 0, res.output
    tables = {s: pq.read_table(root / "out" / "real" / s / "agents.parquet") for s in TREE}
    return root, files, tables


def _rows_by_sample(table):
    sid = string_column(table, "sample_id")
    return sid, np.flatnonzero(table.column("is_target").to_numpy())


def test_counts_and_neighbours_match_reference(real_run):
    root, files, tables = real_run
    manifest = json.loads((root / "out" / "manifest.json").read_text())
    for subset, table in tables.items():
        sid, starts = _rows_by_sample(table)
        agent = string_column(table, "agent_id")
        ends = np.r_[starts[1:], len(sid)]
        expected = 0
        for key, path in files.items():
            if not key.startswith(f"real/{subset}/"):
                continue
            ref = reference_windows(load_rows(path))
            expected += len(ref)
            ours = {tuple(map(int, s.rsplit("/", 2)[1:])): (a, b) for s, a, b in zip(sid[starts], starts, ends)
                    if s.startswith(key + "/")}
            assert set(ours) == set(ref), key
            table_xy = position_table(load_rows(path))
            for k, (a, b) in ours.items():
                got = {int(x) for x in agent[a + 1:b]}
                want = {int(p) for p in ref[k]["neighbours"]}
                if len(want) <= 16:
                    assert got == want, (key, k)
                else:  # the 16 nearest at their last observed frame
                    assert len(got) == 16 and got <= want, (key, k)
                    d = {p: observed_distance(table_xy, ref[k]["window"], k[1], p) for p in want}
                    assert max(d[p] for p in got) <= min(d[p] for p in want - got) + 1e-9, (key, k)
        assert manifest["parts"][f"real/{subset}"]["samples"] == expected == len(starts)
    assert manifest["parts"]["real/test"]["samples"] == 181          # eth/test (biwi_eth), Social-GAN's count


def test_masks_and_positions_agree_with_raw_rows(real_run):
    _, files, tables = real_run
    for subset, table in tables.items():
        sid = string_column(table, "sample_id")
        agent = string_column(table, "agent_id").astype(int)
        scene = string_column(table, "scene_id")
        frame = table.column("frame").to_numpy()
        mask = np.concatenate([fixed_to_numpy(table.column("hist_mask"), 8, bool),
                               fixed_to_numpy(table.column("fut_mask"), 12, bool)], 1)
        x = np.concatenate([fixed_to_numpy(table.column("hist_x"), 8), fixed_to_numpy(table.column("fut_x"), 12)], 1)
        y = np.concatenate([fixed_to_numpy(table.column("hist_y"), 8), fixed_to_numpy(table.column("fut_y"), 12)], 1)
        rng = np.random.default_rng(0)
        for stem in np.unique(scene):
            raw = load_rows(files[f"real/{subset}/{stem}"])
            table_xy = position_table(raw)
            frames = np.unique(raw[:, 0]).astype(int)
            rows = np.flatnonzero(scene == stem)
            rows = rows if len(rows) <= 3000 else np.sort(rng.choice(rows, 3000, replace=False))
            for r in rows:
                i = np.searchsorted(frames, frame[r])
                window = frames[i - 7:i + 13]
                assert sid[r].endswith(f"/{frame[r]}/{sid[r].rsplit('/', 1)[1]}")
                present = [(int(f), agent[r]) in table_xy for f in window]
                assert mask[r].tolist() == present, (sid[r], agent[r])
                raw_xy = np.array([table_xy.get((int(f), agent[r]), (0.0, 0.0)) for f in window])
                np.testing.assert_array_equal(np.stack([x[r], y[r]], -1), raw_xy)


def test_target_frame_round_trip_on_real_rows(real_run):
    _, _, tables = real_run
    for table in tables.values():
        origin = np.stack([table.column("origin_x").to_numpy(), table.column("origin_y").to_numpy()], -1)
        rot = table.column("rotation").to_numpy()
        for t_steps, prefix in ((8, "hist"), (12, "fut")):
            xy = np.stack([fixed_to_numpy(table.column(f"{prefix}_x"), t_steps),
                           fixed_to_numpy(table.column(f"{prefix}_y"), t_steps)], -1)
            local = to_local(xy, origin[:, None], rot[:, None])
            back = to_global(local, origin[:, None], rot[:, None])
            assert np.abs(back - xy).max() < 1e-5
        # the target's current position is the origin; its last movement points along +x
        tgt = table.column("is_target").to_numpy()
        hist = np.stack([fixed_to_numpy(table.column("hist_x"), 8), fixed_to_numpy(table.column("hist_y"), 8)], -1)[tgt]
        local = to_local(hist, origin[tgt][:, None], rot[tgt][:, None])
        assert np.abs(local[:, -1]).max() < 1e-9
        step = np.diff(local, axis=1)
        moving = np.hypot(step[..., 0], step[..., 1]) > 0.05
        last = 6 - np.argmax(moving[:, ::-1], axis=1)
        s = step[np.arange(len(step)), last][moving.any(axis=1)]
        assert (s[:, 0] > 0).all() and np.abs(s[:, 1]).max() < 1e-9


def test_every_real_part_count_matches_reference():
    """All 15 parts of the full data set: the library's windows against the reference, per distinct file."""
    layout, parts = discover_parts(real_data("eth_ucy"))
    assert layout == "social-gan" and len(parts) == 15
    windows = window_files([p for files in parts.values() for p in files], EthUcyConfig(workers=1), quiet=True)
    ref = {}
    for name, files in parts.items():
        want = 0
        for p in files:
            h = hashlib.sha1(p.read_bytes()).hexdigest()
            if h not in ref:
                ref[h] = len(reference_windows(load_rows(p)))
            want += ref[h]
        assert sum(len(windows[p].sample_seen) for p in files) == want, name
    assert len({id(w) for w in windows.values()}) == len(ref) == 22     # each distinct content windowed once
