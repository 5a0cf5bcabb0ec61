"""AMDModel end to end on synthetic samples: shapes, masks, the history override, gradients."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from amdcli.data.samples import SampleSet
from amdcli.data.synthetic import write_synthetic_root
from amdcli.model.amd import AMDModel, ModelOutput
from amdcli.model.config import ModelConfig

CFG = ModelConfig(hidden_dim=32, num_heads=4, num_modes=6, embedding_dim=16, dropout=0.0)


@pytest.fixture(scope="module", params=[False, True], ids=["no-map", "lanes"])
def batch(request, tmp_path_factory):
    root = write_synthetic_root(tmp_path_factory.mktemp("syn"), {"train": 12}, lanes=request.param)
    return SampleSet.from_part(root / "train").batch(np.arange(12))


def _model(batch) -> AMDModel:
    torch.manual_seed(0)
    return AMDModel(CFG, batch.target_hist.shape[1], batch.target_fut.shape[1]).eval()


def test_output_shapes(batch):
    out = _model(batch)(batch)
    assert isinstance(out, ModelOutput)
    b, t_f = len(batch), batch.target_fut.shape[1]
    assert out.loc.shape == (b, 6, t_f, 2) and out.scale.shape == (b, 6, t_f, 2)
    assert out.logits.shape == (b, 6) and out.embedding.shape == (b, 16)
    assert (out.scale > 0).all() and torch.isfinite(out.loc).all()
    torch.testing.assert_close(out.embedding.norm(dim=1), torch.ones(b))


def test_encode_equals_forward_embedding(batch):
    model = _model(batch)
    torch.testing.assert_close(model.encode(batch), model(batch).embedding)


def test_masked_inputs_do_not_change_the_output(batch):
    model = _model(batch)
    ref = model(batch)
    g = torch.Generator().manual_seed(1)
    junk = lambda x: torch.randn(x.shape, generator=g) * 50
    nbr_mask = batch.nbr_mask.clone()
    nbr_mask[:, -1] = False                                          # drop a neighbour entirely
    base = dataclasses.replace(batch, nbr_mask=nbr_mask)
    ref = model(base)
    noisy = dataclasses.replace(
        base,
        target_hist=torch.where(base.target_hist_mask[..., None], base.target_hist, junk(base.target_hist)),
        nbr_hist=torch.where((base.nbr_hist_mask & base.nbr_mask[..., None])[..., None], base.nbr_hist,
                             junk(base.nbr_hist)),
        lane_nodes=torch.where((base.lane_node_mask & base.lane_mask[..., None])[..., None], base.lane_nodes,
                               junk(base.lane_nodes)))
    out = model(noisy)
    for name in ("loc", "scale", "logits", "embedding"):
        torch.testing.assert_close(getattr(out, name), getattr(ref, name), atol=1e-5, rtol=1e-5)
    # ...while a neighbour that is present does count
    moved = dataclasses.replace(base, nbr_hist=base.nbr_hist + 3.0)
    assert not torch.allclose(model(moved).loc, ref.loc)


def test_history_override_is_used(batch):
    model = _model(batch)
    ref = model(batch)
    same = model(batch, batch.target_hist.clone(), batch.target_hist_mask.clone())
    torch.testing.assert_close(same.loc, ref.loc)
    mask = batch.target_hist_mask.clone()
    mask[:, :4] = False
    other = model(batch, batch.target_hist, mask)
    assert not torch.allclose(other.embedding, ref.embedding)
    torch.testing.assert_close(model.encode(batch, batch.target_hist, mask), other.embedding)


def test_gradients_reach_every_parameter(tmp_path):
    root = write_synthetic_root(tmp_path, {"train": 8}, lanes=True)
    batch = SampleSet.from_part(root / "train").batch(np.arange(8))
    model = _model(batch).train()
    out = model(batch)
    (out.loc.sum() + out.scale.sum() + out.logits.sum() + out.embedding.sum()).backward()
    missing = [n for n, p in model.named_parameters() if p.grad is None or not p.grad.abs().sum() > 0]
    assert missing == []


def test_heads_must_divide_hidden():
    with pytest.raises(ValueError):
        AMDModel(ModelConfig(hidden_dim=30, num_heads=4), 8, 12)


def test_real_nuscenes_mini_with_lanes(nuscenes_pred_raw, tmp_path):
    """The full objective on real nuScenes mini samples (vehicles, lanes): finite, the map is used,
    and a few Adam steps lower the task loss."""
    from typer.testing import CliRunner

    from amdcli.cli import app
    from amdcli.contrastive.moco_dt import MoCoDT
    from amdcli.model.config import ContrastiveConfig, LossConfig
    from amdcli.ablations import ABLATIONS
    from amdcli.train.objective import compute_losses

    res = CliRunner().invoke(app, ["preprocess", "nuscenes", str(nuscenes_pred_raw / "mini"), "--out", str(tmp_path / "out")])
    assert res.exit_code == 0, res.output
    samples = SampleSet.from_part(tmp_path / "out" / "train", max_lanes=16)
    assert samples.arrays["lane_mask"].any(1).all()
    batch = samples.batch(np.arange(24))
    torch.manual_seed(0)
    model = AMDModel(dataclasses.replace(CFG, num_modes=4), samples.history_steps, samples.future_steps).train()
    contrast = ContrastiveConfig(queue_size=32, top_k=8)
    moco = MoCoDT(model, contrast).train()
    opt = torch.optim.Adam(model.parameters(), lr=3e-3)
    g = torch.Generator().manual_seed(0)
    labels = torch.arange(len(samples)) % 3
    task = []
    for step in range(12):
        terms = compute_losses(model, moco, batch, labels, ABLATIONS["full"], LossConfig(), contrast, step / 12, g)
        opt.zero_grad()
        terms.total.backward()
        if step == 0:
            assert torch.isfinite(terms.total)
            lane_grad = sum(p.grad.abs().sum() for p in model.lane_encoder.parameters())
            assert lane_grad > 0                                    # the map reaches the loss
        opt.step()
        task.append(terms.target + terms.reg)
    assert np.mean(task[-3:]) < np.mean(task[:3])


def check_winner_paths(model: AMDModel, batch, nested: tuple[int, ...] = ()) -> None:
    """Decoding only the winner with autograd changes no output and no gradient of the winner-takes-all terms
    (with `model.refine`, the winner is the best proposal and both stages' terms count; with `nested`, the
    winner among the first k modes for each k as well, so several winners per sample, often the same mode)."""
    from amdcli.losses.laplace_nll import laplace_nll
    from amdcli.losses.target_loss import target_loss
    from amdcli.losses.winner import mode_errors
    from amdcli.train.objective import pick_winners

    gt, mask = batch.target_fut, batch.target_fut_mask
    params = list(model.parameters())

    def run(**kw):
        out = model(batch, **kw)
        stages = [(out.loc, out.scale)] + ([(out.proposal_loc, out.proposal_scale)] if out.proposal_loc is not None
                                           else [])
        winners = pick(stages[-1][0].detach()).T                                  # [W, B]
        loss = out.logits.logsumexp(1).mean()
        for loc, scale in stages:
            for winner in winners:
                loss = loss + target_loss(loc, gt, mask, winner) + laplace_nll(loc, scale, gt, mask, winner)
        return out, torch.autograd.grad(loss, params, allow_unused=True)

    def pick(loc):                                                                  # -> [B, W]
        return pick_winners(mode_errors(loc, gt, mask), list(nested))

    full, g_full = run()
    fast, g_fast = run(pick_winner=pick if nested else lambda loc: pick(loc)[:, 0])
    for name in ("loc", "scale", "logits", "proposal_loc"):
        if getattr(full, name) is not None:
            torch.testing.assert_close(getattr(fast, name), getattr(full, name), rtol=1e-5, atol=1e-5)
    for a, b in zip(g_fast, g_full):
        torch.testing.assert_close(a, b, rtol=1e-4, atol=1e-6)


def test_winner_paths_give_the_full_decoders_values_and_gradients(tmp_path):
    root = write_synthetic_root(tmp_path, {"train": 8}, lanes=True)
    batch = SampleSet.from_part(root / "train").batch(np.arange(8))
    torch.manual_seed(0)
    check_winner_paths(AMDModel(CFG, batch.target_hist.shape[1], batch.target_fut.shape[1]).train(), batch)


def test_winner_paths_with_nested_winners_give_the_full_decoders_values_and_gradients(tmp_path):
    root = write_synthetic_root(tmp_path, {"train": 8}, lanes=True)
    batch = SampleSet.from_part(root / "train").batch(np.arange(8))
    torch.manual_seed(0)
    check_winner_paths(AMDModel(CFG, batch.target_hist.shape[1], batch.target_fut.shape[1]).train(), batch, (1, 3))
