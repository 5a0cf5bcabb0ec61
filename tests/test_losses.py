"""Loss terms against hand-computed values and torch.distributions."""

from __future__ import annotations

import math

import pytest
import torch

from amdcli.losses.dcl_loss import dcl_loss, dcl_weights
from amdcli.losses.laplace_nll import laplace_nll
from amdcli.losses.mode_classification import mode_classification
from amdcli.losses.moco_loss import moco_loss
from amdcli.losses.target_loss import target_loss
from amdcli.losses.winner import mode_errors, soft_mode_targets, winner_mode


def test_winner_by_ade_and_fde_differ():
    gt = torch.zeros(1, 3, 2)
    mask = torch.ones(1, 3, dtype=torch.bool)
    loc = torch.zeros(1, 2, 3, 2)
    loc[0, 0, :, 0] = torch.tensor([0.0, 0.0, 3.0])   # ADE 1.0, FDE 3.0
    loc[0, 1, :, 0] = torch.tensor([2.0, 2.0, 2.0])   # ADE 2.0, FDE 2.0
    assert winner_mode(loc, gt, mask, "ade").item() == 0
    assert winner_mode(loc, gt, mask, "fde").item() == 1
    # FDE counts the last *valid* step
    mask2 = torch.tensor([[True, True, False]])
    assert winner_mode(loc, gt, mask2, "fde").item() == 0
    with pytest.raises(ValueError):
        winner_mode(loc, gt, mask, "nope")


def test_laplace_nll_hand_case():
    loc = torch.zeros(1, 2, 1, 2)
    scale = torch.ones(1, 2, 1, 2)
    loc[0, 1] = 10.0
    gt = torch.tensor([[[1.0, 2.0]]])
    mask = torch.ones(1, 1, dtype=torch.bool)
    # winner 0: per axis log(2 b) + |y - mu| / b with b = 1 -> 2 log 2 + 1 + 2
    assert laplace_nll(loc, scale, gt, mask, torch.tensor([0])).item() == pytest.approx(3 + 2 * math.log(2), rel=1e-6)


def test_laplace_nll_matches_torch_distributions():
    g = torch.Generator().manual_seed(0)
    b, k, t = 5, 3, 4
    loc = torch.randn(b, k, t, 2, generator=g)
    scale = torch.rand(b, k, t, 2, generator=g) + 0.1
    gt = torch.randn(b, t, 2, generator=g)
    mask = torch.rand(b, t, generator=g) > 0.3
    mask[0] = False                                   # a sample without future: left out
    mask[1] = True
    winner = torch.tensor([0, 2, 1, 1, 0])
    rows = torch.arange(b)
    nll = -torch.distributions.Laplace(loc[rows, winner], scale[rows, winner]).log_prob(gt).sum(-1)  # [B, T]
    per = [(nll[i][mask[i]]).mean() for i in range(b) if mask[i].any()]
    expected = torch.stack(per).mean()
    assert laplace_nll(loc, scale, gt, mask, winner).item() == pytest.approx(expected.item(), rel=1e-5)


def test_mode_classification_hand_case():
    logits = torch.tensor([[0.0, math.log(3.0)], [5.0, 0.0]])
    mask = torch.tensor([[True], [False]])            # second sample has no future: ignored
    assert mode_classification(logits, torch.tensor([1, 1]), mask).item() == pytest.approx(math.log(4 / 3), rel=1e-6)


def test_mode_classification_soft_targets():
    logits = torch.tensor([[0.0, math.log(3.0)]])
    target = torch.tensor([[0.5, 0.5]])
    mask = torch.tensor([[True]])
    # -(0.5 log 1/4 + 0.5 log 3/4)
    expected = -(0.5 * math.log(0.25) + 0.5 * math.log(0.75))
    assert mode_classification(logits, target, mask).item() == pytest.approx(expected, rel=1e-6)
    # a one-hot soft target is the hard loss
    assert mode_classification(logits, torch.tensor([[0.0, 1.0]]), mask).item() == pytest.approx(
        mode_classification(logits, torch.tensor([1]), mask).item(), rel=1e-6)


def test_mode_errors_and_soft_targets():
    gt = torch.zeros(1, 2, 2)
    loc = torch.zeros(1, 2, 2, 2)
    loc[0, 1, :, 0] = torch.tensor([1.0, 3.0])
    mask = torch.ones(1, 2, dtype=torch.bool)
    assert mode_errors(loc, gt, mask, "ade")[0].tolist() == pytest.approx([0.0, 2.0])
    assert mode_errors(loc, gt, mask, "fde")[0].tolist() == pytest.approx([0.0, 3.0])
    p = soft_mode_targets(torch.tensor([[0.0, 2.0]]), temperature_m=1.0)
    assert p[0].tolist() == pytest.approx([1 / (1 + math.exp(-2)), math.exp(-2) / (1 + math.exp(-2))])


def test_target_loss_is_winner_ade():
    loc = torch.zeros(1, 2, 2, 2)
    loc[0, 1, 1] = torch.tensor([3.0, 4.0])           # mode 1 errors: 0, 5 -> ADE 2.5
    gt = torch.zeros(1, 2, 2)
    mask = torch.ones(1, 2, dtype=torch.bool)
    assert target_loss(loc, gt, mask, torch.tensor([1])).item() == pytest.approx(2.5, abs=1e-3)
    assert target_loss(loc, gt, mask, torch.tensor([0])).item() == pytest.approx(0.0, abs=1e-2)
    # masked steps do not count
    assert target_loss(loc, gt, torch.tensor([[False, True]]), torch.tensor([1])).item() == pytest.approx(5.0, abs=1e-3)
    # + fde_weight x the error at the last valid step: 2.5 + 0.5 * 5; with the last step masked, 0 + 0.5 * 0
    assert target_loss(loc, gt, mask, torch.tensor([1]), fde_weight=0.5).item() == pytest.approx(5.0, abs=1e-3)
    early = torch.tensor([[True, False]])
    assert target_loss(loc, gt, early, torch.tensor([1]), fde_weight=0.5).item() == pytest.approx(0.0, abs=1e-2)
    # gradient finite at a perfect prediction
    loc0 = torch.zeros(1, 1, 2, 2, requires_grad=True)
    target_loss(loc0, gt, mask, torch.tensor([0])).backward()
    assert torch.isfinite(loc0.grad).all()


def test_moco_loss_two_samples_by_hand():
    tau = 0.5
    q = torch.tensor([[1.0, 0.0], [0.0, 1.0]])
    k = torch.tensor([[1.0, 0.0], [0.6, 0.8]])
    neg = torch.tensor([[0.0, -1.0], [1.0, 0.0]])     # sim(q, k-) for two negatives each
    l1 = -math.log(math.exp(1 / tau) / (math.exp(1 / tau) + math.exp(0) + math.exp(-1 / tau)))
    l2 = -math.log(math.exp(0.8 / tau) / (math.exp(0.8 / tau) + math.exp(1 / tau) + math.exp(0)))
    assert moco_loss(q, k, neg, tau).item() == pytest.approx((l1 + l2) / 2, rel=1e-6)


def _p(anchor, target, others, tau):
    """exp(<a, t>/tau) / sum over the contrast set."""
    dot = lambda u, v: sum(x * y for x, y in zip(u, v))
    return math.exp(dot(anchor, target) / tau) / sum(math.exp(dot(anchor, c) / tau) for c in others)


def test_dcl_two_samples_same_label_by_hand():
    tau, alpha = 0.5, 0.25
    q1, q2 = (1.0, 0.0), (0.0, 1.0)
    k1, k2 = (0.8, 0.6), (0.6, 0.8)
    q = torch.tensor([q1, q2])
    k = torch.tensor([k1, k2])
    queue = torch.zeros(0, 2)
    # anchor 1: contrast set {q2, k1, k2}; own view k1; P_1 = {q2, k2}, |P| = 2
    c1, c2 = [q2, k1, k2], [q1, k1, k2]
    l1 = -(alpha * math.log(_p(q1, k1, c1, tau)) + (1 - alpha) / 2 * (math.log(_p(q1, q2, c1, tau)) + math.log(_p(q1, k2, c1, tau))))
    l2 = -(alpha * math.log(_p(q2, k2, c2, tau)) + (1 - alpha) / 2 * (math.log(_p(q2, q1, c2, tau)) + math.log(_p(q2, k1, c2, tau))))
    got = dcl_loss(q, k, queue, torch.tensor([0, 0]), torch.zeros(0, dtype=torch.long), alpha, tau)
    assert got.item() == pytest.approx((l1 + l2) / 2, rel=1e-6)


def test_dcl_two_samples_different_labels_and_queue():
    tau, alpha = 0.5, 0.25
    q1, q2 = (1.0, 0.0), (0.0, 1.0)
    k1, k2 = (0.8, 0.6), (0.6, 0.8)
    z = (-1.0, 0.0)                                    # one queued key, label 0 (same as anchor 1)
    q, k, queue = torch.tensor([q1, q2]), torch.tensor([k1, k2]), torch.tensor([z])
    c1, c2 = [q2, k1, k2, z], [q1, k1, k2, z]
    l1 = -(alpha * math.log(_p(q1, k1, c1, tau)) + (1 - alpha) * math.log(_p(q1, z, c1, tau)))  # P_1 = {z}
    l2 = -(alpha * math.log(_p(q2, k2, c2, tau)))     # P_2 empty: the paper's formula leaves alpha * own term
    got = dcl_loss(q, k, queue, torch.tensor([0, 1]), torch.tensor([0]), alpha, tau)
    assert got.item() == pytest.approx((l1 + l2) / 2, rel=1e-6)
    # unlabelled anchors are left out; unlabelled entries are never positives
    only1 = dcl_loss(q, k, queue, torch.tensor([0, -1]), torch.tensor([-1]), alpha, tau)
    assert only1.item() == pytest.approx(-alpha * math.log(_p(q1, k1, c1, tau)), rel=1e-6)


def test_dcl_weights_match_eq8():
    positive = torch.tensor([[False, True, True, False], [False, False, False, False]])
    own = torch.tensor([[True, False, False, False], [True, False, False, False]])
    w = dcl_weights(positive, own, alpha=0.25)
    # |P| = 2: own alpha (|P|+1) = 0.75, others (1 - alpha)(|P|+1)/|P| = 1.125
    assert w[0].tolist() == pytest.approx([0.75, 1.125, 1.125, 0.0])
    # |P| = 0: own alpha
    assert w[1].tolist() == pytest.approx([0.25, 0.0, 0.0, 0.0])
    # normalised by |P|+1 the own view carries alpha and the positives share 1 - alpha
    assert (w[0] / 3).tolist() == pytest.approx([0.25, 0.375, 0.375, 0.0])


def test_dcl_gradient_pulls_positives_together():
    q = torch.nn.functional.normalize(torch.tensor([[1.0, 0.2], [0.2, 1.0]]), dim=1).requires_grad_(True)
    k = q.detach().clone()
    loss = dcl_loss(q, k, torch.zeros(0, 2), torch.tensor([0, 0]), torch.zeros(0, dtype=torch.long), 0.5, 0.5)
    loss.backward()
    # descending the gradient moves q1 towards q2 (same label)
    step = torch.nn.functional.normalize(q.detach() - 0.1 * q.grad, dim=1)
    assert (step[0] @ step[1]) > (q.detach()[0] @ q.detach()[1])
