"""Bad values inside valid files (issue 12 items 2, 3, 6, 9, 14): NaN/inf, duplicated sample ids, corrupt
Parquet content, wrong metadata, negative probabilities or scales; each one line naming the file, exit 2."""

from __future__ import annotations

import json

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from amdcli.data.schema import METADATA_KEY, read_checked, table_metadata
from amdcli.data.synthetic import write_synthetic_root
from bad_input import invoke, one_error_line, tree_digest


@pytest.fixture
def root(tmp_path):
    return write_synthetic_root(tmp_path / "data", {"train": 24, "test": 12}, lanes=True)


def _agents(root):
    return root / "test" / "agents.parquet"


def _rewrite(path, table, meta=None):
    """Write `table` back to `path` with amdcli metadata `meta` (default: the file's own)."""
    meta = table_metadata(table) if meta is None else meta
    raw = meta if isinstance(meta, bytes) else json.dumps(meta).encode()
    pq.write_table(table.replace_schema_metadata({METADATA_KEY: raw}), path)


def _set_list_value(table, column, row, step, value):
    values = [list(v) for v in table.column(column).to_pylist()]
    values[row][step] = value
    idx = table.column_names.index(column)
    return table.set_column(idx, column, pa.array(values, table.schema.field(column).type))


def _cv(root, out):
    res = invoke("predict", root / "test", "--model", "cv", "--out", out)
    assert res.exit_code == 0, res.output
    return out


@pytest.mark.parametrize("value", [float("nan"), float("inf")])
def test_non_finite_agents_are_refused_by_every_reader(root, tmp_path, value):
    pred = _cv(root, tmp_path / "cv.parquet")
    table = read_checked(_agents(root), "agents")
    _rewrite(_agents(root), _set_list_value(table, "hist_x", 4, 7, value))   # row 4: the target of sample 1
    one_error_line(invoke("predict", root / "test", "--model", "cv", "--out", tmp_path / "p.parquet"),
                   "agents.parquet", "hist_x/hist_y holds NaN or inf", "synthetic-test_000001")
    assert not (tmp_path / "p.parquet").exists()
    one_error_line(invoke("label-tail", root / "test", "--no-figures"), "agents.parquet", "NaN or inf")
    assert not (root / "test" / "tails.parquet").exists()
    table = read_checked(_agents(root), "agents")
    _rewrite(_agents(root), _set_list_value(table, "fut_y", 0, 3, value))
    one_error_line(invoke("evaluate", pred, "--data", root / "test", "--out", tmp_path / "rep"),
                   "agents.parquet", "fut_x/fut_y holds NaN or inf")
    assert not (tmp_path / "rep").exists()


@pytest.mark.parametrize("column", ["pred_x", "scale_y", "local_x"])
def test_evaluate_refuses_non_finite_predictions(root, tmp_path, column):
    pred = _cv(root, tmp_path / "cv.parquet")
    table = pq.read_table(pred)
    _rewrite(pred, _set_list_value(table, column, 5, 2, float("nan")))
    one_error_line(invoke("evaluate", pred, "--data", root / "test", "--out", tmp_path / "rep"),
                   "cv.parquet", "NaN", "synthetic-test_000005")
    assert not (tmp_path / "rep").exists()


def _with_column(table, name, values):
    return table.set_column(table.column_names.index(name), name, pa.array(values, table.schema.field(name).type))


def test_evaluate_refuses_negative_probabilities_and_scales(root, tmp_path):
    pred = _cv(root, tmp_path / "cv.parquet")
    table = pq.read_table(pred)
    k = table_metadata(table)["num_modes"]
    prob = table.column("prob").to_numpy().copy()
    if k == 1:   # one mode: a negative probability that still sums to 1 needs two modes; use -1 + 2
        prob[0] = -1.0
    else:
        prob[0], prob[1] = prob[0] + prob[1] + 0.5, -0.5
    _rewrite(pred, _with_column(table, "prob", prob))
    one_error_line(invoke("evaluate", pred, "--data", root / "test", "--out", tmp_path / "rep"),
                   "cv.parquet", "non-negative")
    scale = [[-abs(v) for v in row] for row in table.column("scale_x").to_pylist()]
    _rewrite(pred, _with_column(table, "scale_x", scale))
    one_error_line(invoke("evaluate", pred, "--data", root / "test", "--out", tmp_path / "rep"),
                   "cv.parquet", "negative scales")
    assert not (tmp_path / "rep").exists()


def test_evaluate_refuses_the_same_file_twice(root, tmp_path):
    pred = _cv(root, tmp_path / "cv.parquet")
    one_error_line(invoke("evaluate", pred, tmp_path / ".." / tmp_path.name / "cv.parquet", "--data", root / "test",
                          "--out", tmp_path / "rep"), "cv.parquet", "given twice")
    assert not (tmp_path / "rep").exists()


def test_duplicated_sample_id_is_refused(root, tmp_path):
    pred = _cv(root, tmp_path / "cv.parquet")
    table = read_checked(_agents(root), "agents")
    first = table.slice(0, 4)                                    # sample 0: target + 3 neighbours, appended again
    _rewrite(_agents(root), pa.concat_tables([table, first]))
    for args in (("predict", root / "test", "--model", "cv", "--out", tmp_path / "p.parquet"),
                 ("label-tail", root / "test", "--no-figures"),
                 ("evaluate", pred, "--data", root / "test", "--out", tmp_path / "rep")):
        one_error_line(invoke(*args), "agents.parquet", "'synthetic-test_000000' appears 2 times")
    assert not (tmp_path / "p.parquet").exists() and not (tmp_path / "rep").exists()


def test_corrupt_parquet_pages_behind_a_valid_footer(root, tmp_path):
    path = _agents(root)
    data = bytearray(path.read_bytes())
    for i in range(8, len(data) // 2):                           # scramble the first column chunks, keep the footer
        data[i] ^= 0x5A
    path.write_bytes(bytes(data))
    one_error_line(invoke("predict", root / "test", "--model", "cv", "--out", tmp_path / "p.parquet"),
                   "agents.parquet", "unreadable Parquet content")
    assert not (tmp_path / "p.parquet").exists()


@pytest.mark.parametrize("case, needle", [
    ("not json", "not valid JSON"),
    ("no history_steps", "lacks history_steps"),
    ("wrong width", "but the metadata says history_steps=6"),
    ("string version", "schema version '1' is not supported"),
])
def test_bad_metadata_is_refused(root, tmp_path, case, needle):
    path = _agents(root)
    table = pq.read_table(path)
    meta = table_metadata(table)
    if case == "not json":
        meta = b"{not json"
    elif case == "no history_steps":
        del meta["history_steps"]
    elif case == "wrong width":
        meta["history_steps"] = 6
    else:
        meta["schema_version"] = "1"
    _rewrite(path, table, meta)
    line = one_error_line(invoke("label-tail", root / "test", "--no-figures"), "agents.parquet", needle)
    assert "version 1 is not supported (this amdcli reads version 1)" not in line
    assert not (root / "test" / "tails.parquet").exists()


def test_predictions_list_width_disagreeing_with_metadata(root, tmp_path):
    pred = _cv(root, tmp_path / "cv.parquet")
    table = pq.read_table(pred)
    meta = table_metadata(table)
    meta["future_steps"] = 10
    _rewrite(pred, table, meta)
    one_error_line(invoke("evaluate", pred, "--data", root / "test", "--out", tmp_path / "rep"),
                   "cv.parquet", "future_steps=10")


def test_label_tail_on_a_manifest_without_parts(root, tmp_path):
    manifest = json.loads((root / "manifest.json").read_text())
    manifest["parts"] = {}
    (root / "manifest.json").write_text(json.dumps(manifest))
    before = tree_digest(root)
    one_error_line(invoke("label-tail", root, "--out", tmp_path / "tails"), "manifest.json", "lists no parts")
    assert not (tmp_path / "tails").exists() and tree_digest(root) == before
