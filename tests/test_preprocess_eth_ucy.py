"""`amd preprocess eth-ucy` on hand-made files: the windowing by hand, the layout, every bad input, the example."""

from __future__ import annotations

import json

import numpy as np
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from amdcli.cli import app
from amdcli.data.manifest import part_dirs
from amdcli.data.samples import SampleSet
from amdcli.data.schema import fixed_to_numpy, string_column
from amdcli.preprocess.example import write_example
from eth_ucy_reference import load_rows, reference_windows

runner = CliRunner()


def _write(path, rows, sep="\t"):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("".join(sep.join(str(v) for v in r) + "\n" for r in rows))
    return path


def hand_scene(n_frames=20):
    """Peds 1 and 2 span every frame; 3 leaves after frame index 4; 4 arrives at frame index 15."""
    rows = []
    for i in range(n_frames):
        f = 10 * i
        rows.append((f, 1.0, round(0.4 * i, 6), 0.0))                  # +x at 1 m/s
        rows.append((f, 2.0, 5.0, round(2.0 + 0.4 * i, 6)))           # +y at 1 m/s
        if i <= 4:
            rows.append((f, 3.0, 1.0, -1.0))
        if i >= 15:
            rows.append((f, 4.0, -3.0, 0.5))
    return rows


def split_folder(root, name="s", scene_rows=None, sep="\t"):
    """A one-split layout: test = the hand scene, train/val = one copy each."""
    scene_rows = scene_rows or hand_scene()
    for subset in ("train", "val", "test"):
        _write(root / name / subset / f"scene_{subset}.txt", scene_rows, sep)
    return root / name


def run(*args):
    return runner.invoke(app, ["preprocess", "eth-ucy", *map(str, args)])


def test_hand_computed_window(tmp_path):
    raw = split_folder(tmp_path / "raw", sep=" ")                       # space-separated is accepted too
    res = run(raw, "--out", tmp_path / "out")
    assert res.exit_code == 0, res.output
    t = pq.read_table(tmp_path / "out" / "s" / "test" / "agents.parquet")
    sid, agent = string_column(t, "sample_id"), string_column(t, "agent_id")
    assert sid.tolist() == ["s/test/scene_test/70/1"] * 4 + ["s/test/scene_test/70/2"] * 4
    # neighbours nearest first at their last observed frame: ped 3 at frame index 4, ped 2 now, ped 4 never
    assert agent.tolist() == ["1", "3", "2", "4", "2", "1", "3", "4"]
    assert t.column("is_target").to_pylist() == [True, False, False, False] * 2
    assert t.column("frame").to_pylist() == [70] * 8
    hm, fm = fixed_to_numpy(t.column("hist_mask"), 8, bool), fixed_to_numpy(t.column("fut_mask"), 12, bool)
    assert hm[[0, 2, 4, 5]].all() and fm[[0, 2, 4, 5]].all()
    np.testing.assert_array_equal(hm[1], np.arange(8) <= 4)
    assert not fm[1].any() and not hm[3].any()
    np.testing.assert_array_equal(fm[3], np.arange(8, 20) >= 15)
    hx, hy = fixed_to_numpy(t.column("hist_x"), 8), fixed_to_numpy(t.column("hist_y"), 8)
    np.testing.assert_allclose(hx[0], 0.4 * np.arange(8))
    np.testing.assert_allclose(hy[4], 2 + 0.4 * np.arange(8))
    assert hx[1, 5:].tolist() == [0.0] * 3                             # invalid steps hold 0
    np.testing.assert_allclose(t.column("origin_x").to_numpy(), [2.8] * 4 + [5.0] * 4)
    np.testing.assert_allclose(t.column("origin_y").to_numpy(), [0.0] * 4 + [4.8] * 4)
    np.testing.assert_allclose(t.column("rotation").to_numpy(), [0.0] * 4 + [np.pi / 2] * 4)
    assert t.column("length").null_count == t.num_rows and set(string_column(t, "agent_type")) == {"pedestrian"}
    ds = SampleSet.from_part(tmp_path / "out" / "s" / "test")
    np.testing.assert_allclose(ds.arrays["target_fut"][0, :, 0], 0.4 * np.arange(1, 13), atol=1e-5)
    np.testing.assert_allclose(ds.arrays["target_fut"][1, :, 0], 0.4 * np.arange(1, 13), atol=1e-5)  # +y is ahead
    manifest = json.loads((tmp_path / "out" / "manifest.json").read_text())
    assert manifest["dataset"] == "eth-ucy" and manifest["source"]["layout"] == "social-gan-split"
    assert manifest["parts"]["s/train"] == {"samples": 2, "agent_rows": 8}
    assert manifest["params"]["dt_s"] == 0.4 and manifest["params"]["window_frames"] == 20
    assert "max_neighbors = 16" in (tmp_path / "out" / "config.toml").read_text()


def test_min_ped_and_neighbour_cap(tmp_path):
    rows = [r for r in hand_scene(21) if not (r[1] == 2.0 and r[0] == 200)]  # window 2 (frames 10..200): ped 1 alone
    raw = split_folder(tmp_path / "raw", scene_rows=rows)
    assert run(raw, "--out", tmp_path / "a").exit_code == 0
    assert len(SampleSet.from_part(tmp_path / "a" / "s" / "test")) == 2       # window 2 dropped (1 ped)
    res = run(raw, "--out", tmp_path / "b", "--set", "min_ped=0", "--set", "max_neighbors=1")
    assert res.exit_code == 0, res.output
    t = pq.read_table(tmp_path / "b" / "s" / "test" / "agents.parquet")
    assert string_column(t, "sample_id").tolist() == ["s/test/scene_test/70/1"] * 2 + ["s/test/scene_test/70/2"] * 2 \
        + ["s/test/scene_test/80/1"] * 2
    assert string_column(t, "agent_id").tolist() == ["1", "3", "2", "1", "1", "3"]


def test_layouts_and_counts_match_reference(tmp_path):
    """The multi-split layout; Social-STGCNN's raw/ folder (no test/) is skipped; counts equal the reference."""
    raw = tmp_path / "raw"
    write_example(raw, seed=3)
    _write(raw / "raw" / "all_data" / "x.txt", hand_scene())
    _write(raw / "raw" / "train" / "x.txt", hand_scene())
    res = run(raw, "--out", tmp_path / "out", "--workers", "1")
    assert res.exit_code == 0, res.output
    parts = part_dirs(tmp_path / "out")
    assert set(parts) == {f"{s}/{p}" for s in ("plaza", "corridor") for p in ("train", "val", "test")}
    manifest = json.loads((tmp_path / "out" / "manifest.json").read_text())
    for name, d in parts.items():
        expected = sum(len(reference_windows(load_rows(f))) for f in sorted((raw / name).glob("*.txt")))
        assert manifest["parts"][name]["samples"] == expected == len(SampleSet.from_part(d))


def test_workers_give_the_same_tables(tmp_path):
    """The worker pool (distinct files windowed on 2 processes, largest first) changes nothing in the output."""
    raw = write_example(tmp_path / "raw")
    for w in ("1", "2"):
        assert run(raw, "--out", tmp_path / w, "--workers", w).exit_code == 0
    parts = part_dirs(tmp_path / "1")
    assert set(parts) == set(part_dirs(tmp_path / "2")) and len(parts) == 6
    for name in parts:
        assert pq.read_table(tmp_path / "1" / name / "agents.parquet").equals(
            pq.read_table(tmp_path / "2" / name / "agents.parquet")), name


def test_example_data_is_varied_and_preprocesses(tmp_path):
    raw = write_example(tmp_path / "raw")
    assert run(raw, "--out", tmp_path / "out").exit_code == 0
    ds = SampleSet.from_part(tmp_path / "out" / "plaza" / "train")
    assert 200 <= len(ds) <= 2000
    track = np.concatenate([ds.arrays["target_hist"], ds.arrays["target_fut"]], axis=1).astype(np.float64)
    speed = np.linalg.norm(np.diff(track, axis=1), axis=-1) / 0.4                      # [S, 19]
    assert (speed.min(axis=1) < 0.2).mean() > 0.05                     # stops (and people standing)
    assert ((speed.max(axis=1) - speed.min(axis=1)) > 0.8).mean() > 0.1  # speed changes
    heading = np.arctan2(np.diff(track, axis=1)[..., 1], np.diff(track, axis=1)[..., 0])
    turn = np.abs(np.angle(np.exp(1j * (heading[:, -1] - heading[:, 7]))))
    assert (turn[speed.min(axis=1) > 0.3] > np.pi / 4).mean() > 0.05   # turns
    assert ds.arrays["nbr_mask"].any(axis=1).mean() > 0.9              # groups and crowds: neighbours
    assert 0.2 < ds.arrays["nbr_hist_mask"][ds.arrays["nbr_mask"]].mean() < 0.99  # who come and go
    again = write_example(tmp_path / "raw2")
    assert (again / "plaza" / "test" / "plaza.txt").read_bytes() == (raw / "plaza" / "test" / "plaza.txt").read_bytes()


def _corrupt(raw, text, name="scene_test.txt"):
    (raw / "test" / name).write_text(text)


GOOD = "".join(f"{f}\t{p}.0\t{f / 10}\t1.5\n" for f in range(0, 200, 10) for p in (1, 2))


@pytest.mark.parametrize("text, problem", [
    (GOOD + "200\t1.0\t2.0\n", "line 41: expected 4 columns (frame ped x y), got 3"),
    (GOOD.replace("\n", "\n\n", 1) + "\n200 1 abc 2\n", "line 43: non-numeric value 'abc'"),  # blank lines count
    (GOOD + "200\t1\tnan\t2\n", "line 41: NaN or infinite value"),
    (GOOD + "200\t1\t1.0\t-inf\n", "line 41: NaN or infinite value"),
    (GOOD + "10\t2.0\t7.0\t7.0\n", "line 41: duplicate row for frame 10, pedestrian 2 (first at line 4)"),
    (GOOD + "205.5\t1\t1.0\t1.0\n", "line 41: frame and pedestrian ids must be integers"),
    ("".join(f"{f}\t1\t0\t0\n" for f in range(0, 190, 10)), "has 19 annotated frames, fewer than one window of 20"),
    ("", "has no rows"),
])
def test_bad_rows_exit_2_naming_file_and_line(tmp_path, text, problem):
    raw = split_folder(tmp_path / "raw")
    _corrupt(raw, text)
    res = run(raw, "--out", tmp_path / "out")
    assert res.exit_code == 2, res.output
    assert res.stderr.count("\n") == 1 and res.stderr.startswith("error: ")
    assert f"{raw / 'test' / 'scene_test.txt'}: {problem}" in res.stderr, res.stderr
    assert not (tmp_path / "out").exists() and list(tmp_path.iterdir()) == [tmp_path / "raw"]


def test_bad_layouts_exit_2(tmp_path):
    res = run(tmp_path / "missing", "--out", tmp_path / "out")
    assert res.exit_code == 2 and f"{tmp_path / 'missing'}: no such folder" in res.stderr
    (tmp_path / "junk" / "foo").mkdir(parents=True)
    _write(tmp_path / "junk" / "foo" / "a.txt", hand_scene())
    res = run(tmp_path / "junk", "--out", tmp_path / "out")
    assert res.exit_code == 2 and "unknown layout: no split folders found" in res.stderr, res.stderr
    raw = split_folder(tmp_path / "raw", name="eth")
    (raw / "val" / "scene_val.txt").unlink()
    res = run(raw, "--out", tmp_path / "out")
    assert res.exit_code == 2 and f"{raw / 'val'}: no *.txt files" in res.stderr, res.stderr
    (raw / "val").rmdir()
    res = run(tmp_path / "raw", "--out", tmp_path / "out")             # a known split name missing val/
    assert res.exit_code == 2 and "split 'eth' has no val/ folder" in res.stderr, res.stderr
    res = run(tmp_path / "raw", "--out", tmp_path / "out", "--set", "history_steps=1")
    assert res.exit_code == 2 and "history_steps must be at least 2" in res.stderr
    assert res.stderr.count("\n") == 1 and not (tmp_path / "out").exists()


def test_existing_out_needs_overwrite(tmp_path):
    raw = split_folder(tmp_path / "raw")
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    res = run(raw, "--out", out, "--overwrite")        # not an earlier preprocess output: never replaced
    assert res.exit_code == 2 and "is not an `amd preprocess` output" in res.stderr
    assert (out / "keep.txt").read_text() == "mine"
    (out / "keep.txt").unlink()
    assert run(raw, "--out", out).exit_code == 0       # an empty folder may be used
    res = run(raw, "--out", out)
    assert res.exit_code == 2 and "output folder already exists; pass --overwrite" in res.stderr
    _corrupt(raw, GOOD + "x\n")
    assert run(raw, "--out", out, "--overwrite").exit_code == 2 and (out / "manifest.json").exists()  # kept on failure
    split_folder(tmp_path / "raw")
    res = run(raw, "--out", out, "--overwrite")
    assert res.exit_code == 0, res.output
    assert (out / "s" / "test" / "agents.parquet").is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out", "raw"]   # no temporary folders left
