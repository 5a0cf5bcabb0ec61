"""Agent encoder, paper Eq. 1-2: F = phi_G(phi_T(phi_M(x)) + phi_M(x)).

phi_M: MLP embedding of each observed step (position, displacement, validity) plus the agent-type
embedding; phi_T: a Transformer encoder over the T_h steps (invalid steps masked as keys), with the
residual of the equation; phi_G: a GRU whose final hidden state is the agent's feature ("driver memory
decay"). One encoder serves the target and all neighbours (vehicles and pedestrians alike, told apart
by the type embedding), in one pass over only the agents that exist.
"""

from __future__ import annotations

import torch
from torch import nn

from amdcli.data.schema import AGENT_TYPES
from amdcli.model.attention import check_supported, encoder_stack
from amdcli.model.layers import MLP, TRACK_FEATURES, gru_last, attention_padding, small_embedding, track_features


class AgentEncoder(nn.Module):
    def __init__(self, hidden_dim: int, num_heads: int, num_layers: int, history_steps: int, dropout: float):
        super().__init__()
        d = hidden_dim
        self.phi_m = MLP(TRACK_FEATURES, d, d)
        self.type_embed = small_embedding(len(AGENT_TYPES), d)
        self.step_embed = nn.Parameter(torch.randn(history_steps, d) * 0.02)   # [T_h, D] positional encoding
        layer = nn.TransformerEncoderLayer(d, num_heads, 2 * d, dropout, batch_first=True, norm_first=True)
        self.phi_t = nn.TransformerEncoder(layer, num_layers, enable_nested_tensor=False)
        check_supported(self.phi_t)
        self.phi_g = nn.GRU(d, d, batch_first=True)

    def forward(self, xy: torch.Tensor, mask: torch.Tensor, agent_type: torch.Tensor) -> torch.Tensor:
        """xy [M, T_h, 2] (target frame), mask [M, T_h] bool, agent_type [M] long -> F [M, D].

        Values at masked steps do not change the output; an agent with no valid step gets a feature
        that depends on its type only (callers mask such agents out anyway).
        """
        m = mask.unsqueeze(-1)                                                   # [M, T_h, 1]
        e = self.phi_m(track_features(xy, mask)) + self.type_embed(agent_type)[:, None]  # [M, T_h, D]
        t = encoder_stack(self.phi_t, e + self.step_embed, attention_padding(mask))  # [M, T_h, D] = phi_t(...)
        h = e + torch.where(m, t, torch.zeros_like(t))                           # [M, T_h, D] phi_T(.) + phi_M(.)
        return gru_last(self.phi_g, h)                                           # [M, D]
