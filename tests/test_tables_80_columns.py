"""Every table a command prints reads at 80 columns (and when redirected): wide tables are split by
columns, numbers are never wrapped across lines nor cut with an ellipsis."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
from typer.testing import CliRunner

import amdcli.console as amd_console
from amdcli.cli import app
from amdcli.console import is_numeric, summary_tables, table_width
from amdcli.data.synthetic import write_synthetic_root
from test_evaluate import _tails, _write_preds

runner = CliRunner()
PAIR = re.compile(r"\d+\.\d{2}/\d+\.\d{2}")


@pytest.fixture(autouse=True)
def width_from_columns(monkeypatch):
    """The consoles read COLUMNS at every print (as they do when nothing fixed their width at import)."""
    for c in (amd_console.console, amd_console.err_console):
        monkeypatch.setattr(c, "_width", None)


def assert_legible(text: str, width: int = 80) -> None:
    lines = text.splitlines()
    assert all(len(line) <= width for line in lines), max(lines, key=len)
    assert "…" not in text
    for line in lines:                       # a number split over lines leaves "2.44/4." or a bare "96"
        assert not re.search(r"\d+\.\d*/\d*\.?\s*$", line.rstrip("│ ")), line


def test_numeric_cells():
    for cell in ("1", "2.50", "-", "613 (95.0%)", "2.57/5.12", "100.0", "1,234", "nan", 3, 0.5):
        assert is_numeric(cell), cell
    for cell in ("amd", "corridor/test", "runs/eth", "11ba69052ef7db53"):
        assert not is_numeric(cell), cell


def test_summary_tables_split_wide_tables_and_repeat_the_row_labels():
    columns = ["model", "horizon (s)", *[f"subset {i}" for i in range(9)]]
    rows = [[m, "4.8", *[f"{i + 0.57:.2f}/{2 * i + 1.12:.2f}" for i in range(9)]] for m in ("amd", "kalman")]
    tables = summary_tables("Table", columns, rows, keep=2, width=80)
    assert len(tables) > 1 and all(table_width(t) <= 80 for t in tables)
    assert all([c.header for c in t.columns[:2]] == ["model", "horizon (s)"] for t in tables)
    shown = [c.header for t in tables for c in t.columns[2:]]
    assert shown == columns[2:]                                  # every column once, in order
    assert tables[0].title == "Table (1/%d)" % len(tables)
    assert len(summary_tables("Table", columns[:4], rows, keep=2, width=80)) == 1


def test_evaluate_tables_at_80_columns(tmp_path):
    root = write_synthetic_root(tmp_path / "data", {"test": 20})
    rng = np.random.default_rng(0)
    paths = []
    sid = None
    for model in ("amd", "cv", "kalman"):
        off = rng.normal(0, 3, (20, 2, 2))
        path = tmp_path / f"{model}.parquet"
        sid = _write_preds(root / "test", path, off, np.full((20, 2), 0.5), model=model)
        paths.append(str(path))
    flags = {c: np.arange(20) % 3 == 0 for c in ("top_1pct", "top_2pct", "top_3pct", "top_4pct", "top_5pct",
                                                  "risk_top_1pct", "rapid_acceleration", "sharp_turn")}
    _tails(sid, root / "test" / "tails.parquet", **flags)
    res = runner.invoke(app, ["evaluate", *paths, "--data", str(root / "test"), "--out", str(tmp_path / "rep"),
                              "--set", "figures=false", "--set", "horizons_s=[2.0, 4.8]"], env={"COLUMNS": "80"})
    assert res.exit_code == 0, res.output
    assert_legible(res.output)
    assert "Table 1" in res.output and "Table 3" in res.output
    tables = json.loads((tmp_path / "rep" / "report.json").read_text())["tables"]
    cells = [str(c) for t in tables for row in t["rows"] for c in row if PAIR.fullmatch(str(c))]
    assert len(cells) > 40 and sorted(PAIR.findall(res.output)) == sorted(cells)   # every cell whole
    assert res.output.count("kalman") >= 4


def test_label_tail_and_preprocess_tables_at_80_columns(tmp_path):
    root = write_synthetic_root(tmp_path / "data", {"corridor/train": 30, "corridor/val": 20,
                                                   "corridor/test": 20, "plaza/train": 25})
    res = runner.invoke(app, ["label-tail", str(root), "--no-figures"], env={"COLUMNS": "80"})
    assert res.exit_code == 0, res.output
    assert_legible(res.output)
    assert all(name in res.output for name in ("corridor/train", "corridor/val", "corridor/test", "plaza/train"))
    assert "(1/2)" in res.output


def test_cluster_summary_fits_80_columns():
    from amdcli.cluster.report import SHOWN_TAGS

    columns = ["cluster", "n", "dist", *SHOWN_TAGS.values()]
    rows = [[c, 12345, "0.327", *["100.0"] * len(SHOWN_TAGS)] for c in range(20)]
    tables = summary_tables("amd cluster: corridor/train with runs/x/best.pt (full, epoch 2); tags in %",
                            columns, rows, width=80)
    assert all(table_width(t) <= 80 for t in tables)
    console = amd_console.Console(width=80, record=True, file=open("/dev/null", "w"))
    for t in tables:
        console.print(t)
    text = console.export_text()
    assert_legible(text)
    assert text.count("100.0") == 20 * len(SHOWN_TAGS) and "cluster" in text
