"""report.html of `amd evaluate` (amdcli/evaluate/viewer.py): the worst and tail cases of every model, each with
every model that predicted it, their numbers as the predictions hold them, the tables; and the page opened in a
real headless browser (Chromium; .ci/run installs it and sets AMD_REQUIRE_BROWSER=1), its script drawing them."""

from __future__ import annotations

import json
import os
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
BROWSER = shutil.which("chromium") or shutil.which("chromium-browser")


def _data(html: str) -> dict:
    return json.loads(re.search(r'<script id="data" type="application/json">(.*?)</script>', html, re.S).group(1))


@pytest.fixture
def report(tmp_path):
    root = write_synthetic_root(tmp_path / "data", {"test": S}, lanes=True)
    # model "two": sample i has modes i/4 and i/2 m off the truth (sample 19 is its worst); model "flat": 1 m off
    off = np.arange(S, dtype=float)[:, None, None] * np.array([[0.25, 0.0], [0.5, 0.0]])   # [S, 2, 2]
    sid = _write_preds(root / "test", tmp_path / "two.parquet", off, np.full((S, 2), 0.5))
    _write_preds(root / "test", tmp_path / "flat.parquet", np.ones((S, 1, 2)), np.ones((S, 1)), model="flat")
    top = np.zeros(S, bool)
    top[[3, 17]] = True
    _tails(sid, root / "test" / "tails.parquet", top_5pct=top, top_1pct=np.isin(np.arange(S), [17]),
           sharp_turn=np.isin(np.arange(S), [3]))
    res = CliRunner().invoke(app, ["evaluate", str(tmp_path / "two.parquet"), str(tmp_path / "flat.parquet"),
                                   "--data", str(root / "test"), "--out", str(tmp_path / "rep"),
                                   "--set", "viewer_cases=4"])
    assert res.exit_code == 0, res.output
    assert "report.html" in res.output
    return tmp_path


def test_cases_hold_every_model_and_the_tail(report):
    data = _data((report / "rep" / "report.html").read_text())
    assert data["models"] == ["two", "flat"]
    order = list(load_predictions(report / "two.parquet").sample_id)
    cases = {order.index(c["sample_id"]): c for c in data["cases"]}
    # every synthetic sample is a frame of one target agent: each model's worst is its worst frame (two: 19; flat,
    # equal everywhere: the first, 0), then the tail cases 17 and 3
    assert set(cases) == {19, 17, 3, 0}
    assert cases[19]["why"][0] == "among the worst of two" and "a tail case of two" in cases[17]["why"]
    assert (cases[17]["tier"], cases[3]["tier"], cases[19]["tier"]) == ("Top 1%", "Top 5%", "")
    assert cases[3]["tags"] == ["sharp_turn"] and cases[19]["tags"] == []
    assert "among the worst in sharp_turn of two" in cases[3]["why"]          # each subset's worst cases too
    pred = load_predictions(report / "two.parquet")
    np.testing.assert_allclose(cases[19]["by_model"]["two"]["modes"], pred.local[19], atol=0.005)
    assert cases[19]["by_model"]["two"]["min_fde"] == pytest.approx(19 * 0.25, abs=0.01)
    assert cases[19]["by_model"]["flat"]["min_fde"] == pytest.approx(np.sqrt(2), abs=0.01)   # the other model too
    assert any(t["title"].startswith("Table") for t in data["tables"])
    assert "report.html" in (report / "rep" / "report.md").read_text()


def test_no_viewer_when_asked_for_none(tmp_path):
    root = write_synthetic_root(tmp_path / "data", {"test": 6})
    _write_preds(root / "test", tmp_path / "p.parquet", np.zeros((6, 1, 2)), np.ones((6, 1)))
    res = CliRunner().invoke(app, ["evaluate", str(tmp_path / "p.parquet"), "--data", str(root / "test"), "--out",
                                   str(tmp_path / "rep"), "--set", "viewer_cases=0"])
    assert res.exit_code == 0, res.output
    assert not (tmp_path / "rep" / "report.html").exists()


def test_text_in_the_data_cannot_end_the_script(tmp_path):
    case = {"sample_id": "</script><b>x", "lanes": [], "nbrs": [], "hist": [[0, 0]], "fut": [[1, 0]], "tags": [],
            "by_model": {"m": {"modes": [[[1, 0]]], "prob": [1.0], "min_ade": 0, "min_fde": 0}}}
    html = write_viewer(tmp_path / "report.html", "a <title>", ["m"], [case], []).read_text()
    assert html.count("</script>") == 2 and _data(html)["cases"][0]["sample_id"] == "</script><b>x"
    assert "a &lt;title>" in html


@pytest.mark.skipif(BROWSER is None and not os.environ.get("AMD_REQUIRE_BROWSER"),
                    reason="no Chromium here (.ci/run installs it)")
def test_the_page_draws_in_a_headless_browser(report, tmp_path):
    assert BROWSER, "AMD_REQUIRE_BROWSER is set but chromium is not installed"
    page = (report / "rep" / "report.html").as_uri()
    flags = [BROWSER, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars", "--window-size=1200,700",
             "--enable-logging=stderr", "--v=0"]
    dom = subprocess.run([*flags, "--dump-dom", page], capture_output=True, text=True, timeout=120)
    assert "Uncaught" not in dom.stderr, dom.stderr[-2000:]                 # the script ran without an error
    panels = re.findall(r'<div class="panel">.*?</svg>', dom.stdout, re.S)
    assert len(panels) == 2                                                  # both models, side by side
    assert panels[0].count('class="mode"') == 2 and panels[1].count('class="mode"') == 1
    assert dom.stdout.count('class="case"') == len(_data((report / "rep" / "report.html").read_text())["cases"])
    shot = tmp_path / "shot.png"
    subprocess.run([*flags, f"--screenshot={shot}", page], capture_output=True, timeout=120, check=True)
    import matplotlib.image as mpimg

    pixels = mpimg.imread(shot)[..., :3]                                     # [H, W, 3] in 0..1
    red = (pixels[..., 0] > 0.7) & (pixels[..., 1] < 0.3) & (pixels[..., 2] < 0.3)
    green = (pixels[..., 1] > 0.5) & (pixels[..., 0] < 0.3) & (pixels[..., 2] < 0.3)
    assert red.sum() > 50 and green.sum() > 20                               # the modes and the truth are drawn
