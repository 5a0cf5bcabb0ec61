"""The AgentFormer label-file reader: hand-written and hypothesis-generated files, and every refusal."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from amdcli.errors import AmdInputError
from amdcli.preprocess.nuscenes_agentformer import TYPES, label_tracks, read_label_file, read_label_files

ROW = ("{f} {a} {t} -1.0 -1.0 -1.0 -1.0 -1.0 -1.0 -1.0 {w} 1.5 {l} {x} 0.9 {y} {yaw} {flag} -1.0 -1.0")


def row(f=0, a=1, t="Car", w=1.9, l=4.5, x=10.0, y=20.0, yaw=0.3, flag=0, width=20) -> str:
    text = ROW.format(f=float(f), a=float(a), t=t, w=w, l=l, x=x, y=y, yaw=yaw, flag=float(flag))
    return " ".join(text.split()[:width])


def write(tmp_path: Path, lines: list[str], name: str = "scene-0001.txt") -> Path:
    path = tmp_path / name
    path.write_text("\n".join(lines) + "\n")
    return path


def test_reads_the_used_columns(tmp_path):
    path = write(tmp_path, [row(0, 99, flag=1, x=1.5, y=-2.5, w=1.73, l=4.084), row(0, 3, "Bus", flag=1, yaw=-1.25),
                            row(1, 3, "Truck", x=11.0)])
    rows = read_label_file(path)
    assert rows.line.tolist() == [1, 2, 3]
    assert rows.values["x"].tolist() == [1.5, 10.0, 11.0]
    assert rows.values["y"].tolist() == [-2.5, 20.0, 20.0]
    assert rows.values["width"][0] == 1.73 and rows.values["length"][0] == 4.084
    assert rows.values["yaw"][1] == -1.25
    assert rows.agent_type.tolist() == ["car", "bus", "truck"]


def test_eighteen_columns_and_string_lane_token_are_accepted(tmp_path):
    short = write(tmp_path, [row(0, 1, width=18), row(1, 1, width=18)], "a.txt")
    assert len(read_label_file(short).line) == 2
    token = write(tmp_path, [row(0, 1)[: -len("-1.0 -1.0")] + "3 91da635c-b931-4517"], "b.txt")
    assert read_label_file(token).values["frame"].tolist() == [0.0]


def test_blank_lines_keep_line_numbers(tmp_path):
    path = write(tmp_path, [row(0, 1), "", "   ", row(1, 1)])
    assert read_label_file(path).line.tolist() == [1, 4]


def test_tracks_grid_targets_exclude_the_ego(tmp_path):
    path = write(tmp_path, [row(0, 99, flag=1), row(0, 2, flag=1), row(2, 2, flag=1, x=12.0), row(1, 5)])
    tracks = label_tracks(read_label_file(path), "scene-0001")
    assert tracks.agent_id.tolist() == ["2", "5", "99"]
    assert tracks.present.tolist() == [[True, False, True], [False, True, False], [True, False, False]]
    assert tracks.target.tolist() == [[True, False, True], [False, False, False], [False, False, False]]
    assert tracks.xy[0, 2].tolist() == [12.0, 20.0]
    assert np.isnan(tracks.length[0, 1]) and tracks.length[0, 0] == 4.5


@pytest.mark.parametrize("lines, message", [
    ([], "is empty"),
    ([row(0, 1), row(1, 1, width=17)], "line 2: 17 columns, expected 18 or 20"),
    ([row(0, 1), row(1, 1, width=18)], "line 2: 18 columns where line 1 has 20"),
    ([row(0, 1), row(1, 1, x="abc")], "line 2: non-numeric value 'abc' in column 13 (x)"),
    ([row(0, 1, y="nan")], "line 1: NaN/inf in column 15 (y)"),
    ([row(0, 1), row(1, 1, yaw="-inf")], "line 2: NaN/inf in column 16 (yaw)"),
    ([row(0, 1, x="1e999")], "line 1: value out of range in column 13 (x)"),
    ([row(0.5, 1)], "line 1: column 0 (frame) must be a whole number >= 0, got 0.5"),
    ([row(0, -2)], "line 1: column 1 (agent) must be a whole number >= 0, got -2"),
    ([row(0, 1, flag=2)], "line 1: column 17 (target) must be 0 or 1, got 2"),
    ([row(0, 1, t="Tram")], "line 1: unknown agent type 'Tram'"),
    ([row(0, 1), row(1, 1), row(0, 1, x=3.0)], "line 3: duplicate row for frame 0, agent 1 (first at line 1)"),
])
def test_bad_files_name_the_line(tmp_path, lines, message):
    path = write(tmp_path, lines) if lines else (tmp_path / "scene-0001.txt")
    if not lines:
        path.write_text("\n\n")
    with pytest.raises(AmdInputError) as err:
        read_label_file(path)
    assert str(err.value) == f"{path}: {message}" or str(err.value).startswith(f"{path}: {message}")


def test_binary_file_is_refused(tmp_path):
    path = tmp_path / "scene-0001.txt"
    path.write_bytes(b"\x89PNG\r\n\x1a\n\xff\xfe")
    with pytest.raises(AmdInputError, match="not a text file"):
        read_label_file(path)


# ---- property tests: generated label files ----

finite = st.floats(-1e4, 1e4, allow_nan=False, allow_infinity=False)


@st.composite
def label_files(draw):
    """A scene: unique (frame, agent) rows in random order, random types, widths 18/20, values written with repr."""
    n_agents = draw(st.integers(1, 6))
    n_frames = draw(st.integers(1, 8))
    cells = draw(st.sets(st.tuples(st.integers(0, n_frames - 1), st.sampled_from([*range(n_agents), 99])),
                         min_size=1, max_size=n_agents * n_frames))
    cells = draw(st.permutations(sorted(cells)))
    width = draw(st.sampled_from([18, 20]))
    rows = [dict(f=f, a=a, t=draw(st.sampled_from(list(TYPES))), w=draw(finite), l=draw(finite), x=draw(finite),
                 y=draw(finite), yaw=draw(finite), flag=draw(st.integers(0, 1))) for f, a in cells]
    return rows, width


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=label_files())
def test_reader_returns_what_was_written(tmp_path, data):
    rows, width = data
    path = write(tmp_path, [row(**r, width=width) for r in rows])
    got = read_label_file(path)
    for name in ("x", "y", "yaw"):
        assert got.values[name].tolist() == [float(r[name]) for r in rows]
    assert got.values["width"].tolist() == [float(r["w"]) for r in rows]
    assert got.values["length"].tolist() == [float(r["l"]) for r in rows]
    assert got.values["frame"].tolist() == [r["f"] for r in rows]
    assert got.agent_type.tolist() == [TYPES[r["t"]] for r in rows]
    tracks = label_tracks(got, "s")
    assert tracks.present.sum() == len(rows)
    assert tracks.target.sum() == sum(r["flag"] == 1 and r["a"] != 99 for r in rows)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=label_files(), where=st.integers(0, 10_000), junk=st.sampled_from(["x1", "1..2", "--3", "nan", "inf", ""]),
       col=st.sampled_from([0, 1, 10, 12, 13, 15, 16, 17]))
def test_one_bad_cell_is_reported_at_its_line(tmp_path, data, where, junk, col):
    rows, width = data
    lines = [row(**r, width=width) for r in rows]
    i = where % len(lines)
    cells = lines[i].split()
    if junk:
        cells[col] = junk
    else:
        del cells[col]  # a missing cell: a row of the wrong width
    lines[i] = " ".join(cells)
    path = write(tmp_path, lines)
    with pytest.raises(AmdInputError, match=rf": line {i + 1}: "):
        read_label_file(path)


def test_batched_read_equals_single_reads_and_names_the_file(tmp_path):
    a = write(tmp_path, [row(0, 1), row(1, 1, x=3.0)], "scene-0001.txt")
    b = write(tmp_path, [row(0, 2, width=18), "", row(0, 3, width=18, flag=1)], "scene-0002.txt")
    both = read_label_files([a, b])
    for got, path in zip(both, (a, b)):
        one = read_label_file(path)
        assert got.line.tolist() == one.line.tolist() and got.agent_type.tolist() == one.agent_type.tolist()
        assert all(got.values[k].tolist() == one.values[k].tolist() for k in one.values)
    assert both[1].line.tolist() == [1, 3]
    c = write(tmp_path, [row(0, 1), row(0, 1)], "scene-0003.txt")            # a duplicate in the third file
    with pytest.raises(AmdInputError, match=r"scene-0003.txt: line 2: duplicate row"):
        read_label_files([a, b, c])
    d = write(tmp_path, [""], "scene-0004.txt")
    with pytest.raises(AmdInputError, match=r"scene-0004.txt: is empty"):
        read_label_files([a, d])
