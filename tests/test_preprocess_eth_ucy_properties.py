"""Property tests (hypothesis) of the ETH/UCY reader and windowing on generated raw files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from amdcli.errors import AmdInputError
from amdcli.preprocess.eth_ucy_parse import RawTrack, read_raw_track
from amdcli.preprocess.eth_ucy_windows import social_gan_windows
from eth_ucy_reference import observed_distance, position_table, reference_windows

PATH = Path("gen.txt")


@st.composite
def scenes(draw):
    """Rows (frame, ped, x, y): frame-id gaps, pedestrians entering, leaving and missing a frame."""
    n_frames = draw(st.integers(16, 40))
    steps = draw(st.lists(st.sampled_from([10, 10, 10, 20, 70]), min_size=n_frames - 1, max_size=n_frames - 1))
    frames = np.cumsum([draw(st.integers(0, 50)) * 10] + steps)
    ids = draw(st.lists(st.integers(0, 300), min_size=1, max_size=7, unique=True))
    rng = np.random.default_rng(draw(st.integers(0, 2**31)))
    rows = []
    for k, pid in enumerate(ids):
        a = draw(st.integers(0, n_frames - 1)) if k else 0             # the first one spans the scene
        b = draw(st.integers(a, n_frames - 1)) if k else n_frames - 1
        hole = draw(st.none() | st.integers(a, b)) if b > a else None
        xy = np.round(np.cumsum(rng.normal(0, 0.5, (n_frames, 2)), axis=0), 4)
        rows += [(frames[i], pid, xy[i, 0], xy[i, 1]) for i in range(a, b + 1) if i != hole]
    order = rng.permutation(len(rows))                                 # file order need not be sorted
    return np.array(rows, np.float64)[order]


def _track(rows: np.ndarray) -> RawTrack:
    return RawTrack(frame=rows[:, 0].astype(np.int64), ped=rows[:, 1].astype(np.int64), xy=rows[:, 2:].copy(),
                    line=np.arange(1, len(rows) + 1))


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(rows=scenes(), cap=st.sampled_from([0, 1, 2, 100]), min_ped=st.sampled_from([0, 1, 2]))
def test_windows_equal_the_reference(rows, cap, min_ped):
    if len(np.unique(rows[:, 0])) < 20:
        with pytest.raises(AmdInputError, match="fewer than one window of 20"):
            social_gan_windows(_track(rows), 8, 12, min_ped, cap, PATH)
        return
    fw = social_gan_windows(_track(rows), 8, 12, min_ped, cap, PATH)
    ref = reference_windows(rows, min_ped=min_ped)
    event(f"samples: {min(len(ref), 10) // 5 * 5}+")
    keys = list(zip(fw.frames[fw.sample_window + 7].tolist(), fw.peds[fw.sample_ped].tolist()))
    assert keys == sorted(ref, key=lambda k: (k[0], k[1]))              # same samples, window then id order
    assert fw.seen_mask[fw.sample_seen].all()
    table = position_table(rows)
    for j, key in enumerate(keys):
        want = {int(p) for p in ref[key]["neighbours"]}
        nbr = fw.nbr_seen[fw.nbr_sample == j]
        got = fw.peds[fw.seen_ped[nbr]].tolist()
        assert len(got) == min(len(want), cap) and set(got) <= want and fw.n_seen[j] == len(want)
        d = [observed_distance(table, ref[key]["window"], key[1], p) for p in got]
        assert d == sorted(d)                                           # nearest first
        if got and len(want) > len(got):
            assert d[-1] <= min(observed_distance(table, ref[key]["window"], key[1], p) for p in want - set(got))
        for e, p in zip(nbr, got):                                      # masks and positions from the raw rows
            present = [(int(f), p) in table for f in ref[key]["window"]]
            assert fw.seen_mask[e].tolist() == present
            xy = [table.get((int(f), p), (0.0, 0.0)) for f in ref[key]["window"]]
            assert fw.seen_xy[e].tolist() == [list(v) for v in xy]


@st.composite
def formatted(draw):
    """A file's bytes in some accepted style, with the expected rows and their line numbers."""
    n = draw(st.integers(1, 30))
    frame = draw(st.lists(st.integers(-5, 10**6), min_size=n, max_size=n))
    ped = draw(st.lists(st.integers(0, 10**4), min_size=n, max_size=n))
    pairs = sorted(set(zip(frame, ped)))
    xy = draw(st.lists(st.tuples(st.floats(-1e4, 1e4), st.floats(-1e4, 1e4)), min_size=len(pairs), max_size=len(pairs)))
    sep = draw(st.sampled_from(["\t", " ", "   ", " \t "]))
    newline = draw(st.sampled_from(["\n", "\r\n"]))
    lines, line_of_row = [], []
    for (f, p), (x, y) in zip(pairs, xy):
        while draw(st.integers(0, 5)) == 5:
            lines.append(draw(st.sampled_from(["", " ", "\t"])))         # blank lines are skipped
        fs = draw(st.sampled_from([str(f), f"{f}.0"]))
        lines.append(draw(st.sampled_from(["", " "])) + sep.join([fs, f"{p}.0", repr(x), repr(y)]))
        line_of_row.append(len(lines))
    text = newline.join(lines) + draw(st.sampled_from(["", newline]))
    return text.encode(), np.array(pairs, np.int64).reshape(-1, 2), np.array(xy), np.array(line_of_row)


@settings(max_examples=80, deadline=None)
@given(case=formatted())
def test_reader_accepts_tabs_spaces_blank_lines(case):
    data, ids, xy, lines = case
    got = read_raw_track(PATH, data)
    np.testing.assert_array_equal(np.stack([got.frame, got.ped], 1), ids)
    np.testing.assert_array_equal(got.xy, xy)
    np.testing.assert_array_equal(got.line, lines)


@settings(max_examples=60, deadline=None)
@given(case=formatted(), bad=st.sampled_from(["abc", "nan", "inf", "1.2.3", "", "x y"]), data=st.data())
def test_reader_names_the_line_of_a_bad_value(case, bad, data):
    raw, _, _, lines = case
    text_lines = raw.decode().replace("\r\n", "\n").split("\n")
    k = data.draw(st.integers(0, len(lines) - 1))
    col = data.draw(st.integers(0, 3))
    line = lines[k]
    fields = text_lines[line - 1].split()
    fields[col] = bad
    text_lines[line - 1] = "\t".join(f for f in fields if f != "")
    with pytest.raises(AmdInputError, match=f"^{PATH}: line {line}: "):
        read_raw_track(PATH, "\n".join(text_lines).encode())
