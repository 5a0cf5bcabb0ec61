"""The training objective, paper Eq. 9-10, for one batch and any ablation.

    L_task = L_target + gamma1 L_reg + gamma2 L_cls
    L      = L_task + lambda1 L_moco + lambda2 L_dcl

(with `loss.nested_modes`, L_target and L_reg once more for the winner among the first k modes, each k).

The two views of a sample:
- query view: the raw history (only randomly rotated, mirrored or scaled, with the whole scene, if
  `augment.random_rotation`, `augment.random_mirror` or `augment.random_scale` is on). The query
  model's forward on it gives the predictions for L_task and the query embedding q for L_moco / L_dcl:
  one forward with gradient per step.
- key view: the history after TA (a random non-empty subset of Simplify/Shift/Mask/Subset), encoded
  by MoCo-DT's momentum key encoder without gradient: k = q_i+ of the paper. With TA off (noTA, base)
  the key view is the raw history as well, so q and k differ only through the key encoder's weights.
Neighbours and lanes are the same in both views.

In training mode (`model.training`) a call also moves the key encoder (momentum m at `progress`) before
encoding the keys and enqueues the keys after the losses, as MoCo's forward does; in eval mode it only
evaluates. `pseudo_labels` is the [S] long tensor of the current labels of the training set (indexed by
`batch.index`, -1 = none yet); None or no labelled anchor leaves L_dcl at 0. For batches of any other
set (validation) pass None: their `batch.index` does not index the training set.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import torch
from torch import nn

from amdcli.augment.trajectory_augmentation import augment_trajectories, random_mirror, random_rotation, random_scale
from amdcli.contrastive.moco_dt import MoCoDT, top_k_hard_negatives, unwrap
from amdcli.data.samples import AgentBatch
from amdcli.errors import AmdInputError
from amdcli.losses.dcl_loss import dcl_loss
from amdcli.losses.laplace_nll import laplace_nll
from amdcli.losses.mode_classification import mode_classification
from amdcli.losses.moco_loss import moco_loss
from amdcli.losses.target_loss import target_loss
from amdcli.losses.winner import mode_errors, soft_mode_targets
from amdcli.model.config import ContrastiveConfig, LossConfig
from amdcli.ablations import AblationFlags


@dataclass
class LossTerms:
    total: torch.Tensor      # scalar with gradient
    target: float
    reg: float
    cls: float
    moco: float
    dcl: float
    embedding: torch.Tensor  # [B, D] detached query embeddings, for the feature bank
    momentum: float = float("nan")  # m used this step (NaN: no key-encoder update)
    task: torch.Tensor | None = None         # L_task with gradient (for the gradient diagnostics)
    contrastive: torch.Tensor | None = None  # lambda1 L_moco + lambda2 L_dcl with gradient (None: no term)


def _check(loss_cfg: LossConfig) -> None:
    """Settings that select code paths must name one that exists."""
    if loss_cfg.winner not in ("ade", "fde"):
        raise AmdInputError(None, f"config key 'loss.winner' must be 'ade' or 'fde', got {loss_cfg.winner!r}")
    if loss_cfg.cls_target not in ("soft", "hard"):
        raise AmdInputError(None, f"config key 'loss.cls_target' must be 'soft' or 'hard', got {loss_cfg.cls_target!r}")


def check_nested_modes(nested: list[int], num_modes: int, refine: bool) -> None:
    """`loss.nested_modes` must name set sizes 1..K-1 (K = `model.num_modes`), and not with `model.refine`."""
    if any(not 1 <= k < num_modes for k in nested):
        raise AmdInputError(None, f"config key 'loss.nested_modes' must hold sizes from 1 to {num_modes - 1} "
                                  f"(model.num_modes - 1), got {list(nested)!r}")
    if nested and refine:
        raise AmdInputError(None, "config keys 'loss.nested_modes' and 'model.refine' cannot be combined")


def pick_winners(errors: torch.Tensor, nested: list[int]) -> torch.Tensor:
    """errors [B, K] -> [B, 1 + len(nested)]: the winner among all modes, then among the first k for each k."""
    return torch.stack([errors.argmin(1)] + [errors[:, :k].argmin(1) for k in nested], dim=1)


def compute_losses(model: nn.Module, moco: MoCoDT | None, batch: AgentBatch, pseudo_labels: torch.Tensor | None,
                   flags: AblationFlags, loss_cfg: LossConfig, contrast_cfg: ContrastiveConfig, progress: float,
                   generator: torch.Generator) -> LossTerms:
    """All loss terms of one batch; `model` may be wrapped in DistributedDataParallel."""
    _check(loss_cfg)
    training = unwrap(model).training                                        # DDP wrapper or not
    aug = contrast_cfg.augment
    if training and aug.random_rotation:
        batch = random_rotation(batch, generator, aug.rotation_max_deg)
    if training and aug.random_mirror:
        batch = random_mirror(batch, generator)
    if training and aug.random_scale:
        batch = random_scale(batch, generator, aug.scale_min, aug.scale_max)
    raw_hist, raw_mask = batch.target_hist, batch.target_hist_mask            # [B, T_h, 2], [B, T_h]
    if training and flags.ta and aug.query_p > 0:   # TA on what the predictor learns from too (docs/model.md "Two views")
        batch = _augment_query(batch, aug, generator)
    gt, gt_mask = batch.target_fut, batch.target_fut_mask                    # [B, T_f, 2], [B, T_f]
    # query view; only the winning mode's path is decoded with autograd (the WTA terms train no other)
    nested = list(loss_cfg.nested_modes)
    check_nested_modes(nested, unwrap(model).cfg.num_modes, unwrap(model).cfg.refine)
    out = model(batch, pick_winner=lambda loc: pick_winners(mode_errors(loc, gt, gt_mask, loss_cfg.winner), nested))
    errors = mode_errors(out.loc.detach(), gt, gt_mask, loss_cfg.winner)     # [B, K] metres
    refined = out.proposal_loc is not None
    # with refinement the winner is the best proposal (QCNet): both stages train the same mode
    winner = (mode_errors(out.proposal_loc.detach(), gt, gt_mask, loss_cfg.winner) if refined else errors).argmin(dim=1)
    fde_w = loss_cfg.target_fde_weight
    l_target = target_loss(out.loc, gt, gt_mask, winner, fde_weight=fde_w)
    l_reg = laplace_nll(out.loc, out.scale, gt, gt_mask, winner)
    cls_target = winner if loss_cfg.cls_target == "hard" else soft_mode_targets(errors, loss_cfg.cls_temperature_m)
    l_cls = mode_classification(out.logits, cls_target, gt_mask)
    total = loss_cfg.target_weight * l_target + loss_cfg.gamma1 * l_reg + loss_cfg.gamma2 * l_cls
    for winner_k in pick_winners(errors, nested)[:, 1:].T:  # nested WTA: modes 0..k-1 as a best-of-k set
        total = total + (loss_cfg.target_weight * target_loss(out.loc, gt, gt_mask, winner_k, fde_weight=fde_w)
                         + loss_cfg.gamma1 * laplace_nll(out.loc, out.scale, gt, gt_mask, winner_k))
    if refined:  # the proposals keep their own winner-takes-all terms
        total = total + (loss_cfg.target_weight * target_loss(out.proposal_loc, gt, gt_mask, winner, fde_weight=fde_w)
                         + loss_cfg.gamma1 * laplace_nll(out.proposal_loc, out.proposal_scale, gt, gt_mask, winner))
    task = total
    # Keeps the projection head in the graph when no contrastive term uses it (DDP wants every
    # parameter to get a gradient each step); adds exactly 0.
    total = total + 0.0 * out.embedding.sum()
    zero = torch.zeros((), device=total.device)
    l_moco, l_dcl, m = zero, zero, float("nan")

    if flags.contrastive and moco is not None:
        q = out.embedding                                                    # [B, D]
        if flags.ta:
            key_hist, key_mask, _ = augment_trajectories(raw_hist, raw_mask, aug, generator)
        else:
            key_hist, key_mask = raw_hist, raw_mask
        if training:
            m = moco.momentum_at(progress)
            moco.update_key_encoder(model, m)
        k = moco.keys(batch, key_hist, key_mask)                             # [B, D] q_i+
        queue = moco.queue.clone()                                           # [Q, D] before this batch's keys
        if flags.moco:
            # [B, Q] the query's own track's keys; batch.index is a training-set index only in training
            not_negative = moco.negative_exclusion(batch.index) if training else None
            negatives = top_k_hard_negatives(q, queue, contrast_cfg.top_k, not_negative)  # [B, K]
            l_moco = moco_loss(q, k, negatives, contrast_cfg.moco_temperature)
            total = total + loss_cfg.lambda1 * l_moco
        if flags.dcl and pseudo_labels is not None:
            labels_all = torch.as_tensor(pseudo_labels, dtype=torch.long, device=q.device)  # [S]
            labels = labels_all[batch.index]                                 # [B]
            if bool((labels >= 0).any()):
                l_dcl = dcl_loss(q, k, queue, labels, moco.queue_labels(labels_all), contrast_cfg.alpha,
                                 contrast_cfg.dcl_temperature)
                total = total + loss_cfg.lambda2 * l_dcl
        if training:
            moco.enqueue(k, batch.index)

    contrastive = loss_cfg.lambda1 * l_moco + loss_cfg.lambda2 * l_dcl
    return LossTerms(total=total, target=float(l_target.detach()), reg=float(l_reg.detach()),
                     cls=float(l_cls.detach()), moco=float(l_moco.detach()), dcl=float(l_dcl.detach()),
                     embedding=out.embedding.detach(), momentum=m, task=task,
                     contrastive=contrastive if contrastive.requires_grad else None)


def _augment_query(batch: AgentBatch, aug, generator: torch.Generator) -> AgentBatch:
    """The batch with the TA view of the target's history for a random `aug.query_p` share of its samples."""
    hist, mask, _ = augment_trajectories(batch.target_hist, batch.target_hist_mask, aug, generator)
    pick = torch.rand(len(batch), generator=generator, device=hist.device) < aug.query_p     # [B]
    return dataclasses.replace(batch, target_hist=torch.where(pick[:, None, None], hist, batch.target_hist),
                               target_hist_mask=torch.where(pick[:, None], mask, batch.target_hist_mask))
