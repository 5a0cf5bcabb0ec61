"""Batch-first multi-head attention and pre-norm Transformer encoder layers, run on the weights of
PyTorch's own modules (`nn.MultiheadAttention`, `nn.TransformerEncoderLayer`, `nn.TransformerEncoder`).

Why: the models' sequences are tiny (8 history steps per agent, ~18 scene tokens) and many (~1000
agents per batch). There PyTorch's module path costs several times the arithmetic: it transposes
batch-first inputs to sequence-first and back, splits the packed q/k/v projection through copies
(whose backward zero-fills and copies again), and the CPU flash-attention kernel has a large fixed
cost per (agent, head). Here q/k/v come from one matmul, stay batch-first, and the attention is two
batched matmuls and a softmax. Same parameters (the state dict is unchanged), same function: outputs
equal the modules' up to float rounding (tests/test_model_speedups.py). Dropout is applied at the
modules' places with their rates (attention weights, after attention, inside and after the
feed-forward); its random masks are drawn differently from PyTorch's, so runs with dropout > 0 are
not bit-identical to the module path (the default is dropout 0).
"""

from __future__ import annotations

import math

import torch
from torch import nn
from torch.nn import functional as F


def masked_softmax(scores: torch.Tensor) -> torch.Tensor:
    """softmax over the last dim, as exp(x - max) / sum. On this CPU build `torch.softmax` over short
    rows (8-20 keys) costs ~80x an `exp` of the same tensor; this form does not. The max is detached:
    the softmax does not depend on the shift, so the gradient is the same. -inf entries get weight 0;
    every row needs one finite entry."""
    e = (scores - scores.detach().amax(dim=-1, keepdim=True)).exp()
    return e / e.sum(dim=-1, keepdim=True)


def _heads(x: torch.Tensor, n_heads: int) -> torch.Tensor:
    """[B, S, D] -> [B, H, S, D/H]."""
    b, s, d = x.shape
    return x.view(b, s, n_heads, d // n_heads).transpose(1, 2)


def multi_head_attention(mha: nn.MultiheadAttention, query: torch.Tensor, context: torch.Tensor | None,
                         padding: torch.Tensor) -> torch.Tensor:
    """`mha(query, context, context, key_padding_mask=padding, need_weights=False)[0]` for a batch-first
    module with packed projections: query [B, T, D], context [B, S, D] (None = self-attention over
    `query`), padding [B, S] bool (True = ignored key; a row must keep at least one key) -> [B, T, D]."""
    d, h = mha.embed_dim, mha.num_heads
    w, bias = mha.in_proj_weight, mha.in_proj_bias                              # [3D, D], [3D]
    if context is None:
        q, k, v = F.linear(query, w, bias).chunk(3, dim=-1)                     # [B, T, D] each
    else:
        q = F.linear(query, w[:d], bias[:d])                                    # [B, T, D]
        k, v = F.linear(context, w[d:], bias[d:]).chunk(2, dim=-1)              # [B, S, D] each
    q, k, v = _heads(q, h), _heads(k, h), _heads(v, h)                          # [B, H, T|S, D/H]
    scores = (q * (1.0 / math.sqrt(d // h))) @ k.transpose(-1, -2)              # [B, H, T, S]
    scores = scores.masked_fill(padding[:, None, None, :], float("-inf"))
    att = F.dropout(masked_softmax(scores), mha.dropout, mha.training)  # [B, H, T, S]
    out = (att @ v).transpose(1, 2).reshape(query.shape[0], query.shape[1], d)  # [B, T, D]
    return mha.out_proj(out)


def encoder_layer(layer: nn.TransformerEncoderLayer, x: torch.Tensor, padding: torch.Tensor) -> torch.Tensor:
    """`layer(x, src_key_padding_mask=padding)` of a batch-first, pre-norm (norm_first) ReLU layer:
    x [B, S, D], padding [B, S] bool -> [B, S, D]."""
    train = layer.training
    x = x + F.dropout(multi_head_attention(layer.self_attn, layer.norm1(x), None, padding), layer.dropout1.p, train)
    ff = layer.linear2(F.dropout(F.relu(layer.linear1(layer.norm2(x))), layer.dropout.p, train))
    return x + F.dropout(ff, layer.dropout2.p, train)


def encoder_layer_first(layer: nn.TransformerEncoderLayer, x: torch.Tensor, padding: torch.Tensor) -> torch.Tensor:
    """`encoder_layer(layer, x, padding)[:, :1]` without computing the other rows: the first token attends
    over all of x [B, S, D] (padding [B, S]) and only its row goes through the feed-forward -> [B, 1, D]."""
    train = layer.training
    h = layer.norm1(x)                                                          # [B, S, D]
    x0 = x[:, :1] + F.dropout(multi_head_attention(layer.self_attn, h[:, :1], h, padding), layer.dropout1.p, train)
    ff = layer.linear2(F.dropout(F.relu(layer.linear1(layer.norm2(x0))), layer.dropout.p, train))
    return x0 + F.dropout(ff, layer.dropout2.p, train)                          # [B, 1, D]


def encoder_stack(encoder: nn.TransformerEncoder, x: torch.Tensor, padding: torch.Tensor,
                  first_only: bool = False) -> torch.Tensor:
    """`encoder(x, src_key_padding_mask=padding)` for a stack of `encoder_layer`-compatible layers;
    with `first_only`, just its first row [B, 1, D] (the last layer then computes only that row: the
    target's contextual feature, all the contrastive embedding needs).

    Without autograd in eval mode (the key encoder, `amd cluster`, prediction) PyTorch's fused
    inference kernel is a little faster than this code for whole outputs, so the module runs there."""
    if not first_only and not (encoder.training or torch.is_grad_enabled()):
        return encoder(x, src_key_padding_mask=padding)
    layers = list(encoder.layers)
    for layer in layers[:-1] if first_only else layers:
        x = encoder_layer(layer, x, padding)
    if first_only:
        x = encoder_layer_first(layers[-1], x, padding)
    return x if encoder.norm is None else encoder.norm(x)


def check_supported(encoder: nn.TransformerEncoder) -> None:
    """Refuse, at construction, a layer configuration `encoder_layer` does not reproduce."""
    for layer in encoder.layers:
        if not (layer.norm_first and layer.self_attn.batch_first and layer.self_attn._qkv_same_embed_dim
                and layer.activation is F.relu and layer.self_attn.in_proj_bias is not None
                and layer.self_attn.bias_k is None):
            raise ValueError("encoder_layer supports batch-first, pre-norm, ReLU layers with packed biased q/k/v")
