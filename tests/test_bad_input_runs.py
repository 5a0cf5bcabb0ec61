"""Bad inputs of train, cluster and predict (issue 12 items 1, 4, 7, 8, 10, 12, 14): run folders that are
never left stuck, --out at data, cluster settings, predict --overwrite, missing or foreign lanes."""

from __future__ import annotations

import pickle
import shutil
import warnings

import pytest
import torch

from amdcli.data.synthetic import write_synthetic_root
from bad_input import invoke, one_error_line, tree_digest
from test_train_fixtures import TINY

SETS = [a for kv in TINY + ["epochs=1", "data.limit_train=0", "data.limit_val=0"] for a in ("--set", kv)]


@pytest.fixture
def root(tmp_path):
    return write_synthetic_root(tmp_path / "data", {"train": 80, "val": 16, "test": 12}, lanes=True)


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("run")
    root = write_synthetic_root(tmp / "data", {"train": 80, "val": 16}, lanes=True)
    res = invoke("train", root, "--out", tmp / "run", "--train-part", "train", "--quiet", *SETS)
    assert res.exit_code == 0, res.output
    return root, tmp / "run"


@pytest.mark.skipif(torch.cuda.is_available(), reason="needs a CPU-only torch")
def test_train_on_a_missing_cuda_device_writes_nothing(root, tmp_path):
    one_error_line(invoke("train", root, "--out", tmp_path / "run", "--device", "cuda:0", *SETS),
                   "--device 'cuda:0'", "CUDA is not available")
    assert not (tmp_path / "run").exists()


def test_a_train_that_fails_before_its_first_checkpoint_leaves_no_run_folder(root, tmp_path, monkeypatch):
    import amdcli.train.loop as loop
    from amdcli.train.run import run_training

    def broken(*args, **kwargs):
        raise RuntimeError("model cannot be built")

    monkeypatch.setattr(loop, "AMDModel", broken)
    with pytest.raises(RuntimeError):
        run_training(root, tmp_path / "run", overrides=TINY + ["epochs=1"], quiet=True)
    assert not (tmp_path / "run").exists()
    (tmp_path / "kept").mkdir()
    (tmp_path / "kept" / "notes.txt").write_text("mine")
    with pytest.raises(RuntimeError):
        run_training(root, tmp_path / "kept", overrides=TINY + ["epochs=1"], quiet=True)
    assert sorted(p.name for p in (tmp_path / "kept").iterdir()) == ["notes.txt"]


@pytest.mark.parametrize("where", ["root", "part"])
def test_train_out_at_a_preprocessed_folder_is_refused(root, tmp_path, where):
    out = root if where == "root" else root / "train"
    before = tree_digest(root)
    for extra in ([], ["--overwrite"]):
        one_error_line(invoke("train", root, "--out", out, "--train-part", "train", *extra, *SETS), str(out))
    assert tree_digest(root) == before


def test_missing_lanes_listed_by_the_manifest_are_refused(root, tmp_path):
    (root / "train" / "lanes.parquet").unlink()
    one_error_line(invoke("train", root, "--out", tmp_path / "run", "--train-part", "train", *SETS),
                   "train/lanes.parquet", "manifest.json lists lanes")
    assert not (tmp_path / "run").exists()


def test_lanes_of_another_part_are_refused(root, tmp_path):
    shutil.copy(root / "test" / "lanes.parquet", root / "train" / "lanes.parquet")
    one_error_line(invoke("train", root, "--out", tmp_path / "run", "--train-part", "train", *SETS),
                   "train/lanes.parquet", "another part")
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("args, needle", [
    (["--set", "tsne_samples=0"], "tsne_samples=0"),
    (["--n-clusters", "0"], "--n-clusters must be at least 1"),
    (["--n-clusters", "1000"], "fewer than the 1000 clusters"),
    (["--set", "tsne_perplexity=-1"], "tsne_perplexity"),
])
def test_cluster_settings_are_checked(trained, tmp_path, args, needle):
    root, run = trained
    one_error_line(invoke("cluster", run, "--data", root / "train", "--out", tmp_path / "c", *args), needle)
    assert not (tmp_path / "c").exists()


def test_cluster_never_replaces_the_run(trained):
    root, run = trained
    before = tree_digest(run)
    one_error_line(invoke("cluster", run, "--data", root / "train", "--out", run, "--overwrite"),
                   "choose another --out")
    assert tree_digest(run) == before


def test_predict_asks_for_overwrite_and_replaces_only_predictions(root, tmp_path):
    out = tmp_path / "cv.parquet"
    assert invoke("predict", root / "test", "--model", "cv", "--out", out).exit_code == 0
    before = out.read_bytes()
    one_error_line(invoke("predict", root / "test", "--model", "cv", "--out", out), "pass --overwrite")
    assert out.read_bytes() == before
    assert invoke("predict", root / "test", "--model", "kalman", "--out", out, "--overwrite").exit_code == 0
    agents = root / "test" / "agents.parquet"
    digest = tree_digest(root)
    one_error_line(invoke("predict", root / "test", "--model", "cv", "--out", agents, "--overwrite"),
                   "not a predictions file")
    one_error_line(invoke("predict", root / "test", "--model", "cv", "--out", root / "test"), "is a folder")
    assert tree_digest(root) == digest


def test_a_raw_pickle_checkpoint_is_one_line_without_torch_warnings(root, tmp_path):
    with open(tmp_path / "raw.pt", "wb") as f:
        pickle.dump({"format": "amdcli-checkpoint"}, f)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        one_error_line(invoke("predict", root / "test", "--checkpoint", tmp_path / "raw.pt", "--out",
                              tmp_path / "p.parquet"), "raw.pt", "not an amdcli checkpoint")
    assert not [w for w in caught if "torch" in str(w.filename)], [str(w.message) for w in caught]
