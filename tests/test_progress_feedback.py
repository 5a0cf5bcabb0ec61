"""No silent waits: every long command shows a bar or a spinner from its start, through each phase
(loading, padding, pseudo-labels, validation, k-means, t-SNE, writing); the train bar keeps its step
count and ETA at 80 columns."""

from __future__ import annotations

import io
import re
import time

import pytest
from rich.console import Console
from rich.progress import Progress
from typer.testing import CliRunner

import amdcli.console as amd_console
from amdcli.cli import app
from amdcli.data.synthetic import write_synthetic_root
from amdcli.train.live import LiveProgress
from test_train_fixtures import TINY

runner = CliRunner()


@pytest.fixture
def shown(monkeypatch):
    """[(seconds since the fixture started, description)] of every bar / spinner line added."""
    events: list[tuple[float, str]] = []
    t0 = time.perf_counter()
    add = Progress.add_task

    def record(self, description, *args, **kwargs):
        if kwargs.get("visible", True):
            events.append((time.perf_counter() - t0, str(description)))
        return add(self, description, *args, **kwargs)

    monkeypatch.setattr(Progress, "add_task", record)
    return events


def _names(events):
    return [d for _, d in events]


def _in_order(names, *wanted):
    """Each `wanted` prefix appears, in this order, among `names`."""
    i = 0
    for w in wanted:
        while i < len(names) and not names[i].startswith(w):
            i += 1
        assert i < len(names), (w, names)
        i += 1


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("progress")
    root = write_synthetic_root(tmp / "data", {"train": 160, "val": 64})
    return root, tmp


def test_train_start_up_epochs_and_validation_show_progress(run, shown):
    root, tmp = run
    res = runner.invoke(app, ["train", str(root), "--out", str(tmp / "run"),
                              *[a for kv in TINY + ["epochs=1"] for a in ("--set", kv)]])
    assert res.exit_code == 0, res.output
    names = _names(shown)
    # the full model's first pseudo-labels come from the first clustering (after epoch 1), no start-up encoding
    _in_order(names, "starting", "loading and padding", "run", "epoch 1/1", "clustering / validating")
    assert not any("initial pseudo-labels" in n for n in names)
    assert shown[0][0] < 2.0                       # the first line within the command's first seconds


def test_static_labels_show_their_start_up_encoding(run, shown):
    root, tmp = run
    res = runner.invoke(app, ["train", str(root), "--out", str(tmp / "run-noic"), "--ablation", "noIC",
                              *[a for kv in TINY + ["epochs=1"] for a in ("--set", kv)]])
    assert res.exit_code == 0, res.output
    _in_order(_names(shown), "starting", "loading and padding", "initial pseudo-labels", "run", "epoch 1/1")


def test_cluster_shows_every_phase(run, shown):
    root, tmp = run
    if not (tmp / "run" / "best.pt").exists():
        pytest.skip("needs the run of the train test")
    res = runner.invoke(app, ["cluster", str(tmp / "run"), "--data", str(root), "--out", str(tmp / "clusters"),
                              "--set", "tsne_samples=40"])
    assert res.exit_code == 0, res.output
    _in_order(_names(shown), "starting", "loading", "loading and padding", "encoding", "k-means", "t-SNE",
              "drawing tsne.png")
    quiet = runner.invoke(app, ["cluster", str(tmp / "run"), "--data", str(root), "--out", str(tmp / "c2"),
                                "--set", "tsne_samples=40", "--quiet"])
    assert quiet.exit_code == 0, quiet.output


def test_predict_shows_loading_then_predicting(run, shown):
    root, tmp = run
    if not (tmp / "run" / "best.pt").exists():
        pytest.skip("needs the run of the train test")
    res = runner.invoke(app, ["predict", str(root / "val"), "--checkpoint", str(tmp / "run" / "best.pt"),
                              "--out", str(tmp / "p.parquet")])
    assert res.exit_code == 0, res.output
    _in_order(_names(shown), "loading", "predict")


def test_label_tail_shows_loading_labelling_writing(tmp_path, shown):
    root = write_synthetic_root(tmp_path / "data", {"a/train": 30, "a/test": 20})
    res = runner.invoke(app, ["label-tail", str(root)])
    assert res.exit_code == 0, res.output
    _in_order(_names(shown), "loading", "label-tail", "writing")
    shown.clear()
    res = runner.invoke(app, ["label-tail", str(root), "--out", str(tmp_path / "t")])
    assert res.exit_code == 0


def test_train_bar_keeps_count_and_eta_at_80_columns(monkeypatch):
    buf = io.StringIO()
    narrow = Console(file=buf, width=80)
    monkeypatch.setattr(amd_console, "err_console", narrow)
    live = LiveProgress(epochs=30, total_steps=12000, done_steps=3456)
    live.start_epoch(11, 400, 122)
    live.step(123, 1234.0, {"total": 8.92, "target": 0.74, "reg": 1.99, "cls": 3.0, "moco": 4.18, "dcl": 5.1})
    narrow.print(live.bar.make_tasks_table(live.bar.tasks))
    lines = buf.getvalue().splitlines()
    assert len(lines) == 2 and all(len(line) <= 80 for line in lines)
    assert "3457/12000" in lines[0] and "123/400" in lines[1] and "epoch 12/30" in lines[1]
    assert all(re.search(r"\d:\d\d:\d\d \S:\S\S:\S\S", line) for line in lines)    # elapsed and ETA whole


def test_without_a_terminal_progress_is_a_line_every_few_seconds():
    """stderr that is no terminal (nohup, a log file, CI): each visible task prints what, how far, the rate and
    the time left at most every log_every_s; a step of unknown length its time so far; nothing once stopped."""
    out = io.StringIO()
    quiet_console = Console(file=out, force_terminal=False, width=120)
    bar = amd_console.LoggedProgress(console=quiet_console, log_every_s=0.1)
    with bar:
        task = bar.add_task("predict", total=200, info="")
        bar.add_task("k-means", total=None, info="")
        bar.add_task("hidden", total=10, visible=False, info="")
        bar.advance(task, 100)
        time.sleep(0.45)
    lines = [ln for ln in out.getvalue().splitlines() if ln.strip() and ":" in ln]
    work = [ln for ln in lines if ln.startswith("predict: 100/200 (50 %)")]
    assert 2 <= len(work) <= 6 and re.search(r"/s, \d+ s left$", work[0]), lines
    assert any(re.fullmatch(r"k-means: \d+ s so far", ln) for ln in lines) and not any("hidden" in ln for ln in lines)
    n = len(out.getvalue())
    time.sleep(0.3)
    assert len(out.getvalue()) == n                                         # the heartbeat ended with the bar
    on_terminal = io.StringIO()
    with amd_console.LoggedProgress(console=Console(file=on_terminal, force_terminal=True), log_every_s=0.05) as b:
        b.add_task("predict", total=2, info="")
        time.sleep(0.2)
    assert "s left" not in on_terminal.getvalue()                          # a terminal gets the bar instead


def test_a_resumed_task_logs_the_rate_of_this_run_alone():
    """A task added part-way (a resumed training) counts only the steps done since: 100 of 200 done on resume,
    10 more in about 0.3 s is some 30/s and several seconds left, not 110/0.3 s and no time left."""
    out = io.StringIO()
    bar = amd_console.LoggedProgress(console=Console(file=out, force_terminal=False, width=120), log_every_s=0.1)
    with bar:
        task = bar.add_task("run", total=200, completed=100, info="")
        bar.advance(task, 10)
        time.sleep(0.35)
    rates = [float(m.group(1)) for m in re.finditer(r"run: 110/200 \(55 %\), ([\d.]+)/s, (\d+) s left", out.getvalue())]
    assert rates and all(r < 110 for r in rates), out.getvalue()
    assert amd_console.progress_line(bar.tasks[0], 0) != amd_console.progress_line(bar.tasks[0], 100)
