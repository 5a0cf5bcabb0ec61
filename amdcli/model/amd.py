"""AMDModel: the paper's Fig. 2a network, composing its parts.

    F_tar, F_nbr = AgentEncoder(...)        Eq. 1-2   (amdcli/model/agent_encoder.py)
    F_lane       = LaneEncoder(...)         Eq. 3     (amdcli/model/lane_encoder.py)
    context      = SceneInteraction.context(self-attention over [F_tar, F_nbr, F_lane])
    embedding    = ProjectionHead(context of the target)  -> MoCo-DT, DCL, iterative clustering
    F_cross      = SceneInteraction.modes(...)            Eq. 4
    loc, scale, logits = MultiModalDecoder(F_cross)       Laplace MDN
    loc, scale, logits = ModeRefinement(F_cross, loc, ...) with `model.refine`: the decoder's paths
                         become proposals, corrected once more against the scene (QCNet)

`forward` and `encode` accept an override of the target's history: the augmented views of the
contrastive branch change only the target's trajectory, never its neighbours or the map.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from amdcli.data.samples import AgentBatch
from amdcli.model.agent_encoder import AgentEncoder
from amdcli.model.config import ModelConfig
from amdcli.model.decoder import MultiModalDecoder
from amdcli.model.lane_encoder import LaneEncoder
from amdcli.model.projection import ProjectionHead
from amdcli.model.refinement import ModeRefinement
from amdcli.model.scene_interaction import LANE, NEIGHBOUR, TARGET, SceneInteraction


@dataclass
class ModelOutput:
    loc: torch.Tensor        # [B, K, T_f, 2] Laplace locations, target frame
    scale: torch.Tensor      # [B, K, T_f, 2] Laplace scales (> 0)
    logits: torch.Tensor     # [B, K] mode logits (softmax = mode probabilities)
    embedding: torch.Tensor  # [B, D] L2-normalised contrastive feature
    proposal_loc: torch.Tensor | None = None    # [B, K, T_f, 2] the decoder's paths before refinement
    proposal_scale: torch.Tensor | None = None  # [B, K, T_f, 2] (None without `model.refine`)


class AMDModel(nn.Module):
    def __init__(self, cfg: ModelConfig, history_steps: int, future_steps: int):
        super().__init__()
        d = cfg.hidden_dim
        if d % cfg.num_heads:
            raise ValueError(f"hidden_dim {d} must be a multiple of num_heads {cfg.num_heads}")
        self.cfg = cfg
        self.history_steps, self.future_steps = history_steps, future_steps
        self.agent_encoder = AgentEncoder(d, cfg.num_heads, cfg.encoder_layers, history_steps, cfg.dropout)
        self.lane_encoder = LaneEncoder(d, cfg.num_heads)
        self.interaction = SceneInteraction(d, cfg.num_heads, cfg.num_modes, cfg.scene_layers, cfg.dropout)
        self.projection = ProjectionHead(d, cfg.embedding_dim)
        self.decoder = MultiModalDecoder(d, future_steps, cfg.min_scale)
        self.refinement = (ModeRefinement(d, cfg.num_heads, future_steps, cfg.min_scale, cfg.dropout)
                           if cfg.refine else None)

    def scene_context(self, batch: AgentBatch, target_hist: torch.Tensor | None = None,
                      target_hist_mask: torch.Tensor | None = None,
                      target_only: bool = False) -> tuple[torch.Tensor, torch.Tensor]:
        """Encode every agent and lane and mix them: -> (context [B, 1+N+L, D], valid [B, 1+N+L]);
        with `target_only` the context holds the target's row alone, [B, 1, D]."""
        th = batch.target_hist if target_hist is None else target_hist               # [B, T_h, 2]
        tm = batch.target_hist_mask if target_hist_mask is None else target_hist_mask  # [B, T_h]
        b, n = batch.nbr_mask.shape
        xy = torch.cat([th[:, None], batch.nbr_hist], dim=1)                         # [B, 1+N, T_h, 2]
        mask = torch.cat([tm[:, None], batch.nbr_hist_mask], dim=1)                  # [B, 1+N, T_h]
        types = torch.cat([batch.target_type[:, None], batch.nbr_type], dim=1)       # [B, 1+N]
        exists = torch.cat([torch.ones_like(batch.nbr_mask[:, :1]),
                            batch.nbr_mask & batch.nbr_hist_mask.any(-1)], dim=1)    # [B, 1+N]
        feats = self.agent_encoder(xy[exists], mask[exists], types[exists])          # [M, D] existing agents only
        agents = feats.new_zeros(b, 1 + n, feats.shape[-1]).index_put((exists,), feats)  # [B, 1+N, D]
        lanes, lane_valid = self.lane_encoder(batch.lane_nodes, batch.lane_node_mask, batch.lane_mask,
                                              batch.lane_adj, batch.lane_type)       # [B, L, D], [B, L]
        tokens = torch.cat([agents, lanes], dim=1)                                   # [B, S, D]
        valid = torch.cat([exists, lane_valid], dim=1)                               # [B, S]
        kinds = torch.cat([torch.full_like(exists[:, :1], TARGET, dtype=torch.long),
                           torch.full_like(exists[:, 1:], NEIGHBOUR, dtype=torch.long),
                           torch.full_like(lane_valid, LANE, dtype=torch.long)], dim=1)  # [B, S]
        return self.interaction.context(tokens, kinds, valid, target_only), valid

    def encode(self, batch: AgentBatch, target_hist: torch.Tensor | None = None,
               target_hist_mask: torch.Tensor | None = None) -> torch.Tensor:
        """The contrastive embedding only (no decoder): -> [B, D_emb], unit length. The scene's last
        self-attention layer computes the target's row alone (the other rows feed only the decoder)."""
        context, _ = self.scene_context(batch, target_hist, target_hist_mask, target_only=True)
        return self.projection(context[:, 0])

    def forward(self, batch: AgentBatch, target_hist: torch.Tensor | None = None,
                target_hist_mask: torch.Tensor | None = None, pick_winner=None) -> ModelOutput:
        """With `pick_winner(loc) -> [B]` (training), only the winning mode's path carries a gradient
        (MultiModalDecoder.winner_paths): what winner-takes-all losses need, for less work. With
        `model.refine` the winner is picked among the proposals; every refined path carries a gradient."""
        context, valid = self.scene_context(batch, target_hist, target_hist_mask)  # [B, S, D]
        f_cross = self.interaction.modes(context, valid)                           # [B, K, D]
        if pick_winner is not None and torch.is_grad_enabled():
            loc, scale = self.decoder.winner_paths(f_cross, pick_winner)
        else:
            loc, scale = self.decoder.paths(f_cross)
        embedding = self.projection(context[:, 0])
        if self.refinement is None:
            return ModelOutput(loc=loc, scale=scale, logits=self.decoder.logits(f_cross), embedding=embedding)
        loc_r, scale_r, f_refined = self.refinement(f_cross, loc, context, valid)  # [B, K, T_f, 2] x2, [B, K, D]
        return ModelOutput(loc=loc_r, scale=scale_r, logits=self.decoder.logits(f_refined), embedding=embedding,
                           proposal_loc=loc, proposal_scale=scale)
