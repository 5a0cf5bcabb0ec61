"""Shapes and masking of the model's parts: agent encoder, lane encoder (GAT), scene interaction, decoder."""

from __future__ import annotations

import torch

from amdcli.model.agent_encoder import AgentEncoder
from amdcli.model.decoder import MultiModalDecoder
from amdcli.model.lane_encoder import GraphAttention, LaneEncoder
from amdcli.model.layers import track_features
from amdcli.model.projection import ProjectionHead
from amdcli.model.scene_interaction import SceneInteraction

D, H = 16, 2


def test_track_features_ignore_masked_values():
    xy = torch.tensor([[[1.0, 2.0], [9.0, 9.0], [2.0, 2.0], [3.0, 2.5]]])
    mask = torch.tensor([[True, False, True, True]])
    f = track_features(xy, mask)
    assert f.shape == (1, 4, 5)
    assert torch.all(f[0, 1] == 0)                                   # masked step: all zero
    assert f[0, 0].tolist() == [1.0, 2.0, 0.0, 0.0, 1.0]              # first valid step: no displacement
    assert f[0, 2].tolist() == [2.0, 2.0, 0.5, 0.0, 1.0]              # across the gap: per-step displacement
    assert f[0, 3].tolist() == [3.0, 2.5, 1.0, 0.5, 1.0]
    leading = track_features(xy, torch.tensor([[False, False, True, True]]))
    assert leading[0, 2].tolist() == [2.0, 2.0, 0.0, 0.0, 1.0]


def test_agent_encoder_shape_and_masked_steps_ignored():
    torch.manual_seed(0)
    enc = AgentEncoder(D, H, 1, 6, dropout=0.0).eval()
    xy = torch.randn(5, 6, 2)
    mask = torch.rand(5, 6) > 0.4
    mask[:, -1] = True
    mask[4] = False                                                  # an agent never observed
    types = torch.tensor([1, 2, 1, 3, 0])
    out = enc(xy, mask, types)
    assert out.shape == (5, D) and torch.isfinite(out).all()
    noisy = torch.where(mask[..., None], xy, torch.randn_like(xy) * 100)
    torch.testing.assert_close(enc(noisy, mask, types), out)
    # the observed values do matter
    assert not torch.allclose(enc(xy + 1.0, mask, types)[:4], out[:4])


def test_graph_attention_follows_adjacency():
    torch.manual_seed(0)
    gat = GraphAttention(D, H)
    x = torch.randn(1, 3, D)
    adj = torch.tensor([[[False, True, False], [True, False, False], [False, False, False]]])
    valid = torch.ones(1, 3, dtype=torch.bool)
    out = gat(x, adj, valid)
    x2 = x.clone()
    x2[0, 2] += 5.0                                                  # lane 2 is adjacent to nobody
    out2 = gat(x2, adj, valid)
    torch.testing.assert_close(out2[0, :2], out[0, :2])
    x3 = x.clone()
    x3[0, 1] += 5.0                                                  # lane 1 is lane 0's neighbour
    assert not torch.allclose(gat(x3, adj, valid)[0, 0], out[0, 0])
    # an invalid neighbour is not attended to
    torch.testing.assert_close(gat(x3, adj, torch.tensor([[True, False, True]]))[0, 0],
                               gat(x, adj, torch.tensor([[True, False, True]]))[0, 0])


def test_lane_encoder_shapes_masks_and_no_map():
    torch.manual_seed(0)
    enc = LaneEncoder(D, H)
    nodes = torch.randn(2, 3, 4, 2)
    node_mask = torch.ones(2, 3, 4, dtype=torch.bool)
    node_mask[0, 1, 2:] = False
    lane_mask = torch.tensor([[True, True, False], [True, False, False]])
    adj = torch.ones(2, 3, 3, dtype=torch.bool)
    types = torch.ones(2, 3, dtype=torch.long)
    f, valid = enc(nodes, node_mask, lane_mask, adj, types)
    assert f.shape == (2, 3, D) and valid.tolist() == lane_mask.tolist()
    assert torch.all(f[~lane_mask] == 0)
    noisy = nodes.clone()
    noisy[0, 1, 2:] = 50.0                                           # masked nodes
    noisy[0, 2] = -50.0                                              # a missing lane
    torch.testing.assert_close(enc(noisy, node_mask, lane_mask, adj, types)[0], f)
    # ETH/UCY: no map at all
    f0, v0 = enc(torch.zeros(2, 1, 1, 2), torch.zeros(2, 1, 1, dtype=torch.bool), torch.zeros(2, 1, dtype=torch.bool),
                 torch.zeros(2, 1, 1, dtype=torch.bool), torch.zeros(2, 1, dtype=torch.long))
    assert f0.shape == (2, 1, D) and not v0.any() and torch.all(f0 == 0)


def test_scene_interaction_shapes_and_padding_ignored():
    torch.manual_seed(0)
    si = SceneInteraction(D, H, num_modes=5, num_layers=1, dropout=0.0).eval()
    tokens = torch.randn(2, 4, D)
    kinds = torch.tensor([[0, 1, 1, 2], [0, 1, 2, 2]])
    valid = torch.tensor([[True, True, False, True], [True, False, False, False]])
    ctx = si.context(tokens, kinds, valid)
    f = si.modes(ctx, valid)
    assert ctx.shape == (2, 4, D) and f.shape == (2, 5, D)
    t2 = tokens.clone()
    t2[~valid] = 99.0
    ctx2 = si.context(t2, kinds, valid)
    torch.testing.assert_close(ctx2[valid], ctx[valid])
    torch.testing.assert_close(si.modes(ctx2, valid), f)
    assert not torch.allclose(f[:, 0], f[:, 1])                      # the modes differ


def test_decoder_shapes_and_positive_scale():
    torch.manual_seed(0)
    dec = MultiModalDecoder(D, future_steps=7, min_scale=1e-3)
    loc, scale, logits = dec(torch.randn(3, 4, D))
    assert loc.shape == (3, 4, 7, 2) and scale.shape == (3, 4, 7, 2) and logits.shape == (3, 4)
    assert (scale >= 1e-3).all()


def test_projection_is_unit_length():
    emb = ProjectionHead(D, 8)(torch.randn(5, D))
    assert emb.shape == (5, 8)
    torch.testing.assert_close(emb.norm(dim=1), torch.ones(5))
