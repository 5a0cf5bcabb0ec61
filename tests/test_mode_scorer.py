"""ModeScorer (model.mode_scorer): logits from the decoded paths against the scene; shapes, masks, gradients."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from amdcli.data.samples import SampleSet
from amdcli.data.synthetic import write_synthetic_root
from amdcli.losses.winner import mode_errors
from amdcli.model.amd import AMDModel
from amdcli.model.config import ModelConfig
from amdcli.model.mode_scorer import ModeScorer

CFG = ModelConfig(hidden_dim=32, num_heads=4, num_modes=6, embedding_dim=16, mode_scorer=True)


@pytest.fixture(scope="module")
def batch(tmp_path_factory):
    root = write_synthetic_root(tmp_path_factory.mktemp("syn"), {"train": 10}, lanes=True)
    return SampleSet.from_part(root / "train").batch(np.arange(10))


def _model(batch, cfg=CFG) -> AMDModel:
    torch.manual_seed(0)
    return AMDModel(cfg, batch.target_hist.shape[1], batch.target_fut.shape[1])


def test_scorer_replaces_the_decoder_logit_head(batch):
    model = _model(batch).eval()
    assert model.decoder.logit_head is None and isinstance(model.scorer, ModeScorer)
    assert _model(batch, dataclasses.replace(CFG, mode_scorer=False)).scorer is None
    out = model(batch)
    assert out.logits.shape == (len(batch), 6) and torch.isfinite(out.logits).all()


def test_logits_read_the_paths_and_padding_is_ignored():
    torch.manual_seed(0)
    scorer = ModeScorer(16, 4, future_steps=5).eval()
    f_cross, loc = torch.randn(3, 4, 16), torch.randn(3, 4, 5, 2)             # [B, K, D], [B, K, T_f, 2]
    context, valid = torch.randn(3, 7, 16), torch.ones(3, 7, dtype=torch.bool)  # [B, S, D], [B, S]
    valid[:, 5:] = False
    ref = scorer(f_cross, loc, context, valid)
    junk = context.clone()
    junk[:, 5:] = 1e3                                                       # padded tokens only
    torch.testing.assert_close(scorer(f_cross, loc, junk, valid), ref)
    moved = loc.clone()
    moved[:, 0] += 5.0                                                      # mode 0 goes elsewhere
    assert not torch.allclose(scorer(f_cross, moved, context, valid)[:, 0], ref[:, 0])
    assert not torch.allclose(scorer(f_cross, loc, context * 2, valid), ref)  # the scene counts


def test_scoring_does_not_bend_the_paths(batch):
    """L_cls trains the scorer and the shared encoders, never the GRU that decodes the paths."""
    model = _model(batch).train()
    model(batch).logits.logsumexp(1).sum().backward()
    assert all(p.grad is None for p in model.decoder.parameters())
    assert all(p.grad is not None and p.grad.abs().sum() > 0 for p in model.scorer.parameters())
    assert model.interaction.h_mode.grad.abs().sum() > 0


def test_gradients_reach_every_parameter(batch):
    model = _model(batch).train()
    out = model(batch)
    (out.loc.sum() + out.scale.sum() + out.logits.sum() + out.embedding.sum()).backward()
    assert [n for n, p in model.named_parameters() if p.grad is None or not p.grad.abs().sum() > 0] == []


def test_winner_paths_keep_the_logits(batch):
    model = _model(batch).train()
    gt, mask = batch.target_fut, batch.target_fut_mask
    full = model(batch)
    fast = model(batch, pick_winner=lambda loc: mode_errors(loc, gt, mask).argmin(1))
    torch.testing.assert_close(fast.logits, full.logits, rtol=1e-5, atol=1e-5)
