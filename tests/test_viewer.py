"""cases.html of `amd evaluate` (amdcli/evaluate/viewer.py): the worst and tail cases, their numbers as the
predictions hold them, sorted worst first, and the page's own script drawing them (run under node where present)."""

from __future__ import annotations

import json
import re
import shutil
import subprocess

import numpy as np
import pytest
from typer.testing import CliRunner

from amdcli.cli import app
from amdcli.data.synthetic import write_synthetic_root
from amdcli.evaluate.viewer import write_viewer
from amdcli.predict.predictions_io import load_predictions
from test_evaluate import _tails, _write_preds

S = 20


def _cases(html: str) -> dict:
    return json.loads(re.search(r'<script id="cases" type="application/json">(.*?)</script>', html, re.S).group(1))


@pytest.fixture
def report(tmp_path):
    root = write_synthetic_root(tmp_path / "data", {"test": S}, lanes=True)
    # sample i: modes i/4 and i/2 m off the truth, so sample 19 is the worst
    off = np.arange(S, dtype=float)[:, None, None] * np.array([[0.25, 0.0], [0.5, 0.0]])   # [S, 2, 2]
    sid = _write_preds(root / "test", tmp_path / "p.parquet", off, np.full((S, 2), 0.5))
    top = np.zeros(S, bool)
    top[[3, 17]] = True
    _tails(sid, root / "test" / "tails.parquet", top_5pct=top, top_1pct=np.isin(np.arange(S), [17]))
    res = CliRunner().invoke(app, ["evaluate", str(tmp_path / "p.parquet"), "--data", str(root / "test"), "--out",
                                   str(tmp_path / "rep"), "--set", "viewer_cases=4"])
    assert res.exit_code == 0, res.output
    assert "cases.html to look through the cases" in res.output
    return tmp_path


def test_cases_are_the_worst_and_the_tail_sorted_worst_first(report):
    html = (report / "rep" / "cases.html").read_text()
    (name, cases), = _cases(html)["models"].items()
    assert name == "two on test"
    fde = [c["min_fde"] for c in cases]
    assert fde == sorted(fde, reverse=True) and cases[0]["kind"] == "among the worst"
    # every synthetic sample is a frame of one target agent: the worst is its worst frame (19), then the tail
    # cases (17, 3), worst first
    ids = [c["sample_id"] for c in cases]
    pred = load_predictions(report / "p.parquet")
    order = list(pred.sample_id)
    assert [order.index(i) for i in ids] == [19, 17, 3]
    assert [c["kind"] for c in cases] == ["among the worst", "a tail case", "a tail case"]
    assert [c["tier"] for c in cases] == ["", "Top 1%", "Top 5%"]
    first = order.index(ids[0])
    np.testing.assert_allclose(cases[0]["modes"], pred.local[first], atol=0.005)
    np.testing.assert_allclose(cases[0]["min_fde"], 19 * 0.25, atol=0.01)
    assert "cases.html" in (report / "rep" / "report.md").read_text()


def test_no_viewer_when_asked_for_none(tmp_path):
    root = write_synthetic_root(tmp_path / "data", {"test": 6})
    _write_preds(root / "test", tmp_path / "p.parquet", np.zeros((6, 1, 2)), np.ones((6, 1)))
    res = CliRunner().invoke(app, ["evaluate", str(tmp_path / "p.parquet"), "--data", str(root / "test"), "--out",
                                   str(tmp_path / "rep"), "--set", "viewer_cases=0"])
    assert res.exit_code == 0, res.output
    assert not (tmp_path / "rep" / "cases.html").exists()


def test_text_in_the_cases_cannot_end_the_script(tmp_path):
    case = {"sample_id": "</script><b>x", "lanes": [], "nbrs": [], "hist": [[0, 0]], "fut": [[1, 0]],
            "modes": [[[1, 0]]], "prob": [1.0]}
    html = write_viewer(tmp_path / "cases.html", "a <title>", {"m": [case]}).read_text()
    assert html.count("</script>") == 2 and _cases(html)["models"]["m"][0]["sample_id"] == "</script><b>x"
    assert "a &lt;title>" in html


@pytest.mark.skipif(shutil.which("node") is None, reason="node is not installed (the page's script runs in it)")
def test_the_pages_script_draws_every_mode(report):
    html = str(report / "rep" / "cases.html")
    script = r"""
const fs = require("fs");
const html = fs.readFileSync(process.argv[1], "utf8");
const json = html.match(/<script id="cases" type="application\/json">([\s\S]*?)<\/script>/)[1];
const code = html.match(/<script>\n([\s\S]*?)<\/script>/)[1];
global.document = {getElementById: id => (id === "cases" ? {textContent: json} : null)};
const {DATA, svgFor} = new Function(code + "\nreturn {DATA, svgFor};")();
const c = Object.values(DATA.models)[0][0];
process.stdout.write(svgFor(c));
"""
    svg = subprocess.run(["node", "-e", script, html], capture_output=True, text=True, check=True).stdout
    assert svg.startswith("<svg") and svg.count('class="mode"') == 2 and svg.count('class="fut"') == 1
    assert svg.count('class="lane"') >= 1
