"""Bad raw data (issue 12 items 4, 13, 14): inputs that were skipped or mis-read without a word, and the
worker processes' signals; each refusal one line naming the file, exit 2, no output."""

from __future__ import annotations

import os
import shutil
import signal

import numpy as np
from PIL import Image

from amdcli.preprocess.workers import map_tasks, worker_pool
from bad_input import invoke, one_error_line
from test_preprocess_eth_ucy import split_folder
from test_preprocess_nuscenes_cli import write_agentformer


def test_a_dangling_txt_link_is_refused(tmp_path):
    raw = split_folder(tmp_path / "raw")
    os.symlink(tmp_path / "gone.txt", raw / "test" / "extra.txt")
    one_error_line(invoke("preprocess", "eth-ucy", raw, "--out", tmp_path / "out"), "extra.txt", "dangling link")
    assert not (tmp_path / "out").exists()


def test_a_folder_named_txt_is_refused(tmp_path):
    raw = split_folder(tmp_path / "raw")
    (raw / "train" / "more.txt").mkdir()
    one_error_line(invoke("preprocess", "eth-ucy", raw, "--out", tmp_path / "out"), "more.txt", "not a regular file")
    assert not (tmp_path / "out").exists()


def test_a_missing_label_val_is_refused(tmp_path):
    raw = write_agentformer(tmp_path / "raw")
    shutil.rmtree(raw / "label" / "val")
    one_error_line(invoke("preprocess", "nuscenes", raw, "--out", tmp_path / "out"), "label/val", "not found")
    assert not (tmp_path / "out").exists()


def test_a_raster_of_the_wrong_mode_is_refused(tmp_path):
    raw = write_agentformer(tmp_path / "raw")
    png = raw / "map_0.1" / "scene-0301.png"
    Image.open(png).convert("L").save(png)
    one_error_line(invoke("preprocess", "nuscenes", raw, "--out", tmp_path / "out", "--workers", "1"),
                   "scene-0301.png", "is a L image")
    assert not (tmp_path / "out").exists()


def test_a_raster_that_misses_the_agents_is_reported(tmp_path):
    raw = write_agentformer(tmp_path / "raw")
    Image.fromarray(np.zeros((12, 12, 3), np.uint8)).save(raw / "map_0.1" / "scene-0302.png")   # 4 m x 4 m
    res = invoke("preprocess", "nuscenes", raw, "--out", tmp_path / "out", "--workers", "1")
    assert res.exit_code == 0, res.output
    warn = [ln for ln in res.stderr.splitlines() if ln.startswith("warning:")]
    assert len(warn) == 1 and "1 of 2 scenes have no lane" in warn[0] and "scene-0302" in warn[0], res.stderr


def _handlers(_):
    return signal.getsignal(signal.SIGINT) == signal.SIG_IGN, signal.getsignal(signal.SIGTERM) == signal.SIG_DFL


def test_workers_leave_ctrl_c_to_the_parent(tmp_path):
    """Ctrl-C reaches the workers too; they ignore it (no worker tracebacks) and die quietly on terminate."""
    with worker_pool(2) as pool:
        assert map_tasks(_handlers, [0, 1, 2], pool, "t", quiet=True) == [(True, True)] * 3
