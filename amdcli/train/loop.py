"""fit(): the one training loop for every ablation (paper Table 6 = flags on this loop).

Per step: sample a batch from this rank's shard, `compute_losses` (TA views, MoCo-DT, DCL, task losses),
(which also moves the key encoder at m(t/T) and enqueues the keys), AdamW step, lr step, feature bank.
Per epoch: fill the bank's gaps, iterative clustering at the configured interval (k-means -> the
pseudo-labels used from then on), validation, metrics.csv, last.pt / best.pt, pseudo_labels.parquet,
loss_curve.png. Every `checkpoint_every` steps last.pt is written too, so an interruption loses little.

Exact resume: the shard order is a function of (seed, epoch); model, optimiser, scheduler, MoCo queue,
RNG states, pseudo-labels, the partial feature bank and the partial epoch sums are all in last.pt.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import torch

from amdcli.config import to_dict
from amdcli.contrastive.iterative_clustering import FeatureBank
from amdcli.contrastive.moco_dt import MoCoDT, target_track_groups
from amdcli.data.samples import SampleSet
from amdcli.errors import AmdInputError
from amdcli.model.amd import AMDModel
from amdcli.ablations import ablation_flags
from amdcli.artifact.checkpoint import BEST, LAST, capture_rng
from amdcli.artifact.recipe import PredictionRecipe
from amdcli.train.config import TrainConfig
from amdcli.contrastive.diagnostics import (QUEUE_COLUMNS, chance_losses, gradient_alignment, label_diagnostics,
                                           queue_diagnostics, tail_tags)
from amdcli.train.distributed import (DistInfo, all_gather_cat, all_reduce_mean, init_from_env, shard_indices,
                                      wrap_ddp)
from amdcli.train.labels import cluster_labels, initial_labels, label_agreement, read_init_labels
from amdcli.train.live import LiveProgress, start_up
from amdcli.train.metrics_log import LOSS_TERMS
from amdcli.train.objective import compute_losses
from amdcli.train.parts import NO_VALIDATION, select_parts
from amdcli.train.run_folder import check_run, load_sets, prepare_run, run_recipe
from amdcli.train.schedule import make_scheduler
from amdcli.train.state import RunState
from amdcli.train.validation import validate

TERMS = LOSS_TERMS                                  # the loss terms summed per epoch, in metrics.csv order


@dataclass
class FitResult:
    run_dir: Path
    epochs: int
    steps: int
    best_score: float
    metrics: list[dict]
    weights_hash: str


def weights_hash(model: torch.nn.Module) -> str:
    """A short digest of every parameter and buffer, to compare runs and ranks bit for bit."""
    import hashlib

    h = hashlib.sha256()
    for name, t in sorted(model.state_dict().items()):
        h.update(name.encode())
        h.update(t.detach().cpu().contiguous().numpy().tobytes())
    return h.hexdigest()[:16]


def fit(data_dir: Path, out: Path, cfg: TrainConfig, *, resume: bool = False, overwrite: bool = False,
        init_labels: Path | None = None, device: torch.device | str = "cpu", quiet: bool = False,
        on_step: Callable[[int], None] | None = None) -> FitResult:
    """Train (or continue with `resume`) a run in `out` on the parts of `data_dir` (see parts.py).

    `on_step(step)` runs after every optimiser step (and its checkpoint, if one was due); tests use it
    to interrupt a run. Under torchrun every rank trains on its shard; rank 0 alone writes files.
    """
    device = torch.device(device)
    if cfg.threads > 0:
        torch.set_num_threads(cfg.threads)
    info = init_from_env(device)
    flags = ablation_flags(cfg.ablation)
    parts = select_parts(data_dir, cfg.data.train_part, cfg.data.val_part)
    # the saved config names the parts the run used, defaults resolved (a resume selects the same ones)
    cfg.data.train_part, cfg.data.val_part = parts.train_name, parts.val_name or NO_VALIDATION
    show = info.is_main and not quiet
    with start_up("loading and padding the samples", show):
        train, val = load_sets(parts, cfg.data)
    saved = check_run(Path(out), cfg, train, parts, resume=resume, overwrite=overwrite)
    needs_labels = flags.dcl or flags.ic                 # pseudo-labels feed DCL; IC keeps them current
    _check_sizes(cfg, flags, len(train), parts.train_dir, needs_labels, show)
    steps_per_epoch = _steps_per_epoch(len(train), cfg.batch_size, info, parts.train_dir)
    preset = read_init_labels(init_labels, train, parts.train_name) if needs_labels and not resume else None
    folder = prepare_run(Path(out), cfg, resume=resume, info=info)   # the first write, after every check
    recipe = run_recipe(cfg, train)
    folder.write_recipe(recipe)
    tags = tail_tags(parts.train_dir, train.sample_id) if flags.contrastive and info.is_main else None
    tail = None if tags is None else torch.from_numpy(tags["top_5pct"]).to(device)   # [S], the queue figures

    torch.manual_seed(cfg.seed)                      # identical initial weights on every rank
    model = AMDModel(cfg.model, train.history_steps, train.future_steps).to(device)
    moco = MoCoDT(model, cfg.contrastive).to(device)
    moco.sample_groups = target_track_groups(train).to(device)   # no near-copies of the query as negatives
    params = [p for p in model.parameters() if p.requires_grad]
    optimizer = torch.optim.AdamW(params, lr=cfg.optim.lr, weight_decay=cfg.optim.weight_decay)
    total_steps = cfg.epochs * steps_per_epoch if not cfg.max_steps else min(cfg.max_steps, cfg.epochs * steps_per_epoch)
    epochs = math.ceil(total_steps / steps_per_epoch)
    scheduler = make_scheduler(optimizer, total_steps, cfg.optim.warmup_steps, cfg.optim.min_lr_ratio)
    generator = torch.Generator(device=device)

    if saved is not None:
        state = folder.restore(saved, model, moco, optimizer, scheduler, generator, info)
        if show:
            from amdcli.console import err_console

            err_console.print(f"resuming {folder.path} from last.pt: epoch {state.epoch + 1} of {epochs}, step "
                              f"{state.step} of {total_steps} done", highlight=False, soft_wrap=True)
    else:
        state = RunState(bank=FeatureBank(len(train), cfg.model.embedding_dim))
        if needs_labels and (preset is not None or not flags.ic or cfg.contrastive.label_source != "embedding"):
            # Static labels (noIC) come from the initial encoder (or the motion); with IC on the embedding, as
            # the paper describes it, the first labels are the first clustering of the feature set filled
            # during epoch 1 (L_dcl is 0 until then), which spares encoding the whole training set first.
            with start_up("initial pseudo-labels: encoding + k-means", show and preset is None):
                state.record_labels(-1, initial_labels(model, train, cfg, info, device, preset))
        torch.manual_seed(cfg.seed * 7919 + 1 + info.rank)   # per-rank streams for dropout / augmentation
        generator.manual_seed(cfg.seed * 7919 + 2 + info.rank)
    net = wrap_ddp(model, info, device)
    model.train()
    moco.train()
    labels_dev = state.pseudo_labels.to(device)
    live = LiveProgress(epochs, total_steps, state.step, enabled=info.is_main and not quiet)
    t_run = time.perf_counter() - (state.metrics[-1]["wall_s"] if state.metrics else 0.0)

    with live:
        while state.epoch < epochs:
            order = shard_indices(len(train), cfg.seed, state.epoch, info)
            n_steps = min(steps_per_epoch, total_steps - state.epoch * steps_per_epoch)
            live.start_epoch(state.epoch, n_steps, state.step_in_epoch)
            t_epoch, samples_seen = time.perf_counter(), 0
            while state.step_in_epoch < n_steps:
                s = state.step_in_epoch
                batch = train.batch(order[s * cfg.batch_size:(s + 1) * cfg.batch_size], device)
                progress = state.step / total_steps
                terms = compute_losses(net, moco, batch, labels_dev, flags, cfg.loss, cfg.contrastive,
                                       progress, generator)
                optimizer.zero_grad(set_to_none=True)
                diag = cfg.contrastive.diag_every
                if diag and terms.contrastive is not None and state.step % diag == 0:
                    _add_gradient_diagnostics(state, terms, params)
                if diag and tail is not None and state.step % diag == 0:
                    _add_queue_diagnostics(state, terms, moco, batch.index, cfg, tail,
                                           labels_dev if flags.dcl else None)
                terms.total.backward()
                if cfg.optim.grad_clip > 0:
                    torch.nn.utils.clip_grad_norm_(params, cfg.optim.grad_clip)
                optimizer.step()
                scheduler.step()
                if flags.ic:
                    state.bank.add(all_gather_cat(batch.index.to(device), info),
                                   all_gather_cat(terms.embedding.float(), info))
                values = {"total": float(terms.total.detach()), **{n: float(getattr(terms, n)) for n in TERMS[1:]}}
                for name, v in values.items():
                    state.epoch_sums[name] = state.epoch_sums.get(name, 0.0) + v
                state.epoch_steps += 1
                state.step += 1
                state.step_in_epoch += 1
                samples_seen += len(batch) * info.world_size
                live.step(state.step_in_epoch, samples_seen / max(time.perf_counter() - t_epoch, 1e-9), values)
                if state.step % cfg.checkpoint_every == 0 and state.step_in_epoch < n_steps:
                    folder.save(LAST, _checkpoint(state, cfg, model, moco, optimizer, scheduler, generator,
                                                  info, train, parts, moco.momentum_at(progress), recipe))
                if on_step is not None:
                    on_step(state.step)
            epoch_s = time.perf_counter() - t_epoch
            with live.phase("clustering / validating"):
                row = _end_epoch(state, cfg, flags, model, train, val, info, device, epochs, needs_labels, tags)
            labels_dev = state.pseudo_labels.to(device)
            row.update(step=state.step, lr=scheduler.get_last_lr()[0],
                       momentum=moco.momentum_at(min(state.step / total_steps, 1.0)),
                       samples_per_s=samples_seen / max(epoch_s, 1e-9), epoch_s=epoch_s,
                       wall_s=time.perf_counter() - t_run)
            state.metrics.append(row)
            # best.pt: lowest val minADE over the epochs that validated (lowest loss without a val part)
            score = row["total"] if val is None else row.get("val_min_ade", math.nan)
            improved = not math.isnan(score) and score < state.best_score
            state.best_score = score if improved else state.best_score
            state.epoch += 1
            state.reset_epoch()
            ckpt = _checkpoint(state, cfg, model, moco, optimizer, scheduler, generator, info, train, parts,
                               row["momentum"], recipe)
            folder.save(LAST, ckpt)
            if improved:
                folder.save(BEST, ckpt)
            folder.write_epoch_outputs(state, train, cfg)
            live.end_epoch(row)
    return FitResult(folder.path, state.epoch, state.step, state.best_score, state.metrics, weights_hash(model))


def _steps_per_epoch(n: int, batch_size: int, info: DistInfo, path: Path) -> int:
    per_rank = n // info.world_size
    if per_rank < batch_size:
        raise AmdInputError(path, f"has {n} training samples, fewer than one batch of {batch_size} per process "
                                  f"({info.world_size} processes); lower batch_size or add data")
    return per_rank // batch_size


def _check_sizes(cfg: TrainConfig, flags, n: int, path: Path, needs_labels: bool, show: bool = False) -> None:
    """Refuse a training set too small for the clustering; a MoCo queue as large as the set (a tiny run)
    is clamped to half the set, with a one-line note, and the run's config records the clamped size."""
    if flags.contrastive and cfg.contrastive.queue_size >= n:
        clamped = max(1, n // 2)
        if show:
            from amdcli.console import err_console

            err_console.print(f"note: {n} training samples: contrastive.queue_size {cfg.contrastive.queue_size} "
                              f"-> {clamped}", highlight=False)
        cfg.contrastive.queue_size = clamped
    if needs_labels and cfg.contrastive.n_clusters > n:
        raise AmdInputError(path, f"has {n} training samples, fewer than contrastive.n_clusters "
                                  f"({cfg.contrastive.n_clusters})")


def _add_gradient_diagnostics(state: RunState, terms, params) -> None:
    """Sum this step's contrastive-to-task gradient ratio and cosine on the shared trunk into the epoch's."""
    ratio, cos = gradient_alignment(terms.task, terms.contrastive, params)
    if not (math.isnan(ratio) or math.isnan(cos)):
        for key, v in (("diag_ratio", ratio), ("diag_cos", cos), ("diag_n", 1.0)):
            state.epoch_sums[key] = state.epoch_sums.get(key, 0.0) + v


def _add_queue_diagnostics(state: RunState, terms, moco: MoCoDT, index: torch.Tensor, cfg: TrainConfig,
                           tail: torch.Tensor, labels: torch.Tensor | None) -> None:
    """Sum this step's queue / hard-negative / DCL-positive figures (the queue after the step's enqueue) into
    the epoch's, each with its own count (a figure is NaN where its group is empty)."""
    figures = queue_diagnostics(terms.embedding, moco.queue, moco.queue_index, moco.negative_exclusion(index),
                                cfg.contrastive.top_k, index, tail, labels)
    for key, v in figures.items():
        if not math.isnan(v):
            state.epoch_sums[key] = state.epoch_sums.get(key, 0.0) + v
            state.epoch_sums[key + "_n"] = state.epoch_sums.get(key + "_n", 0.0) + 1.0


def _end_epoch(state: RunState, cfg: TrainConfig, flags, model: AMDModel, train: SampleSet,
               val: SampleSet | None, info: DistInfo, device: torch.device, epochs: int,
               needs_labels: bool, tags: dict | None) -> dict:
    """Epoch means of the loss terms, iterative clustering when due, the diagnostics, validation when due."""
    sums = torch.tensor([state.epoch_sums.get(n, 0.0) for n in TERMS], dtype=torch.float64)
    means = all_reduce_mean(sums, info) / max(state.epoch_steps, 1)
    row = {"epoch": state.epoch + 1, **{n: float(v) for n, v in zip(TERMS, means)}}
    last = state.epoch + 1 == epochs
    if needs_labels and flags.ic and ((state.epoch + 1) % cfg.ic_interval == 0):
        new = cluster_labels(model, train, state, cfg, info, device)
        row["label_ari"] = label_agreement(state.pseudo_labels.numpy(), new.numpy())
        state.record_labels(state.epoch, new)
    if needs_labels:
        row.update(label_diagnostics(state.pseudo_labels.numpy(), tags))
    if flags.contrastive:
        row.update(chance_losses(cfg.batch_size, cfg.contrastive.queue_size, cfg.contrastive.top_k))
    n_diag = state.epoch_sums.get("diag_n", 0.0)
    if n_diag:
        row.update(grad_ratio=state.epoch_sums["diag_ratio"] / n_diag, grad_cos=state.epoch_sums["diag_cos"] / n_diag)
    row.update({k: state.epoch_sums[k] / state.epoch_sums[k + "_n"] for k in QUEUE_COLUMNS
                if state.epoch_sums.get(k + "_n")})
    if val is not None and info.is_main and ((state.epoch + 1) % cfg.val_every == 0 or last):
        row.update(validate(model, val, cfg.val_batch_size, device))
    return row


def _checkpoint(state: RunState, cfg: TrainConfig, model, moco, optimizer, scheduler, generator,
                info: DistInfo, train: SampleSet, parts, momentum: float, recipe: PredictionRecipe) -> dict:
    rng = capture_rng(generator)
    digest = torch.frombuffer(bytearray(weights_hash(model).encode()), dtype=torch.uint8)        # [16]
    rank_hashes = [bytes(r.tolist()).decode() for r in all_gather_cat(digest[None], info)]
    rank_rng = [all_gather_cat(rng["torch"][None], info), all_gather_cat(rng["generator"][None], info)]
    return {"config": to_dict(cfg), "history_steps": train.history_steps, "future_steps": train.future_steps,
            "dt_s": train.dt_s, "ablation": cfg.ablation, "train_part": parts.train_name,
            "val_part": parts.val_name, **state.to_dict(), "model": model.state_dict(),
            "optimizer": optimizer.state_dict(), "scheduler": scheduler.state_dict(), "moco": moco.state_dict(),
            "momentum": float(momentum), "rng": rng,
            "rank_rng": {"torch": rank_rng[0], "generator": rank_rng[1], "world_size": info.world_size},
            "rank_weights": rank_hashes, "recipe": recipe.to_dict()}
