"""K modes out of more: the modes of a scene and of its mirror image merged into K by weighted k-means.

With `amd predict --aggregate on` the model's K modes and the K of the mirrored scene (reflected back) form
one mixture of 2K modes, each view at weight 1/2 (mode_ranking.pooled_mixture). Lloyd's k-means in
trajectory space, started from the model's own K modes, merges them into K: each mixture mode joins its
nearest centre (ADE), each centre moves to the probability-weighted mean of its members. The centres are
the modes predicted; a centre's probability is its members' mass and its Laplace scale their weighted mean
scale. A centre no mode joins keeps its place and scale at probability 0. This is how Wayformer merges an
ensemble's modes; for the nuScenes model it lowers minADE_10 on its hold-out (docs/experiments.md "Mode aggregation").
"""

from __future__ import annotations

import torch

ITERATIONS = 10     # Lloyd steps; on the nuScenes hold-out the assignment no longer changes after about 3


def aggregate_modes(mix_prob: torch.Tensor, mix_loc: torch.Tensor, mix_scale: torch.Tensor, init_loc: torch.Tensor,
                    init_scale: torch.Tensor, iterations: int = ITERATIONS
                    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """mix_prob [B, J] (sums to 1), mix_loc / mix_scale [B, J, T, 2], init_loc / init_scale [B, K, T, 2]
    -> (prob [B, K] summing to 1, loc [B, K, T, 2], scale [B, K, T, 2]): the K centres of the mixture."""
    k = init_loc.shape[1]
    loc, nearest = init_loc, None
    for _ in range(max(iterations, 1)):
        dist = torch.linalg.vector_norm(mix_loc[:, :, None] - loc[:, None], dim=-1).mean(-1)  # [B, J, K] ADE
        if nearest is not None and torch.equal(dist.argmin(2), nearest):
            break            # the same assignment moves the centres to where they are: every later step is this one
        nearest = dist.argmin(2)                                                              # [B, J]
        member = torch.nn.functional.one_hot(nearest, k).to(mix_prob.dtype) * mix_prob[..., None]  # [B, J, K]
        mass = member.sum(1)                                                                  # [B, K]
        moved = torch.einsum("bjk,bjtd->bktd", member, mix_loc) / mass.clamp_min(1e-300)[:, :, None, None]
        loc = torch.where(mass[:, :, None, None] > 0, moved, loc)                             # [B, K, T, 2]
    scale = torch.einsum("bjk,bjtd->bktd", member, mix_scale) / mass.clamp_min(1e-300)[:, :, None, None]
    scale = torch.where(mass[:, :, None, None] > 0, scale, init_scale)                       # [B, K, T, 2]
    return mass / mass.sum(1, keepdim=True), loc, scale
