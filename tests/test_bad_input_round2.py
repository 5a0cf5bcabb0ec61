"""The second round of bad inputs (nothing overwritten, nothing written outside, ids kept as typed): each case
gives the right result or one line naming the file and the problem, exit 2, inputs intact, no partial output."""

from __future__ import annotations

import fcntl
import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from amdcli.preprocess.raw_tracks import SceneWindow, read_tracks, scene_rows
from amdcli.workspace.runs import newest_run
from bad_input import invoke, one_error_line, tree_digest


def _csv(path, rows, header="timestamp,agent_id,x,y"):
    path.write_text("\n".join([header] + [",".join(map(str, r)) for r in rows]) + "\n")
    return path


def _walkers(ids=("a", "b"), steps=8, dt=0.4, jitter=0.0, t0=0.0):
    rng = np.random.default_rng(0)
    rows = []
    for j, who in enumerate(ids):
        for i in range(steps):
            t = t0 + i * dt + (rng.uniform(-jitter, jitter) if jitter and i < steps - 1 else 0.0)
            rows.append((round(t, 4), who, round(1.2 * i * dt, 3), 3.0 * j))
    return rows


def test_a1_the_default_output_of_a_scene_is_not_replaced_unasked(tmp_path):
    scene = _csv(tmp_path / "s.csv", _walkers())
    out = tmp_path / "s.predictions.parquet"
    out.write_text("notes")
    one_error_line(invoke("predict", scene, "--model", "cv"), "s.predictions.parquet", "already exists")
    assert out.read_text() == "notes"
    res = invoke("predict", scene, "--model", "cv", "--overwrite")         # not an earlier predictions file
    one_error_line(res, "is not a predictions file")
    out.unlink()
    assert invoke("predict", scene, "--model", "cv").exit_code == 0
    assert (tmp_path / "s.predictions.config.toml").is_file()             # the config beside the output
    assert invoke("predict", scene, "--model", "cv", "--overwrite").exit_code == 0


def test_a2_the_plot_never_replaces_the_predictions_or_another_file(tmp_path):
    scene = _csv(tmp_path / "s.csv", _walkers())
    one_error_line(invoke("predict", scene, "--model", "cv", "--plot", "--out", tmp_path / "same.png"),
                   "same.png", "--plot would write its PNG")
    assert not (tmp_path / "same.png").exists()
    (tmp_path / "p.png").write_text("mine")
    one_error_line(invoke("predict", scene, "--model", "cv", "--plot", "--out", tmp_path / "p.parquet"),
                   "p.png", "already exists")
    one_error_line(invoke("predict", scene, "--model", "cv", "--plot", "--out", tmp_path / "p.parquet",
                          "--overwrite"), "p.png", "is not a PNG")
    assert (tmp_path / "p.png").read_text() == "mine" and not (tmp_path / "p.parquet").exists()


def test_a3_a_run_being_trained_is_not_trained_twice(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.toml").write_text("")
    (run / "last.pt").write_bytes(b"")
    fd = os.open(run / ".lock", os.O_RDWR | os.O_CREAT)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        os.write(fd, b"4242")
        before = tree_digest(run)
        from amdcli.data.synthetic import write_synthetic_root

        data = write_synthetic_root(tmp_path / "syn", {"train": 48})
        res = invoke("train", data, "--out", run, "--resume")
        one_error_line(res, "is being trained by another amd train", "4242")
        assert tree_digest(run) == before
    finally:
        os.close(fd)


def _root_with_part(tmp_path, name):
    root = tmp_path / "data"
    (root / "eth" / "test").mkdir(parents=True)
    (root / "eth" / "test" / "agents.parquet").write_bytes(b"")
    (root / "manifest.json").write_text(json.dumps({"schema_version": 1, "stage": "preprocess",
                                                    "dataset": "eth-ucy", "parts": {name: {"samples": 1}}}))
    return root


@pytest.mark.parametrize("name", ["../../outside/x", "/tmp/abs", "eth/../.."])
def test_b1_part_names_stay_inside_the_data_root(tmp_path, name):
    outside = tmp_path / "outside" / "x"
    outside.mkdir(parents=True)
    (outside / "agents.parquet").write_bytes(b"")
    root = _root_with_part(tmp_path, name)
    for cmd in (("info", root), ("label-tail", root)):
        one_error_line(invoke(*cmd), "manifest.json", "not a folder inside the preprocessed root")
    assert sorted(p.name for p in outside.iterdir()) == ["agents.parquet"]


def test_c1_agent_ids_are_read_as_the_text_the_file_holds(tmp_path):
    rows = [r for r in _walkers(ids=("1", "01", "001")) if r[1] != "01" or r[0] < 1.0]
    tracks = read_tracks(_csv(tmp_path / "s.csv", rows))
    assert sorted(tracks.agent_names) == ["001", "01", "1"]


def test_c2_an_unfinished_or_unlabelled_run_is_never_the_default(tmp_path):
    runs = tmp_path / "runs"
    (runs / "killed").mkdir(parents=True)
    (runs / "killed" / "last.pt").write_bytes(b"")                        # no run.json: not finished
    (runs / "killed" / "metrics.csv").write_text("epoch\n1\n")
    (runs / "nameless").mkdir()
    (runs / "nameless" / "best.pt").write_bytes(b"")
    (runs / "nameless" / "run.json").write_text("{}")                     # finished, data set unknown
    assert newest_run("eth-ucy", runs=runs) is None
    (runs / "good").mkdir()
    (runs / "good" / "best.pt").write_bytes(b"")
    (runs / "good" / "run.json").write_text(json.dumps({"dataset": "eth-ucy"}))
    assert newest_run("eth-ucy", runs=runs).path.name == "good"
    assert newest_run("nuscenes", runs=runs) is None


def test_c3_one_missing_heading_changes_no_other_agent(tmp_path):
    rows = _walkers(ids=("a", "b"))
    full = [(*r, 0.3) for r in rows]
    holed = [(*r, "" if (r[1] == "a" and i == 3) else 0.3) for i, r in enumerate(rows)]
    window = SceneWindow(8, 12, 0.4, 16)
    got = {}
    for name, data in (("full", full), ("holed", holed)):
        tracks = read_tracks(_csv(tmp_path / f"{name}.csv", data, "timestamp,agent_id,x,y,heading"))
        got[name] = (scene_rows(tracks, window, "s")[0], tracks.notes)
    a, b = got["full"][0], got["holed"][0]
    assert np.allclose(a.rotation, b.rotation) and got["full"][1] == []
    assert got["holed"][1] == ["1 rows without a heading (agents a): those steps take the direction of motion"]
    res = invoke("predict", tmp_path / "holed.csv", "--model", "cv")
    assert res.exit_code == 0 and "1 rows without a heading" in res.stderr


def test_d1_a_bad_batch_size_for_a_scene_is_one_line(tmp_path):
    scene = _csv(tmp_path / "s.csv", _walkers())
    for bad in ("0", "-5"):
        one_error_line(invoke("predict", scene, "--checkpoint", "eth-ucy-zara1", "--batch-size", bad),
                       "batch_size must be >= 1")
    assert not (tmp_path / "s.predictions.parquet").exists()


def test_d2_a_run_json_that_is_not_an_object(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    run = tmp_path / "runs" / "r"
    run.mkdir(parents=True)
    (run / "best.pt").write_bytes(b"")
    (run / "run.json").write_text("[1, 2]")
    (run / "config.toml").write_text('ablation = "full"\n')
    assert newest_run("eth-ucy", runs=tmp_path / "runs") is None
    res = invoke("info", run)
    assert res.exit_code == 0 and "no (not a JSON object)" in res.output and "Traceback" not in res.output
    one_error_line(invoke("cluster"), "no finished run")


def test_e1_timestamps_in_other_units_get_a_hint(tmp_path):
    ms = [(int(t * 1000), who, x, y) for t, who, x, y in _walkers()]
    one_error_line(invoke("predict", _csv(tmp_path / "ms.csv", ms), "--model", "cv"),
                   "ms.csv", "coarser", "look like milliseconds")
    ns = [(int(round(t * 1e9)) + 1_700_000_000_000_000_000, who, x, y) for t, who, x, y in _walkers()]
    one_error_line(invoke("predict", _csv(tmp_path / "ns.csv", ns), "--model", "cv"),
                   "ns.csv", "look like nanoseconds")


def test_e2_fps_values_and_fps_beside_timestamps(tmp_path):
    frames = [(int(round(t / 0.4)) * 10, who, x, y) for t, who, x, y in _walkers()]
    scene = _csv(tmp_path / "f.csv", frames, "frame,agent_id,x,y")
    for bad in ("inf", "-1", "0"):
        one_error_line(invoke("predict", scene, "--model", "cv", "--fps", bad), "--fps must be a positive")
    assert invoke("predict", scene, "--model", "cv", "--fps", "25").exit_code == 0
    stamped = _csv(tmp_path / "t.csv", _walkers())
    one_error_line(invoke("predict", stamped, "--model", "cv", "--fps", "25"), "t.csv", "has timestamps")


def test_e6_jittered_time_stamps_round_to_the_step(tmp_path):
    scene = _csv(tmp_path / "j.csv", _walkers(jitter=0.01))
    res = invoke("predict", scene, "--model", "cv")
    assert res.exit_code == 0, res.output
    assert "agents" in res.output and "not predicted" not in res.stderr


def test_e7_dropped_agents_are_named_with_the_reason(tmp_path):
    rows = _walkers(ids=("a", "b")) + [(0.0, "gone", 5.0, 5.0), (0.4, "gone", 5.1, 5.0)]
    rows += [(2.4, "late", 9.0, 9.0), (2.8, "late", 9.4, 9.0)]
    res = invoke("predict", _csv(tmp_path / "d.csv", rows), "--model", "cv")
    assert res.exit_code == 0, res.output
    note = [ln for ln in res.stderr.splitlines() if "not predicted" in ln]
    assert len(note) == 1 and "1 not present at the last time stamp 2.8 s (gone)" in note[0]
    assert "1 without 8 unbroken steps" in note[0] and "(late)" in note[0]


def _predictions_with_rows(tmp_path, modes_per_sample):
    """A predictions file from `amd predict --model cv`, its sample rows replaced so that each sample has the
    given mode ids."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    tmp_path.mkdir()
    scene = _csv(tmp_path / "s.csv", _walkers())
    assert invoke("predict", scene, "--model", "cv").exit_code == 0
    path = tmp_path / "s.predictions.parquet"
    t = pq.read_table(path)
    first = t.slice(0, 1)
    rows = []
    for sample, modes in enumerate(modes_per_sample):
        for m in modes:
            rows.append(first.set_column(first.schema.get_field_index("sample_id"), "sample_id",
                                         pa.array([f"s{sample}"]))
                        .set_column(first.schema.get_field_index("mode"), "mode", pa.array([m], t.schema.field("mode").type)))
    bad = pa.concat_tables(rows).replace_schema_metadata(t.schema.metadata)
    pq.write_table(bad, path)
    return path


def test_e3_mode_counts_and_ids_are_said_the_right_way_round(tmp_path):
    from amdcli.errors import AmdInputError
    from amdcli.predict.predictions_io import load_predictions

    path = _predictions_with_rows(tmp_path / "a", [range(21), range(20)])
    with pytest.raises(AmdInputError, match=r"samples have 20 to 21 mode rows \(sample s0 has 21\)"):
        load_predictions(path)
    path = _predictions_with_rows(tmp_path / "b", [range(0, 40, 2), range(0, 40, 2)])
    with pytest.raises(AmdInputError, match=r"mode ids run from 0 to 38, but 20 rows per sample need ids 0..19"):
        load_predictions(path)


def test_e4_a_full_disk_and_a_too_long_name_name_the_file_meant(tmp_path, monkeypatch):
    import pyarrow.parquet as pq

    scene = _csv(tmp_path / "s.csv", _walkers())

    def full(*args, **kwargs):
        raise OSError("Error writing bytes to file. Detail: [errno 28] No space left on device")

    monkeypatch.setattr(pq, "write_table", full)
    one_error_line(invoke("predict", scene, "--model", "cv"), "s.predictions.parquet", "cannot be written",
                   "No space left on device")
    monkeypatch.undo()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.csv"]
    long = _csv(tmp_path / ("x" * 240 + ".csv"), _walkers())
    line = one_error_line(invoke("predict", long, "--model", "cv"), "name too long")
    assert ".tmp-" not in line and "x" * 240 + ".predictions.parquet" in line


def test_e5_option_text_reaches_the_config_as_typed(tmp_path):
    scene = _csv(tmp_path / "s.csv", _walkers())
    zara1 = Path(__file__).parents[1] / "amdcli" / "zoo" / "models" / "eth-ucy-zara1.amdw"
    one_error_line(invoke("predict", scene, "--checkpoint", zara1, "--ranking", 'a" b'), "unknown ranking 'a\" b'")
