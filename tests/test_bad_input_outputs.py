"""Bad --out folders (issue 12 items 1, 5, 11): no stage deletes or overwrites its own inputs, --overwrite
replaces only an earlier output of the same stage, OS errors are one line, interrupted runs leave nothing."""

from __future__ import annotations

import os
import signal
import subprocess

import numpy as np
import pytest

from amdcli.atomic import atomic_output_dir
from amdcli.data.synthetic import write_synthetic_root
from bad_input import invoke, one_error_line, tree_digest
from test_preprocess_eth_ucy import split_folder


@pytest.fixture
def raw(tmp_path):
    split_folder(tmp_path / "raw")
    return tmp_path / "raw"


@pytest.mark.parametrize("where", ["itself", "parent"])
def test_preprocess_never_replaces_its_raw_data(raw, where):
    out = raw if where == "itself" else raw.parent
    before = tree_digest(raw)
    for extra in ([], ["--overwrite"]):
        one_error_line(invoke("preprocess", "eth-ucy", raw, "--out", out, *extra), str(out), "choose another --out")
    assert tree_digest(raw) == before


def test_preprocess_raw_kept_at_the_default_out(raw, tmp_path, monkeypatch):
    """The worst path of the issue: raw data kept at the default --out; following the hint must not delete it."""
    import inspect

    from amdcli.commands.preprocess_eth_ucy import eth_ucy

    default = inspect.signature(eth_ucy).parameters["out"].default      # e.g. data/eth-ucy
    (tmp_path / default).parent.mkdir(parents=True)
    raw.rename(tmp_path / default)
    monkeypatch.chdir(tmp_path)
    before = tree_digest(tmp_path / default)
    line = one_error_line(invoke("preprocess", "eth-ucy", default), str(default))
    assert "pass --overwrite" not in line
    one_error_line(invoke("preprocess", "eth-ucy", default, "--overwrite"), str(default))
    assert tree_digest(tmp_path / default) == before


def test_overwrite_replaces_only_an_earlier_output_of_the_same_stage(raw, tmp_path):
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("mine")
    one_error_line(invoke("preprocess", "eth-ucy", raw, "--out", foreign, "--overwrite"), "not an `amd preprocess`")
    assert (foreign / "notes.txt").read_text() == "mine"
    out = tmp_path / "out"
    assert invoke("preprocess", "eth-ucy", raw, "--out", out).exit_code == 0
    res = invoke("preprocess", "eth-ucy", raw, "--out", out, "--overwrite", "--set", "max_neighbors=4")
    assert res.exit_code == 0, res.output


@pytest.fixture
def root(tmp_path):
    return write_synthetic_root(tmp_path / "data", {"train": 24, "test": 12}, lanes=True)


def _cv(root, out):
    res = invoke("predict", root / "test", "--model", "cv", "--out", out)
    assert res.exit_code == 0, res.output
    return out


@pytest.mark.parametrize("where", ["part", "root"])
def test_evaluate_never_replaces_the_preprocessed_data(root, tmp_path, where):
    pred = _cv(root, tmp_path / "cv.parquet")
    out = root / "test" if where == "part" else root
    before = tree_digest(root)
    one_error_line(invoke("evaluate", pred, "--data", root / "test", "--out", out, "--overwrite",
                          "--set", "figures=false"), str(out), "choose another --out")
    assert tree_digest(root) == before


def test_evaluate_never_replaces_a_predictions_folder(root, tmp_path):
    pred = _cv(root, tmp_path / "preds" / "cv.parquet")
    one_error_line(invoke("evaluate", pred, "--data", root / "test", "--out", tmp_path / "preds", "--overwrite",
                          "--set", "figures=false"), "a folder above the input")
    assert pred.is_file()


def test_label_tail_out_never_replaces_its_input(root):
    before = tree_digest(root)
    one_error_line(invoke("label-tail", root, "--out", root, "--overwrite", "--no-figures"), "choose another --out")
    assert tree_digest(root) == before


def test_os_errors_are_one_line(raw, root, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    one_error_line(invoke("preprocess", "eth-ucy", raw, "--out", blocker / "out"), str(blocker))
    one_error_line(invoke("predict", root / "test", "--model", "cv", "--out", blocker / "p.parquet"), str(blocker))
    assert blocker.read_text() == "x"


def test_os_error_message_names_the_file():
    from amdcli.commands.common import os_error_message

    assert os_error_message(PermissionError(13, "Permission denied", "/x/y")) == "/x/y: Permission denied"


def _dead_pid() -> int:
    proc = subprocess.Popen(["true"])
    proc.wait()
    return proc.pid


def test_stale_temp_folders_of_dead_processes_are_swept(raw, tmp_path):
    stale = tmp_path / f".out.tmp-{_dead_pid()}"
    stale.mkdir()
    (stale / "agents.parquet").write_bytes(b"partial")
    old = tmp_path / f".out.old-{_dead_pid()}"
    old.mkdir()
    live = tmp_path / f".out.tmp-{os.getppid()}"   # a live process's folder is left alone
    live.mkdir()
    assert invoke("preprocess", "eth-ucy", raw, "--out", tmp_path / "out").exit_code == 0
    assert not stale.exists() and not old.exists() and live.is_dir()


def test_sigterm_is_handled_like_ctrl_c(tmp_path):
    out = tmp_path / "out"
    handler = signal.getsignal(signal.SIGTERM)
    with pytest.raises(KeyboardInterrupt):
        with atomic_output_dir(out, stage="preprocess") as tmp:
            (tmp / "part.parquet").write_bytes(np.zeros(10).tobytes())
            os.kill(os.getpid(), signal.SIGTERM)
    assert list(tmp_path.iterdir()) == [] and signal.getsignal(signal.SIGTERM) is handler


def test_demo_never_replaces_its_data_or_a_foreign_folder(raw, tmp_path):
    before = tree_digest(raw)
    one_error_line(invoke("demo", "--data", raw, "--out", raw.parent, "--overwrite"), "a folder above the input")
    assert tree_digest(raw) == before
    one_error_line(invoke("demo", "--out", raw.parent, "--overwrite"), "not an `amd demo` output")
    assert tree_digest(raw) == before
