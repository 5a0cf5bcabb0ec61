"""Which of the K modes come first: by the model's probability, or by coverage of its predictive mixture.

minADE_k, minFDE_1 and MR_k score the k first modes. Where the mode probabilities are flat (on nuScenes
the modes form a ladder of speeds and the most probable is the best one for ~15 % of targets), the k most
probable modes are k neighbouring rungs, and the first is close to a random rung. `coverage` orders the
modes greedily by the expected distance they leave (the Bayes choice for minADE_k under the model's own
mixture; facility location, as trajectory-set selection in MTR / Wayformer picks representatives):

    first = argmin_c  sum_j p_j D(c, j)
    next  = argmin_c  sum_j p_j min(D(c, j), min_{s chosen} D(s, j))        D = ADE between two modes

Its weights are each mode's greedy gain F(S + c) - F(S) of the coverage F(S) = sum_j p_j max_{s in S}
(M_j - D(s, j)), M_j = max_c D(c, j), normalised to sum 1. F is monotone submodular, so the gains never
increase along the greedy order: the weights sort the modes in that order, as predictions.parquet and the
nuScenes devkit expect. They rank (predictions.parquet's `rank_weight`); the model's own probabilities stay
in `prob`.

With a mirrored prediction (`amd predict --mirror`), the model also predicts the scene reflected y -> -y;
its K modes, reflected back, join the K of the scene itself in the mixture the coverage is measured against
(`mixture`, each view at weight 1/2), while the K modes ranked stay the model's own.

`miss` ranks for the miss rate MR_k as well: the same greedy choice, for the cost a user of MR_k pays, the
endpoint distance plus `cost_m` metres whenever it is at least `radius_m` (a miss), expected under the mixture
of the ranked modes themselves (their probabilities and Laplace scales at the last step, each drawn at a fixed
12 x 12 grid of Laplace quantiles). The coverage's expected ADE spreads the first k modes over the mixture;
this one packs them where the truth is likely to fall within the radius. On the nuScenes ensemble it trades
minADE_5 for MR_5 (docs/evaluate.md "Ranking"); cost_m = 0 is the coverage of the endpoint alone.

A model trained with nested winner-takes-all (`loss.nested_modes`, e.g. [1, 5]) has modes 0..k-1 trained as a
best-of-k set of their own; with the coverage ranking, `nested` keeps those sets first: ranks 0..k-1 are filled
from modes 0..k-1 only (by coverage among themselves), then the next set, and so on. The probability ranking
stays the model's probabilities alone.
"""

from __future__ import annotations

import torch

from amdcli.artifact.recipe import MISS_COST_M, MISS_RADIUS_M, RANKINGS  # the recipe's choices and defaults
MISS_GRID = 12           # Laplace quantiles per axis drawn for each mode


def nested_blocks(k: int, nested: tuple[int, ...] | list[int], device=None) -> torch.Tensor:
    """-> [K] long: which nested set each mode (and each rank) belongs to, 0 for the first (e.g. K = 10,
    nested [1, 5]: 0, 1, 1, 1, 1, 2, ...)."""
    return torch.bucketize(torch.arange(k, device=device), torch.tensor(list(nested), dtype=torch.long, device=device),
                           right=True)


def coverage_ranking(prob: torch.Tensor, loc: torch.Tensor,
                     mixture: tuple[torch.Tensor, torch.Tensor] | None = None,
                     nested: tuple[int, ...] | list[int] = ()) -> tuple[torch.Tensor, torch.Tensor]:
    """prob [B, K] (sums to 1), loc [B, K, T, 2] -> (order [B, K] mode indices, weight [B, K] in that order,
    non-increasing, sums to 1). The coverage is of `mixture` = (prob [B, J], loc [B, J, T, 2]), by default
    the modes' own. One step per mode, vectorised over the batch; identical modes keep the probability
    order with their probabilities as weights. With `nested`, rank r takes a mode of rank r's nested set."""
    mix_prob, mix_loc = (prob, loc) if mixture is None else mixture
    dist = torch.linalg.vector_norm(loc[:, :, None] - mix_loc[:, None], dim=-1).mean(-1)  # [B, K(c), J] ADE
    return greedy_cover(prob, dist, mix_prob, nested)


def laplace_grid(n: int, dtype=torch.float64, device=None) -> torch.Tensor:
    """-> [n * n, 2]: the standard Laplace quantiles at the midpoints of an n x n grid of probabilities."""
    u = (torch.arange(n, dtype=dtype, device=device) + 0.5) / n - 0.5                 # [n] in (-1/2, 1/2)
    u = torch.stack(torch.meshgrid(u, u, indexing="ij"), -1).reshape(-1, 2)          # [n n, 2]
    return -torch.sign(u) * torch.log1p(-2 * u.abs())


def miss_ranking(prob: torch.Tensor, loc: torch.Tensor, scale: torch.Tensor, cost_m: float = MISS_COST_M,
                 radius_m: float = MISS_RADIUS_M, nested: tuple[int, ...] | list[int] = ()
                 ) -> tuple[torch.Tensor, torch.Tensor]:
    """prob [B, K], loc / scale [B, K, T, 2] -> (order [B, K], weight [B, K]) as coverage_ranking, for the
    cost endpoint distance + cost_m * [distance >= radius_m] to draws of the modes' own Laplace mixture."""
    b, k = prob.shape
    eps = laplace_grid(MISS_GRID, loc.dtype, loc.device)                             # [N, 2]
    n = len(eps)
    draw = (loc[:, :, None, -1] + scale[:, :, None, -1] * eps).reshape(b, k * n, 2)  # [B, K N, 2]
    weight = (prob[:, :, None] / n).expand(b, k, n).reshape(b, k * n)                # [B, K N]
    dist = torch.cdist(loc[:, :, -1], draw, compute_mode="donot_use_mm_for_euclid_dist")  # [B, K(c), K N]
    return greedy_cover(prob, torch.where(dist >= radius_m, dist + cost_m, dist), weight, nested)


def greedy_cover(prob: torch.Tensor, dist: torch.Tensor, mix_prob: torch.Tensor,
                 nested: tuple[int, ...] | list[int] = ()) -> tuple[torch.Tensor, torch.Tensor]:
    """The greedy facility-location order of K modes: prob [B, K], dist [B, K(c), J] the cost of mode c for
    mixture point j, mix_prob [B, J] -> (order [B, K], weight [B, K], each step's gain, normalised)."""
    b, k = prob.shape
    block = nested_blocks(k, nested, prob.device)                                           # [K]
    far = dist.max(1).values                                                           # [B, J] M_j
    left = far.clone()                                                                 # [B, J] distance left
    rows = torch.arange(b, device=prob.device)
    taken = torch.zeros(b, k, dtype=torch.bool, device=prob.device)
    order = torch.empty(b, k, dtype=torch.long, device=prob.device)
    gain = torch.empty(b, k, dtype=prob.dtype, device=prob.device)
    # ties (identical modes) go to the more probable mode: a tiny probability bonus breaks them
    bonus = prob * 1e-9 * far.amax(1, keepdim=True).clamp_min(1e-12)                   # [B, K]
    kept = torch.empty_like(dist)                         # [B, K(c), J] one buffer: J is K x 144 for `miss`
    for step in range(k):
        torch.minimum(left[:, None], dist, out=kept)                                   # what c would leave
        after = torch.bmm(kept, mix_prob[:, :, None])[..., 0]                          # [B, K(c)]
        after = (after - bonus).masked_fill(taken | (block != block[step]), float("inf"))
        c = after.argmin(1)                                                            # [B]
        gain[:, step] = ((left - torch.minimum(left, dist[rows, c])) * mix_prob).sum(-1)  # [B]
        left = torch.minimum(left, dist[rows, c])
        taken[rows, c] = True
        order[:, step] = c
    total = gain.sum(1, keepdim=True)                                                  # [B, 1]
    flat = total[:, 0] <= 1e-12                                                        # all modes the same
    weight = gain / total.clamp_min(1e-300)
    if flat.any():
        by_prob = (block * 2.0 - prob[flat]).argsort(dim=1, stable=True)  # prob <= 1: most probable per set
        order[flat] = by_prob
        weight[flat] = prob[flat].gather(1, by_prob)
    weight = weight.clamp_min(0.0).cummin(dim=1).values          # the tie bonus may leave a 1e-9 rise: flatten it
    return order, weight / weight.sum(1, keepdim=True)


def rank_modes(ranking: str, prob: torch.Tensor, loc: torch.Tensor, scale: torch.Tensor,
               mixture: tuple[torch.Tensor, torch.Tensor] | None = None, nested: tuple[int, ...] | list[int] = (),
               miss: tuple[float, float] = (MISS_COST_M, MISS_RADIUS_M)):
    """Reorder the modes by `ranking` ("probability" | "coverage", of `mixture` where given | "miss", at
    `miss` = (cost_m, radius_m); within the `nested` sets): -> (weight [B, K], loc, scale, model_prob [B, K]),
    all in the new order; `weight` is what predictions.parquet stores as `prob`."""
    if ranking not in RANKINGS:
        raise ValueError(f"unknown ranking {ranking!r} (choose from {', '.join(RANKINGS)})")
    if mixture is not None and ranking != "coverage":
        raise ValueError(f"a mixture to cover needs the coverage ranking, not {ranking!r}")
    if ranking == "probability":
        order = prob.argsort(dim=1, descending=True, stable=True)                           # [B, K]
        weight = prob.gather(1, order)
    elif ranking == "coverage":
        order, weight = coverage_ranking(prob, loc, mixture, nested)
    else:
        order, weight = miss_ranking(prob, loc, scale, *miss, nested=nested)
    idx = order[:, :, None, None].expand_as(loc)
    return weight, loc.gather(1, idx), scale.gather(1, idx), prob.gather(1, order)


def pooled_mixture(prob: torch.Tensor, loc: torch.Tensor, prob_m: torch.Tensor,
                   loc_m: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """The modes of a scene [B, K] / [B, K, T, 2] and of its mirror image, already reflected back, as one
    mixture: (prob [B, 2K] summing to 1, loc [B, 2K, T, 2])."""
    return torch.cat([prob, prob_m], 1) / 2, torch.cat([loc, loc_m], 1)
