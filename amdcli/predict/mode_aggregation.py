"""K modes out of more: the modes of a scene and of its mirror image merged into K by weighted k-means.

With `amd predict --aggregate on` the model's K modes and the K of the mirrored scene (reflected back) form
one mixture of 2K modes, each view at weight 1/2 (mode_ranking.pooled_mixture). Lloyd's k-means in
trajectory space, started from the model's own K modes, merges them into K: each mixture mode joins its
nearest centre (ADE), each centre moves to the probability-weighted mean of its members; a sample whose
assignment no longer changes is done (its centres would stay where they are), so later steps reach only the
samples still moving. The centres are
the modes predicted; a centre's probability is its members' mass and its Laplace scale their weighted mean
scale. A centre no mode joins keeps its place and scale at probability 0. This is how Wayformer merges an
ensemble's modes; for the nuScenes model it lowers minADE_10 on its hold-out (docs/experiments.md "Mode aggregation").
"""

from __future__ import annotations

import torch

ITERATIONS = 10     # Lloyd steps at most; on the nuScenes hold-out a sample's assignment settles after about 3


def aggregate_modes(mix_prob: torch.Tensor, mix_loc: torch.Tensor, mix_scale: torch.Tensor, init_loc: torch.Tensor,
                    init_scale: torch.Tensor, iterations: int = ITERATIONS
                    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """mix_prob [B, J] (sums to 1), mix_loc / mix_scale [B, J, T, 2], init_loc / init_scale [B, K, T, 2]
    -> (prob [B, K] summing to 1, loc [B, K, T, 2], scale [B, K, T, 2]): the K centres of the mixture."""
    b, k = mix_prob.shape[0], init_loc.shape[1]
    loc = init_loc.clone()
    nearest = torch.zeros(mix_prob.shape, dtype=torch.long, device=mix_prob.device)         # [B, J]
    rows = torch.arange(b, device=mix_prob.device)      # the samples whose assignment still changes
    for step in range(max(iterations, 1)):
        here = loc[rows]                                                                     # [R, K, T, 2]
        near = ade(mix_loc[rows], here).argmin(2)                                            # [R, J]
        if step:     # a sample whose assignment stays has its centres where they are: it is done
            moving = (near != nearest[rows]).any(1)                                          # [R]
            rows, near, here = rows[moving], near[moving], here[moving]
            if not len(rows):
                break
        nearest[rows] = near
        member = torch.nn.functional.one_hot(near, k).to(mix_prob.dtype) * mix_prob[rows, :, None]  # [R, J, K]
        mass = member.sum(1)                                                                 # [R, K]
        moved = torch.einsum("bjk,bjtd->bktd", member, mix_loc[rows]) / mass.clamp_min(1e-300)[:, :, None, None]
        loc[rows] = torch.where(mass[:, :, None, None] > 0, moved, here)                     # [R, K, T, 2]
    member = torch.nn.functional.one_hot(nearest, k).to(mix_prob.dtype) * mix_prob[..., None]   # [B, J, K]
    mass = member.sum(1)                                                                     # [B, K]
    scale = torch.einsum("bjk,bjtd->bktd", member, mix_scale) / mass.clamp_min(1e-300)[:, :, None, None]
    scale = torch.where(mass[:, :, None, None] > 0, scale, init_scale)                       # [B, K, T, 2]
    return mass / mass.sum(1, keepdim=True), loc, scale


def ade(paths: torch.Tensor, centres: torch.Tensor) -> torch.Tensor:
    """paths [B, J, T, 2], centres [B, K, T, 2] -> [B, J, K] the ADE between each path and each centre."""
    return torch.linalg.vector_norm(paths[:, :, None] - centres[:, None], dim=-1).mean(-1)
