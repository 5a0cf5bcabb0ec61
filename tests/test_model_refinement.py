"""Propose-then-refine (`model.refine`): the refined paths start as the proposals, the proposals are
not moved by the refinement's gradient, padding stays invisible, and the training objective trains both."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from amdcli.contrastive.moco_dt import MoCoDT
from amdcli.data.samples import SampleSet
from amdcli.data.synthetic import write_synthetic_root
from amdcli.losses.laplace_nll import laplace_nll
from amdcli.losses.target_loss import target_loss
from amdcli.losses.winner import mode_errors
from amdcli.model.amd import AMDModel
from amdcli.model.config import ContrastiveConfig, LossConfig, ModelConfig
from amdcli.ablations import ABLATIONS
from amdcli.train.objective import compute_losses
from test_model_amd import check_winner_paths

CFG = ModelConfig(hidden_dim=32, num_heads=4, num_modes=6, embedding_dim=16, refine=True)


@pytest.fixture(scope="module")
def batch(tmp_path_factory):
    root = write_synthetic_root(tmp_path_factory.mktemp("syn"), {"train": 12}, lanes=True)
    return SampleSet.from_part(root / "train").batch(np.arange(12))


def _model(batch, cfg=CFG, perturb=True) -> AMDModel:
    """With `perturb`, the offset head's zero start is replaced by small random weights, as after a few steps."""
    torch.manual_seed(0)
    model = AMDModel(cfg, batch.target_hist.shape[1], batch.target_fut.shape[1])
    if perturb and model.refinement is not None:
        torch.nn.init.normal_(model.refinement.head.net[-1].weight, std=0.1)
    return model


def test_refined_paths_start_as_the_proposals(batch):
    out = _model(batch, perturb=False).eval()(batch)
    assert out.proposal_loc.shape == out.loc.shape == (12, 6, batch.target_fut.shape[1], 2)
    torch.testing.assert_close(out.loc, out.proposal_loc)
    assert (out.scale > 0).all() and out.logits.shape == (12, 6)
    plain = _model(batch, dataclasses.replace(CFG, refine=False)).eval()(batch)
    assert plain.proposal_loc is None and plain.proposal_scale is None
    assert not any(k.startswith("refinement.") for k in _model(batch, dataclasses.replace(CFG, refine=False))
                   .state_dict())


def test_refinement_moves_the_paths_but_not_the_proposals(batch):
    model = _model(batch).train()
    out = model(batch)
    assert not torch.allclose(out.loc, out.proposal_loc)
    decoder_paths = [p for n, p in model.decoder.named_parameters() if not n.startswith("logit_head")]
    grads = torch.autograd.grad(out.loc.sum() + out.scale.sum(), decoder_paths, allow_unused=True)
    assert all(g is None or not g.abs().sum() > 0 for g in grads)     # the proposal is detached


def test_padding_stays_invisible_to_the_refinement(batch):
    model = _model(batch).eval()
    nbr_mask = batch.nbr_mask.clone()
    nbr_mask[:, -1] = False
    base = dataclasses.replace(batch, nbr_mask=nbr_mask)
    noisy = dataclasses.replace(base, nbr_hist=torch.where(nbr_mask[..., None, None], base.nbr_hist, base.nbr_hist + 40))
    ref, out = model(base), model(noisy)
    for name in ("loc", "scale", "logits"):
        torch.testing.assert_close(getattr(out, name), getattr(ref, name), atol=1e-5, rtol=1e-5)


def test_winner_paths_give_the_full_decoders_values_and_gradients_with_refinement(batch):
    check_winner_paths(_model(batch).train(), batch)


def test_objective_trains_both_stages(batch):
    model = _model(batch).train()
    contrast = ContrastiveConfig(queue_size=32, top_k=8)
    moco = MoCoDT(model, contrast).train()
    terms = compute_losses(model, moco, batch, None, ABLATIONS["full"], LossConfig(), contrast, 0.5,
                           torch.Generator().manual_seed(0))
    terms.total.backward()
    assert [n for n, p in model.named_parameters() if p.grad is None] == []   # DDP: every parameter
    with torch.no_grad():
        out = model.eval()(batch)
    gt, mask = batch.target_fut, batch.target_fut_mask
    # the logged terms are the refined paths'; the total adds the proposals' with the proposals' winner
    winner = mode_errors(out.proposal_loc, gt, mask).argmin(1)
    proposal = target_loss(out.proposal_loc, gt, mask, winner) + laplace_nll(out.proposal_loc, out.proposal_scale,
                                                                             gt, mask, winner)
    assert terms.target == pytest.approx(float(target_loss(out.loc, gt, mask, winner)), rel=1e-4)
    expected = terms.target + terms.reg + 0.5 * terms.cls + terms.moco + float(proposal)
    assert terms.total.item() == pytest.approx(expected, rel=1e-4)
