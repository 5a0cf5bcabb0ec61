"""compute_losses: every ablation trains every parameter, the loss goes down, views and queue behave."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import torch

from amdcli.contrastive.moco_dt import MoCoDT
from amdcli.data.samples import SampleSet
from amdcli.data.synthetic import write_synthetic_root
from amdcli.model.amd import AMDModel
from amdcli.model.config import AugmentConfig, ContrastiveConfig, LossConfig, ModelConfig
from amdcli.ablations import ABLATIONS, TABLE6_MODEL, ablation_flags
from amdcli.train.objective import compute_losses, pick_winners
from amdcli.errors import AmdInputError

MODEL = ModelConfig(hidden_dim=32, num_heads=4, num_modes=5, embedding_dim=16, dropout=0.0)
CONTRAST = ContrastiveConfig(queue_size=32, top_k=8)


@pytest.fixture(scope="module")
def samples(tmp_path_factory) -> SampleSet:
    root = write_synthetic_root(tmp_path_factory.mktemp("syn"), {"train": 48}, lanes=True)
    return SampleSet.from_part(root / "train")


def _setup(samples, contrast=CONTRAST):
    torch.manual_seed(0)
    model = AMDModel(MODEL, samples.history_steps, samples.future_steps).train()
    return model, MoCoDT(model, contrast).train()


def test_ablation_table():
    assert set(ABLATIONS) == {"full", "noTA", "noMoCo", "noIC", "noDCL", "base"}
    assert set(TABLE6_MODEL) == set(ABLATIONS)
    assert ABLATIONS["base"] == ablation_flags("base") and not ABLATIONS["base"].contrastive
    assert all(ABLATIONS["full"].__dict__.values())
    for name, off in (("noTA", "ta"), ("noMoCo", "moco"), ("noIC", "ic"), ("noDCL", "dcl")):
        flags = ABLATIONS[name].__dict__
        assert [k for k, v in flags.items() if not v] == [off]
    with pytest.raises(AmdInputError):
        ablation_flags("nope")


@pytest.mark.parametrize("name", list(ABLATIONS))
def test_gradients_flow_for_every_ablation(samples, name):
    model, moco = _setup(samples)
    labels = torch.arange(len(samples)) % 3
    moco.enqueue(model.encode(samples.batch(np.arange(16, 48))).detach(), torch.arange(16, 48))
    terms = compute_losses(model, moco, samples.batch(np.arange(16)), labels, ABLATIONS[name], LossConfig(),
                           CONTRAST, 0.5, torch.Generator().manual_seed(0))
    terms.total.backward()
    assert torch.isfinite(terms.total)
    no_grad = [n for n, p in model.named_parameters() if p.grad is None]
    assert no_grad == []                                         # DDP needs a gradient on every parameter
    zero = [n for n, p in model.named_parameters() if not p.grad.abs().sum() > 0]
    flags = ABLATIONS[name]
    if flags.contrastive:
        assert zero == []
    else:                                                        # base: only the projection head is unused
        assert zero and all(n.startswith("projection.") for n in zero)
    assert (terms.moco > 0) == flags.moco and (terms.dcl > 0) == flags.dcl
    assert terms.embedding.shape == (16, 16) and not terms.embedding.requires_grad
    expected = (terms.target + terms.reg + 0.5 * terms.cls + (terms.moco if flags.moco else 0.0)
                + (0.1 * terms.dcl if flags.dcl else 0.0))
    assert terms.total.item() == pytest.approx(expected, rel=1e-5)


def test_total_decreases_with_adam(samples):
    model, moco = _setup(samples)
    opt = torch.optim.Adam(model.parameters(), lr=3e-3)
    g = torch.Generator().manual_seed(0)
    labels = torch.arange(len(samples)) % 4
    batch = samples.batch(np.arange(32))
    totals = []
    for step in range(25):
        terms = compute_losses(model, moco, batch, labels, ABLATIONS["full"], LossConfig(), CONTRAST, step / 25, g)
        opt.zero_grad()
        terms.total.backward()
        opt.step()
        totals.append(terms.total.item())
    assert np.mean(totals[-5:]) < 0.8 * np.mean(totals[:5])


def test_training_call_moves_key_encoder_and_queue_eval_does_not(samples):
    model, moco = _setup(samples)
    batch = samples.batch(np.arange(8))
    g = torch.Generator().manual_seed(0)
    with torch.no_grad():
        for p in model.parameters():
            p.add_(0.01)
    key_before = [p.clone() for p in moco.key_encoder.parameters()]
    compute_losses(model, moco, batch, None, ABLATIONS["full"], LossConfig(), CONTRAST, 0.0, g)
    assert int(moco.queue_ptr) == 8 and moco.queue_index[:8].tolist() == list(range(8))
    for k0, q, k in zip(key_before, model.parameters(), moco.key_encoder.parameters()):
        torch.testing.assert_close(k, 0.95 * k0 + 0.05 * q)      # m_e at progress 0
    model.eval()
    queue, key_now = moco.queue.clone(), [p.clone() for p in moco.key_encoder.parameters()]
    terms = compute_losses(model, moco, batch, None, ABLATIONS["full"], LossConfig(), CONTRAST, 0.9, g)
    assert torch.equal(moco.queue, queue) and int(moco.queue_ptr) == 8 and math.isnan(terms.momentum)
    assert all(torch.equal(a, b) for a, b in zip(key_now, moco.key_encoder.parameters()))


def test_no_ta_key_view_is_the_raw_history(samples):
    """Without TA (and rotation) the step draws no random numbers: the key view is the raw history."""
    model, moco = _setup(samples)
    g = torch.Generator().manual_seed(0)
    state = g.get_state()
    compute_losses(model, moco, samples.batch(np.arange(8)), None, ABLATIONS["noTA"], LossConfig(), CONTRAST, 0.0, g)
    assert torch.equal(g.get_state(), state)
    compute_losses(model, moco, samples.batch(np.arange(8)), None, ABLATIONS["full"], LossConfig(), CONTRAST, 0.0, g)
    assert not torch.equal(g.get_state(), state)


def test_random_mirror_trains_on_the_drawn_reflections(samples):
    """With augment.random_mirror the losses are those of the batch with the generator's draws reflected."""
    from amdcli.augment.trajectory_augmentation import mirror

    batch = samples.batch(np.arange(8))
    on = dataclasses.replace(CONTRAST, augment=AugmentConfig(random_mirror=True))
    model, moco = _setup(samples)
    got = compute_losses(model, moco, batch, None, ABLATIONS["noTA"], LossConfig(), on, 0.0,
                         torch.Generator().manual_seed(5))
    flip = torch.rand(8, generator=torch.Generator().manual_seed(5)) < 0.5                # [B] the same draw
    assert 0 < int(flip.sum()) < 8
    model, moco = _setup(samples)
    want = compute_losses(model, moco, mirror(batch, flip), None, ABLATIONS["noTA"], LossConfig(), CONTRAST, 0.0,
                          torch.Generator().manual_seed(5))
    assert got.total.item() == pytest.approx(want.total.item(), abs=1e-6)
    model, moco = _setup(samples)
    plain = compute_losses(model, moco, batch, None, ABLATIONS["noTA"], LossConfig(), CONTRAST, 0.0,
                           torch.Generator().manual_seed(5))
    assert plain.total.item() != pytest.approx(got.total.item(), abs=1e-6)


def test_dcl_needs_labels(samples):
    model, moco = _setup(samples)
    batch = samples.batch(np.arange(8))
    g = torch.Generator().manual_seed(0)
    none = compute_losses(model, moco, batch, None, ABLATIONS["full"], LossConfig(), CONTRAST, 0.0, g)
    unlabelled = compute_losses(model, moco, batch, torch.full((len(samples),), -1), ABLATIONS["full"],
                                LossConfig(), CONTRAST, 0.0, g)
    assert none.dcl == 0.0 and unlabelled.dcl == 0.0
    labelled = compute_losses(model, moco, batch, torch.zeros(len(samples), dtype=torch.long), ABLATIONS["full"],
                              LossConfig(), CONTRAST, 0.0, g)
    assert labelled.dcl > 0


def test_hard_and_soft_mode_targets_and_bad_settings(samples):
    model, moco = _setup(samples)
    batch = samples.batch(np.arange(8))
    g = torch.Generator().manual_seed(0)
    soft = compute_losses(model, moco, batch, None, ABLATIONS["base"], LossConfig(), CONTRAST, 0.0, g)
    hard = compute_losses(model, moco, batch, None, ABLATIONS["base"], LossConfig(cls_target="hard"), CONTRAST, 0.0, g)
    assert soft.target == pytest.approx(hard.target) and soft.cls != pytest.approx(hard.cls)
    for bad in (LossConfig(cls_target="x"), LossConfig(winner="x")):
        with pytest.raises(AmdInputError):
            compute_losses(model, moco, batch, None, ABLATIONS["base"], bad, CONTRAST, 0.0, g)


def test_pick_winners_hand_computed():
    errors = torch.tensor([[3.0, 1.0, 2.0, 0.5], [0.2, 5.0, 1.0, 4.0]])
    assert pick_winners(errors, [1, 2]).tolist() == [[3, 0, 1], [0, 0, 0]]
    assert pick_winners(errors, []).tolist() == [[3], [0]]


def test_nested_winner_takes_all_adds_the_first_k_modes_terms(samples):
    # nested [1, 3]: the total gains L_target + L_reg of mode 0 (the only one of the first set) and of the
    # winner among modes 0-2; the base ablation has no contrastive terms, so nothing else differs
    from amdcli.losses.laplace_nll import laplace_nll
    from amdcli.losses.target_loss import target_loss
    from amdcli.losses.winner import mode_errors

    model, moco = _setup(samples)
    batch = samples.batch(np.arange(8))
    g = torch.Generator().manual_seed(0)
    plain = compute_losses(model, moco, batch, None, ABLATIONS["base"], LossConfig(), CONTRAST, 0.0, g)
    nested = compute_losses(model, moco, batch, None, ABLATIONS["base"], LossConfig(nested_modes=[1, 3]),
                            CONTRAST, 0.0, g)
    with torch.no_grad():
        out = model(batch)
    gt, mask = batch.target_fut, batch.target_fut_mask
    errors = mode_errors(out.loc, gt, mask)
    extra = sum(target_loss(out.loc, gt, mask, errors[:, :k].argmin(1))
                + laplace_nll(out.loc, out.scale, gt, mask, errors[:, :k].argmin(1)) for k in (1, 3))
    assert float((nested.total - plain.total).detach()) == pytest.approx(float(extra), rel=1e-4, abs=1e-5)
    assert nested.target == pytest.approx(plain.target)                 # the logged terms stay the main ones
    for bad in ([0], [5], [1, 7]):
        with pytest.raises(AmdInputError, match="nested_modes"):
            compute_losses(model, moco, batch, None, ABLATIONS["base"], LossConfig(nested_modes=bad), CONTRAST, 0.0, g)
    refined = AMDModel(dataclasses.replace(MODEL, refine=True), samples.history_steps, samples.future_steps).train()
    with pytest.raises(AmdInputError, match="cannot be combined"):
        compute_losses(refined, None, batch, None, ABLATIONS["base"], LossConfig(nested_modes=[1]), CONTRAST, 0.0, g)


def test_random_rotation_flag(samples):
    model, moco = _setup(samples)
    rot = dataclasses.replace(CONTRAST, augment=AugmentConfig(random_rotation=True))
    batch = samples.batch(np.arange(8))
    g = torch.Generator().manual_seed(0)
    state = g.get_state()
    terms = compute_losses(model, moco, batch, None, ABLATIONS["base"], LossConfig(), rot, 0.0, g)
    assert not torch.equal(g.get_state(), state) and torch.isfinite(terms.total)
    model.eval()                                                 # never at evaluation
    state = g.get_state()
    compute_losses(model, moco, batch, None, ABLATIONS["base"], LossConfig(), rot, 0.0, g)
    assert torch.equal(g.get_state(), state)


def test_moco_alone_learns_without_collapse(tmp_path):
    """Regression guard: L_moco on TA views must be learnable (it once collapsed every embedding to one
    point, L_moco = log(K + 1), when gaps in a masked track erased the displacement features)."""
    root = write_synthetic_root(tmp_path, {"train": 256}, lanes=False)
    samples = SampleSet.from_part(root / "train")
    contrast = ContrastiveConfig(queue_size=128, top_k=32)
    model, moco = _setup(samples, contrast)
    opt = torch.optim.Adam(model.parameters(), lr=3e-3)
    only_moco = LossConfig(target_weight=0.0, gamma1=0.0, gamma2=0.0, lambda1=1.0, lambda2=0.0)
    g = torch.Generator().manual_seed(0)
    flags = dataclasses.replace(ABLATIONS["full"], dcl=False)
    losses = []
    for step in range(40):
        batch = samples.batch(torch.randint(0, len(samples), (32,), generator=torch.Generator().manual_seed(step)))
        terms = compute_losses(model, moco, batch, None, flags, only_moco, contrast, 0.5 * step / 40, g)
        opt.zero_grad()
        terms.total.backward()
        opt.step()
        losses.append(terms.moco)
    emb = terms.embedding
    mean_cos = ((emb @ emb.T).sum() - len(emb)) / (len(emb) * (len(emb) - 1))
    assert np.mean(losses[-10:]) < 0.85 * math.log(32 + 1)
    assert mean_cos < 0.9                                         # the collapsed version had 0.9999


def test_query_view_augmentation_reaches_the_predictor(samples):
    """augment.query_p = 1: the task losses are those of the batch whose histories are the TA view the generator
    draws first; query_p = 0 keeps today's step (the predictor sees the raw history); noTA never augments it."""
    from amdcli.augment.trajectory_augmentation import augment_trajectories

    batch = samples.batch(np.arange(8))
    on = dataclasses.replace(CONTRAST, augment=AugmentConfig(query_p=1.0))
    model, moco = _setup(samples)
    got = compute_losses(model, moco, batch, None, ABLATIONS["full"], LossConfig(), on, 0.0,
                         torch.Generator().manual_seed(3))
    hist, mask, _ = augment_trajectories(batch.target_hist, batch.target_hist_mask, on.augment,
                                         torch.Generator().manual_seed(3))
    assert not torch.equal(mask, batch.target_hist_mask)
    aug_batch = dataclasses.replace(batch, target_hist=hist, target_hist_mask=mask)
    model, moco = _setup(samples)
    want = compute_losses(model, moco, aug_batch, None, ABLATIONS["base"], LossConfig(), CONTRAST, 0.0,
                          torch.Generator())
    assert got.target == pytest.approx(want.target, abs=1e-6) and got.reg == pytest.approx(want.reg, abs=1e-6)
    model, moco = _setup(samples)
    raw = compute_losses(model, moco, batch, None, ABLATIONS["base"], LossConfig(), CONTRAST, 0.0, torch.Generator())
    for flags, cfg in ((ABLATIONS["full"], CONTRAST), (ABLATIONS["noTA"], on)):
        model, moco = _setup(samples)
        same = compute_losses(model, moco, batch, None, flags, LossConfig(), cfg, 0.0, torch.Generator().manual_seed(3))
        assert same.target == pytest.approx(raw.target, abs=1e-6)
    assert got.task is not None and got.contrastive is not None and raw.contrastive is None
