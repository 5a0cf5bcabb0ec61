"""MoCo-DT: momentum schedule at the stage boundaries, key-encoder update, queue, Top-K negatives."""

from __future__ import annotations

import pytest
import torch

from amdcli.contrastive.moco_dt import MoCoDT, momentum_schedule, top_k_hard_negatives
from amdcli.model.amd import AMDModel
from amdcli.model.config import ContrastiveConfig, ModelConfig


def _small_model() -> AMDModel:
    torch.manual_seed(0)
    return AMDModel(ModelConfig(hidden_dim=16, num_heads=2, num_modes=3, embedding_dim=8), 4, 3)


def test_momentum_schedule_exactly_at_boundaries():
    m = lambda p: momentum_schedule(p, 0.95, 0.99, 0.999, [0.25, 0.75])
    assert m(0.0) == 0.95
    assert m(0.2499999) == 0.95
    assert m(0.25) == 0.99          # a boundary opens the later stage
    assert m(0.5) == 0.99
    assert m(0.7499999) == 0.99
    assert m(0.75) == 0.999
    assert m(1.0) == 0.999


def test_momentum_at_uses_config():
    cfg = ContrastiveConfig(queue_size=8, m_early=0.9, m_mid=0.95, m_late=0.999, stage_boundaries=[0.5, 0.9])
    moco = MoCoDT(_small_model(), cfg)
    assert [moco.momentum_at(p) for p in (0.0, 0.5, 0.89, 0.9)] == [0.9, 0.95, 0.95, 0.999]


def test_key_encoder_is_a_frozen_copy_and_update_is_ema():
    model = _small_model()
    moco = MoCoDT(model, ContrastiveConfig(queue_size=8))
    for pq, pk in zip(model.parameters(), moco.key_encoder.parameters()):
        assert torch.equal(pq, pk) and not pk.requires_grad
    before = [p.clone() for p in moco.key_encoder.parameters()]
    with torch.no_grad():
        for p in model.parameters():
            p.add_(1.0)
    moco.update_key_encoder(model, 0.9)
    for pk0, pq, pk in zip(before, model.parameters(), moco.key_encoder.parameters()):
        torch.testing.assert_close(pk, 0.9 * pk0 + 0.1 * pq)
    moco.train()
    assert not moco.key_encoder.training     # keys never use dropout


def test_enqueue_wraps_around_and_keeps_indices():
    moco = MoCoDT(_small_model(), ContrastiveConfig(queue_size=5))
    assert moco.queue.shape == (5, 8)
    torch.testing.assert_close(moco.queue.norm(dim=1), torch.ones(5))
    a = torch.nn.functional.normalize(torch.randn(3, 8), dim=1)
    b = torch.nn.functional.normalize(torch.randn(3, 8), dim=1)
    moco.enqueue(a, torch.tensor([10, 11, 12]))
    assert int(moco.queue_ptr) == 3
    moco.enqueue(b, torch.tensor([20, 21, 22]))
    assert int(moco.queue_ptr) == 1
    torch.testing.assert_close(moco.queue[[3, 4, 0]], b)
    torch.testing.assert_close(moco.queue[[1, 2]], a[1:])
    assert moco.queue_index.tolist() == [22, 11, 12, 20, 21]
    labels = torch.arange(30) % 7
    assert moco.queue_labels(labels).tolist() == [22 % 7, 11 % 7, 12 % 7, 20 % 7, 21 % 7]
    fresh = MoCoDT(_small_model(), ContrastiveConfig(queue_size=5))
    assert fresh.queue_labels(labels).tolist() == [-1] * 5     # empty slots have no label
    # the queue travels in the state dict (checkpoints, resume)
    fresh.load_state_dict(moco.state_dict())
    assert torch.equal(fresh.queue, moco.queue) and torch.equal(fresh.queue_index, moco.queue_index)


def test_top_k_picks_the_most_similar_negatives():
    q = torch.tensor([[1.0, 0.0], [0.0, 1.0]])
    queue = torch.tensor([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.6, 0.8]])
    got = top_k_hard_negatives(q, queue, 2)
    assert sorted(got[0].tolist()) == pytest.approx([0.6, 1.0])
    assert sorted(got[1].tolist()) == pytest.approx([0.8, 1.0])
    excl = torch.zeros(2, 4, dtype=torch.bool)
    excl[0, 0] = True                                        # e.g. the sample's own older key
    got = top_k_hard_negatives(q, queue, 2, excl)
    assert sorted(got[0].tolist()) == pytest.approx([0.0, 0.6])
    assert top_k_hard_negatives(q, queue, 0).shape == (2, 4)  # 0 = the whole queue
    assert top_k_hard_negatives(q, queue, 10).shape == (2, 4)
    # a query whose every queued key is excluded: only the positive is left, L_moco = 0 and finite
    from amdcli.losses.moco_loss import moco_loss
    none_left = top_k_hard_negatives(q, queue, 2, torch.ones(2, 4, dtype=torch.bool))
    assert moco_loss(q, q, none_left, 0.1).item() == pytest.approx(0.0, abs=1e-6)
    # differentiable w.r.t. the query
    qq = q.clone().requires_grad_(True)
    top_k_hard_negatives(qq, queue, 1).sum().backward()
    assert qq.grad.abs().sum() > 0


def test_negative_exclusion_by_index_and_track(tmp_path):
    from amdcli.contrastive.moco_dt import target_track_groups
    from amdcli.data.samples import SampleSet
    from amdcli.data.synthetic import write_synthetic_root

    moco = MoCoDT(_small_model(), ContrastiveConfig(queue_size=4))
    moco.enqueue(torch.nn.functional.normalize(torch.randn(3, 8), dim=1), torch.tensor([0, 1, 2]))
    index = torch.tensor([1, 5])
    assert moco.negative_exclusion(index).tolist() == [[False, True, False, False], [False] * 4]
    moco.sample_groups = torch.tensor([7, 8, 8, 9, 9, 8])        # samples 1, 2 and 5: one track
    assert moco.negative_exclusion(index).tolist() == [[False, True, True, False], [False, True, True, False]]
    # groups from a real agents.parquet: synthetic targets are all agent "0" of one scene -> one track
    root = write_synthetic_root(tmp_path, {"train": 6})
    samples = SampleSet.from_part(root / "train")
    groups = target_track_groups(samples)
    assert groups.shape == (6,) and groups.unique().numel() == 1
    assert target_track_groups(samples.subset([4, 1])).tolist() == [groups[4].item(), groups[1].item()]
