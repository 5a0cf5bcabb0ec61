"""Unit tests of the training plumbing: schedule, sharding, part selection, RNG capture, checkpoint files,
metrics.csv, pseudo-label matching and history, config checks."""

from __future__ import annotations

import math
import random

import numpy as np
import pyarrow.parquet as pq
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from amdcli.config import to_dict
from amdcli.data.schema import read_checked
from amdcli.data.synthetic import write_synthetic_root
from amdcli.errors import AmdInputError
from amdcli.artifact.checkpoint import (architecture_mismatch, capture_rng, read_checkpoint, restore_rng,
                                     save_checkpoint)
from amdcli.train.config import TABLE8_OPTIONS, TrainConfig, resolve_train_config
from amdcli.train.distributed import DistInfo, epoch_permutation, shard_indices
from amdcli.train.metrics_log import read_metrics, write_metrics
from amdcli.train.parts import HOLDOUT_MODULUS, holdout_scenes, select_parts
from amdcli.data.ids import positions as match_ids
from amdcli.train.pseudo_labels import write_label_history
from amdcli.train.schedule import warmup_cosine


def test_schedule_warms_up_then_decays_to_the_floor():
    f = warmup_cosine(total_steps=10, warmup_steps=3, min_lr_ratio=0.1)
    assert [f(s) for s in range(3)] == [0.25, 0.5, 0.75]
    assert f(3) == 1.0 and f(10) == pytest.approx(0.1)
    assert f(3 + 7 / 2) == pytest.approx(0.1 + 0.9 * 0.5)      # half way through the cosine
    values = [f(s) for s in range(3, 11)]
    assert values == sorted(values, reverse=True)


@settings(max_examples=50, deadline=None)
@given(n=st.integers(1, 300), world=st.integers(1, 4), seed=st.integers(0, 10), epoch=st.integers(0, 5))
def test_shards_are_disjoint_equal_and_deterministic(n, world, seed, epoch):
    shards = [shard_indices(n, seed, epoch, DistInfo(r, world)) for r in range(world)]
    assert len({len(s) for s in shards}) == 1 and len(shards[0]) == n // world
    joined = np.concatenate(shards)
    assert len(np.unique(joined)) == len(joined) and ((joined >= 0) & (joined < n)).all()
    assert all(np.array_equal(s, shard_indices(n, seed, epoch, DistInfo(r, world))) for r, s in enumerate(shards))


def test_epochs_shuffle_differently():
    assert not np.array_equal(epoch_permutation(100, 0, 0), epoch_permutation(100, 0, 1))
    assert sorted(epoch_permutation(100, 0, 3)) == list(range(100))


def test_part_selection(tmp_path):
    two = write_synthetic_root(tmp_path / "two", {"a/train": 8, "a/val": 8, "b/train": 8, "b/test": 8})
    with pytest.raises(AmdInputError, match="choose one with --train-part"):
        select_parts(two)
    p = select_parts(two, "a/train")
    assert (p.train_name, p.val_name) == ("a/train", "a/val")
    p = select_parts(two / "b" / "train")                      # a part folder: itself, no b/val sibling
    assert (p.train_name, p.val_name) == ("b/train", None)
    assert select_parts(two, "b/train", "a/val").val_name == "a/val"
    with pytest.raises(AmdInputError, match="no part 'c/train'"):
        select_parts(two, "c/train")
    flat = write_synthetic_root(tmp_path / "flat", {"train": 8, "val": 8, "test": 8})
    p = select_parts(flat)
    assert (p.train_name, p.val_name) == ("train", "val")
    assert select_parts(flat, val_part="none").val_dir is None


def _as_dataset(root, dataset: str, scenes: int | None = None):
    """Relabel a synthetic root as `dataset`; with `scenes`, spread its train samples over that many scenes."""
    import json

    import pyarrow as pa
    import pyarrow.parquet as pq

    manifest = json.loads((root / "manifest.json").read_text())
    (root / "manifest.json").write_text(json.dumps({**manifest, "dataset": dataset}))
    if scenes:
        path = root / "train" / "agents.parquet"
        table = pq.read_table(path)
        sid = table.column("sample_id").to_numpy(zero_copy_only=False)
        codes = np.unique(sid, return_inverse=True)[1] % scenes
        col = pa.array([f"scene-{c:04d}" for c in codes], pa.string())
        pq.write_table(table.set_column(table.schema.get_field_index("scene_id"), "scene_id", col), path)
    return root


def test_holdout_scenes_are_a_deterministic_tenth_by_scene():
    scenes = np.array([f"scene-{i:04d}" for i in range(1000)])
    held = holdout_scenes(np.repeat(scenes, 3))                  # 3 samples per scene: whole scenes held out
    assert held.reshape(-1, 3).all(1).sum() == held.reshape(-1, 3).any(1).sum()
    assert 0.07 < held.mean() < 0.13
    import zlib
    assert held[0] == (zlib.crc32(b"scene-0000") % HOLDOUT_MODULUS == 0)


def test_nuscenes_validates_on_a_scene_holdout_of_train_never_on_val(tmp_path):
    from amdcli.train.config import DataConfig
    from amdcli.train.run_folder import load_sets

    root = _as_dataset(write_synthetic_root(tmp_path / "nus", {"train": 200, "val": 16}), "nuscenes", scenes=40)
    p = select_parts(root)
    assert (p.train_name, p.val_name, p.holdout) == ("train", "train:holdout", True)
    train, val = load_sets(p, DataConfig())
    assert len(train) + len(val) == 200 and len(val) > 0
    assert not set(train.scene_id) & set(val.scene_id)          # disjoint at the scene level
    assert select_parts(root, val_part="val").val_name == "val"   # asked for by name, it is used
    # the devkit layout's prediction-challenge validation split comes first where it exists
    dev = _as_dataset(write_synthetic_root(tmp_path / "dev", {"train": 8, "train_val": 8, "val": 8}), "nuscenes")
    assert select_parts(dev).val_name == "train_val"
    # other data sets keep their sibling val part
    assert select_parts(_as_dataset(write_synthetic_root(tmp_path / "eth", {"train": 8, "val": 8}),
                                    "eth-ucy")).val_name == "val"


def test_named_scene_holdout_validates_on_unseen_scenes(tmp_path):
    from amdcli.train.config import DataConfig
    from amdcli.train.run_folder import load_sets

    root = _as_dataset(write_synthetic_root(tmp_path / "eth", {"train": 120, "val": 8}), "eth-ucy", scenes=6)
    p = select_parts(root, "train", "holdout:scene-0001,scene-0004")
    assert (p.val_name, p.holdout, p.held_out) == ("train:holdout:scene-0001,scene-0004", True,
                                                   ("scene-0001", "scene-0004"))
    assert select_parts(root, "train", p.val_name) == p            # the saved name resolves the same (resume)
    train, val = load_sets(p, DataConfig())
    assert set(val.scene_id) == {"scene-0001", "scene-0004"} and len(train) + len(val) == 120
    assert not set(train.scene_id) & set(val.scene_id)
    held = holdout_scenes(np.array(["x_train", "y_val", "x_val", "z"]), ("x",))
    assert held.tolist() == [True, False, True, False]
    for bad, says in (("holdout:nope", "no scene id starts with nope"),
                      ("holdout:scene", "leaves nothing to train on")):
        with pytest.raises(AmdInputError, match=says):
            load_sets(select_parts(root, "train", bad), DataConfig())
    with pytest.raises(AmdInputError, match="name the scenes"):
        select_parts(root, "train", "holdout:")


def test_rng_states_round_trip_through_a_weights_only_checkpoint(tmp_path):
    g = torch.Generator().manual_seed(5)
    torch.manual_seed(1), np.random.seed(2), random.seed(3)
    save_checkpoint({"rng": capture_rng(g)}, tmp_path / "c.pt")
    expected = (torch.rand(3), torch.rand(3, generator=g), np.random.rand(3), random.random())
    torch.manual_seed(9), np.random.seed(9), random.seed(9), g.manual_seed(9)
    restore_rng(read_checkpoint(tmp_path / "c.pt")["rng"], g)
    got = (torch.rand(3), torch.rand(3, generator=g), np.random.rand(3), random.random())
    assert torch.equal(got[0], expected[0]) and torch.equal(got[1], expected[1])
    assert np.array_equal(got[2], expected[2]) and got[3] == expected[3]
    torch.load(tmp_path / "c.pt", weights_only=True)           # only tensors and primitives inside


def test_checkpoint_refusals(tmp_path):
    with pytest.raises(AmdInputError, match="checkpoint not found"):
        read_checkpoint(tmp_path / "none.pt")
    (tmp_path / "text.pt").write_text("hello")
    with pytest.raises(AmdInputError, match="not an amdcli checkpoint"):
        read_checkpoint(tmp_path / "text.pt")
    save_checkpoint({"x": 1}, tmp_path / "v.pt")
    state = torch.load(tmp_path / "v.pt", weights_only=True)
    torch.save({**state, "version": 99}, tmp_path / "v.pt")
    with pytest.raises(AmdInputError, match="version 99 is not supported"):
        read_checkpoint(tmp_path / "v.pt")
    assert not list(tmp_path.glob(".*tmp*"))                   # atomic writes leave no temporaries


def test_architecture_mismatch_names_every_difference():
    cfg = TrainConfig()
    state = {"config": to_dict(cfg), "history_steps": 8, "future_steps": 12}
    assert architecture_mismatch(state, to_dict(cfg.model), 8, 12) is None
    other = dict(to_dict(cfg.model), hidden_dim=32)
    msg = architecture_mismatch(state, other, 8, 10)
    assert "model.hidden_dim: checkpoint 64 vs config 32" in msg and "future_steps: checkpoint 12 vs data 10" in msg


def test_metrics_csv_round_trip(tmp_path):
    rows = [{"epoch": 1, "step": 5, "total": 2.5, "val_min_ade": math.nan}, {"epoch": 2, "step": 10, "total": 1.25}]
    write_metrics(rows, tmp_path / "m.csv")
    back = read_metrics(tmp_path / "m.csv")
    assert back[0]["total"] == 2.5 and math.isnan(back[0]["val_min_ade"]) and back[1]["step"] == 10
    assert (tmp_path / "m.csv").read_text().splitlines()[0].startswith("epoch,step,total,target,reg,cls,moco,dcl")


def test_match_ids_and_label_history(tmp_path):
    pos, found = match_ids(np.array(["c", "a", "b"], object), np.array(["b", "x", "c"], object))
    assert found.tolist() == [True, False, True] and pos[[0, 2]].tolist() == [2, 0]
    ids = np.array(["s0", "s1", "s2"], object)
    write_label_history([-1, 0], np.array([[0, 1, 1], [1, 0, 0]]), ids, tmp_path / "p.parquet")
    t = read_checked(tmp_path / "p.parquet", "pseudo_labels", ("epoch", "sample_id", "label"))
    assert t.column("epoch").to_pylist() == [-1, -1, -1, 0, 0, 0]
    assert t.column("sample_id").to_pylist() == ["s0", "s1", "s2"] * 2
    assert t.column("label").to_pylist() == [0, 1, 1, 1, 0, 0]
    assert pq.read_schema(tmp_path / "p.parquet").field("label").type == "int32"


def test_config_checks_and_table8_keys():
    cfg = resolve_train_config(None, [f"{key}=0.5" for key in TABLE8_OPTIONS.values()])
    assert cfg.loss.lambda1 == cfg.loss.lambda2 == cfg.contrastive.m_mid == 0.5
    with pytest.raises(AmdInputError, match="must be one of full, noTA"):
        resolve_train_config(None, ['ablation="noFoo"'])
    with pytest.raises(AmdInputError, match="'batch_size' must be >= 1"):
        resolve_train_config(None, ["batch_size=0"])
    with pytest.raises(AmdInputError, match="unknown config key 'model.hidden'"):
        resolve_train_config(None, ["model.hidden=3"])
    with pytest.raises(AmdInputError, match="0 < scale_min <= scale_max, got 2.0 and 1.5"):
        resolve_train_config(None, ["contrastive.augment.random_scale=true", "contrastive.augment.scale_min=2",
                                    "contrastive.augment.scale_max=1.5"])


def test_validation_reports_how_well_the_probabilities_rank_the_modes(tmp_path):
    """validate() against a hand-made model: 2 modes, the second always the best, ranked first half the time."""
    from types import SimpleNamespace

    from amdcli.data.samples import SampleSet
    from amdcli.train.validation import validate

    root = write_synthetic_root(tmp_path, {"train": 8})
    samples = SampleSet.from_part(root / "train")

    class Fixed(torch.nn.Module):
        def forward(self, batch):
            gt = batch.target_fut                                          # [B, T_f, 2]
            b = gt.shape[0]
            loc = torch.stack([gt + 3.0, gt + torch.tensor([0.0, 1.0])], 1)  # mode 0: 3*sqrt(2) m off, mode 1: 1 m
            logits = torch.zeros(b, 2)
            logits[batch.index % 2 == 0, 0] = 2.0                           # even samples trust the wrong mode
            logits[batch.index % 2 == 1, 1] = 2.0
            return SimpleNamespace(loc=loc, logits=logits)

    got = validate(Fixed(), samples, batch_size=3)
    assert got["val_min_ade"] == pytest.approx(1.0) and got["val_min_fde"] == pytest.approx(1.0)
    assert got["val_fde1"] == pytest.approx((3 * 2 ** 0.5 + 1.0) / 2, rel=1e-6)
    assert got["val_top1"] == pytest.approx(0.5)
    assert got["val_top_prob"] == pytest.approx(float(torch.softmax(torch.tensor([2.0, 0.0]), 0)[0]))
