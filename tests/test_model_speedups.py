"""The speed rewrites of amdcli/model/attention.py compute what PyTorch's modules compute.

Each rewrite is compared with the module it replaces (same weights): outputs and gradients equal up
to float rounding, with padding, in training mode; and the whole AMDModel against a copy of itself
whose attention runs through the modules' own forward (the code before the rewrite).
"""

from __future__ import annotations

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from torch import nn

import amdcli.model.agent_encoder as agent_encoder
import amdcli.model.scene_interaction as scene_interaction
from amdcli.data.samples import SampleSet
from amdcli.data.synthetic import write_synthetic_root
from amdcli.model.amd import AMDModel
from amdcli.model.attention import (check_supported, encoder_layer, encoder_stack, masked_softmax,
                                    multi_head_attention)
from amdcli.model.config import ModelConfig
from amdcli.model.layers import attention_padding

TOL = dict(rtol=1e-5, atol=1e-5)


def _padding(g: torch.Generator, b: int, s: int) -> torch.Tensor:
    """[B, S] bool, True = ignored; every row keeps key 0."""
    pad = torch.rand(b, s, generator=g) < 0.4
    pad[:, 0] = False
    return pad


def _grads(params, out: torch.Tensor, weight: torch.Tensor) -> list[torch.Tensor]:
    return list(torch.autograd.grad((out * weight).sum(), params))


def test_masked_softmax_equals_torch_softmax_with_minus_inf():
    g = torch.Generator().manual_seed(0)
    x = (torch.randn(5, 3, 7, generator=g) * 4).requires_grad_()
    pad = _padding(g, 5, 7)[:, None, :].expand(5, 3, 7)
    w = torch.randn(5, 3, 7, generator=g)
    ref = torch.softmax(x.masked_fill(pad, float("-inf")), -1)
    ours = masked_softmax(x.masked_fill(pad, float("-inf")))
    torch.testing.assert_close(ours, ref, **TOL)
    assert (ours[pad] == 0).all()
    torch.testing.assert_close(_grads([x], ours, w), _grads([x], ref, w), **TOL)


@settings(max_examples=15, deadline=None)
@given(b=st.integers(1, 6), t=st.integers(1, 9), s=st.integers(1, 9), heads=st.sampled_from([1, 2, 4]),
       self_attention=st.booleans(), seed=st.integers(0, 2**16))
def test_multi_head_attention_equals_the_module(b, t, s, heads, self_attention, seed):
    torch.manual_seed(seed)
    g = torch.Generator().manual_seed(seed)
    mha = nn.MultiheadAttention(8, heads, batch_first=True)
    query = torch.randn(b, t, 8, generator=g, requires_grad=True)
    context = query if self_attention else torch.randn(b, s, 8, generator=g, requires_grad=True)
    pad = _padding(g, b, context.shape[1])
    ref = mha(query, context, context, key_padding_mask=pad, need_weights=False)[0]
    ours = multi_head_attention(mha, query, None if self_attention else context, pad)
    torch.testing.assert_close(ours, ref, **TOL)
    w = torch.randn(ref.shape, generator=g)
    params = [*mha.parameters(), query] + ([] if self_attention else [context])
    torch.testing.assert_close(_grads(params, ours, w), _grads(params, ref, w), **TOL)


@pytest.mark.parametrize("layers", [1, 2])
@pytest.mark.parametrize("grad", [True, False], ids=["train-grad", "eval-no-grad"])
def test_encoder_stack_equals_the_module(layers, grad):
    torch.manual_seed(0)
    g = torch.Generator().manual_seed(1)
    layer = nn.TransformerEncoderLayer(16, 4, 32, 0.0, batch_first=True, norm_first=True)
    enc = nn.TransformerEncoder(layer, layers, enable_nested_tensor=False)
    check_supported(enc)
    valid = torch.rand(30, 8, generator=g) < 0.7
    valid[:3] = False                                   # agents with no valid step: attention_padding's case
    pad = attention_padding(valid)
    x = torch.randn(30, 8, 16, generator=g, requires_grad=grad)
    enc.train(grad)
    with torch.set_grad_enabled(grad):
        ref = enc(x, src_key_padding_mask=pad)
        ours = encoder_stack(enc, x, pad)
    torch.testing.assert_close(ours, ref, **TOL)
    # eval without autograd, encoder_stack hands over to the module itself; the layer rewrite must still agree
    with torch.set_grad_enabled(grad):
        direct = x
        for one in enc.layers:
            direct = encoder_layer(one, direct, pad)
    torch.testing.assert_close(direct, ref, **TOL)
    if grad:
        w = torch.randn(ref.shape, generator=g)
        params = [*enc.parameters(), x]
        torch.testing.assert_close(_grads(params, ours, w), _grads(params, ref, w), **TOL)


def test_check_supported_refuses_post_norm_layers():
    layer = nn.TransformerEncoderLayer(16, 4, 32, 0.0, batch_first=True, norm_first=False)
    with pytest.raises(ValueError):
        check_supported(nn.TransformerEncoder(layer, 1, enable_nested_tensor=False))


def _module_path(monkeypatch) -> None:
    """Make the model run its attention through PyTorch's modules, as before the rewrite."""
    def stack(encoder, x, padding, first_only=False):
        out = encoder(x, src_key_padding_mask=padding)
        return out[:, :1] if first_only else out

    def mha(module, query, context, padding):
        kv = query if context is None else context
        return module(query, kv, kv, key_padding_mask=padding, need_weights=False)[0]

    monkeypatch.setattr(agent_encoder, "encoder_stack", stack)
    monkeypatch.setattr(scene_interaction, "encoder_stack", stack)
    monkeypatch.setattr(scene_interaction, "multi_head_attention", mha)


@pytest.mark.parametrize("lanes", [False, True], ids=["no-map", "lanes"])
def test_amd_model_outputs_and_gradients_equal_the_module_path(lanes, tmp_path, monkeypatch):
    root = write_synthetic_root(tmp_path, {"train": 16}, lanes=lanes)
    batch = SampleSet.from_part(root / "train").batch(np.arange(16))
    torch.manual_seed(0)
    model = AMDModel(ModelConfig(hidden_dim=32, num_heads=4, num_modes=6, embedding_dim=16),
                     batch.target_hist.shape[1], batch.target_fut.shape[1]).train()
    params = list(model.parameters())
    g = torch.Generator().manual_seed(2)

    def run():
        out = model(batch)
        parts = (out.loc, out.scale, out.logits, out.embedding)
        loss = sum((p * torch.randn(p.shape, generator=g.manual_seed(3 + i))).sum() for i, p in enumerate(parts))
        return [p.detach() for p in parts], torch.autograd.grad(loss, params)

    ours, ours_grad = run()
    with monkeypatch.context() as m:
        _module_path(m)
        ref, ref_grad = run()
    for a, b in zip(ours, ref):
        torch.testing.assert_close(a, b, **TOL)
    for a, b in zip(ours_grad, ref_grad):
        torch.testing.assert_close(a, b, rtol=1e-4, atol=1e-5)


def test_encode_computes_the_target_row_alone_and_equals_the_full_context(tmp_path):
    root = write_synthetic_root(tmp_path, {"train": 16}, lanes=True)
    batch = SampleSet.from_part(root / "train").batch(np.arange(16))
    torch.manual_seed(0)
    model = AMDModel(ModelConfig(hidden_dim=32, num_heads=4, num_modes=6, embedding_dim=16, scene_layers=2),
                     batch.target_hist.shape[1], batch.target_fut.shape[1]).eval()
    with torch.no_grad():
        full, _ = model.scene_context(batch)                                   # [B, S, D]
        first, _ = model.scene_context(batch, target_only=True)                # [B, 1, D]
        assert first.shape == (16, 1, 32)
        torch.testing.assert_close(first, full[:, :1], **TOL)
        torch.testing.assert_close(model.encode(batch), model.projection(full[:, 0]), **TOL)
