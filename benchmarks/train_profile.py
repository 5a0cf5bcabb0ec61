"""Where a training step's time goes, at the ETH/UCY configuration: samples/s of the full model and of `base`
(the baseline measured in the same run), and the share of each part of a full step. (Whole-epoch speed of
`amd train` against an earlier commit: benchmarks/train.py.)

    .venv/bin/python benchmarks/train_profile.py [--data PREPROCESSED_ROOT] [--steps 40] [--threads 2]

Without --data, the 'eth' leave-one-out split of ../shared/data/eth_ucy is preprocessed into a temporary
folder first. Each ablation trains one epoch of `steps` batches of 64 (default model: D=64, K=20) through
fit() itself. Shares are exclusive wall times of the named functions (patched with timers here only):
encoder = query AMDModel.scene_context (agent/lane encoders + interaction), decoder = the rest of the query
forward, MoCo = key encoder (its whole encoding pass) + momentum update + enqueue + Top-K + L_moco, TA = augmentation, DCL = L_dcl,
backward + AdamW, clustering = k-means (initial + end of epoch). The clustering share of a real epoch is
measured separately: k-means on the full training bank vs the time one epoch of it takes at the measured speed.

Speed is given per wall second and per CPU second of this process (time.process_time; with 1 thread the
latter does not depend on what else the machine runs). `full (module attention)` is the baseline of the
speed-ups in amdcli/model/attention.py, measured in the same run: the full model with its attention run
through PyTorch's own modules again (nn.TransformerEncoder / nn.MultiheadAttention forward), as before.
"""

from __future__ import annotations

import argparse
import functools
import os
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("AMD_SHARED_DATA", ROOT.parent / "shared" / "data"))


class ExclusiveTimer:
    """Wall time per label, exclusive of nested timed calls (a stack of open timers)."""

    def __init__(self):
        self.total = defaultdict(float)
        self.stack: list[list] = []

    def wrap(self, label: str, fn, inherit: tuple[str, ...] = ()):
        """Time `fn` under `label`; inside an open timer whose label is in `inherit`, under that label."""
        @functools.wraps(fn)
        def timed(*args, **kwargs):
            own = self.stack[-1][0] if self.stack and self.stack[-1][0] in inherit else label
            frame = [own, 0.0]                   # [label, time spent in nested timed calls]
            self.stack.append(frame)
            t0 = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                dt = time.perf_counter() - t0
                self.stack.pop()
                self.total[own] += dt - frame[1]
                if self.stack:
                    self.stack[-1][1] += dt
        return timed


def instrument(timer: ExclusiveTimer) -> None:
    import amdcli.train.labels as labels
    import amdcli.train.objective as objective
    from amdcli.contrastive.moco_dt import MoCoDT
    from amdcli.model.amd import AMDModel

    # the key encoder's encoding (MoCoDT.keys -> encode -> scene_context) counts as MoCo, not as encoder
    AMDModel.scene_context = timer.wrap("encoder", AMDModel.scene_context, inherit=("moco",))
    AMDModel.forward = timer.wrap("decoder", AMDModel.forward)
    for name in ("keys", "update_key_encoder", "enqueue"):
        setattr(MoCoDT, name, timer.wrap("moco", getattr(MoCoDT, name)))
    objective.top_k_hard_negatives = timer.wrap("moco", objective.top_k_hard_negatives)
    objective.moco_loss = timer.wrap("moco", objective.moco_loss)
    objective.augment_trajectories = timer.wrap("ta", objective.augment_trajectories)
    objective.dcl_loss = timer.wrap("dcl", objective.dcl_loss)
    torch.Tensor.backward = timer.wrap("backward+adamw", torch.Tensor.backward)
    torch.optim.AdamW.step = timer.wrap("backward+adamw", torch.optim.AdamW.step)
    labels.kmeans_labels = timer.wrap("clustering", labels.kmeans_labels)


def module_attention():
    """Context in which the model's attention runs through PyTorch's modules (the code before the speed-up)."""
    import contextlib

    import amdcli.model.agent_encoder as agent_encoder
    import amdcli.model.scene_interaction as scene_interaction

    def stack(encoder, x, padding, first_only=False):
        out = encoder(x, src_key_padding_mask=padding)
        return out[:, :1] if first_only else out

    def mha(module, query, context, padding):
        kv = query if context is None else context
        return module(query, kv, kv, key_padding_mask=padding, need_weights=False)[0]

    @contextlib.contextmanager
    def patched():
        saved = agent_encoder.encoder_stack, scene_interaction.encoder_stack, scene_interaction.multi_head_attention
        agent_encoder.encoder_stack = scene_interaction.encoder_stack = stack
        scene_interaction.multi_head_attention = mha
        try:
            yield
        finally:
            agent_encoder.encoder_stack, scene_interaction.encoder_stack, scene_interaction.multi_head_attention = saved
    return patched()


def eth_root(tmp: Path) -> Path:
    from amdcli.preprocess.eth_ucy import EthUcyConfig, preprocess_eth_ucy

    raw = tmp / "raw"
    raw.mkdir()
    (raw / "eth").symlink_to(SHARED / "eth_ucy" / "eth")
    preprocess_eth_ucy(raw, tmp / "data", EthUcyConfig(workers=2), quiet=True)
    return tmp / "data"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=None)
    ap.add_argument("--steps", type=int, default=40)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--ddp", action="store_true", help="also: full model under torchrun, 2 processes x 1 thread")
    ap.add_argument("--ab", type=int, default=0, metavar="N",
                    help="also: N training steps each of the new and the module attention, alternating on the "
                         "same batches, in CPU time (the steadiest before/after figure on a loaded machine)")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)

    from amdcli.cluster.encode import encode_all
    from amdcli.contrastive.iterative_clustering import kmeans_labels
    from amdcli.data.samples import SampleSet
    from amdcli.train.config import resolve_train_config
    from amdcli.train.loop import fit

    tmp = Path(tempfile.mkdtemp(prefix="amd-bench-train-"))
    root = args.data or eth_root(tmp)
    timer = ExclusiveTimer()
    instrument(timer)
    results = {}
    runs = {"base": "base", "full": "full", "full (module attention)": "full"}
    for name, ablation in runs.items():
        stamps: list[float] = []
        cpu: list[float] = []

        def on_step(step: int) -> None:
            stamps.append(time.perf_counter())
            cpu.append(time.process_time())
            if step == 1:                        # the first step warms up; measure from the second on
                kept = timer.total.get("clustering", 0.0)
                timer.total.clear()
                timer.total["clustering"] = kept

        cfg = resolve_train_config(None, [f'ablation="{ablation}"', "epochs=1", "batch_size=64",
                                          'data.train_part="eth/train"', 'data.val_part="none"',
                                          f"data.limit_train={args.steps * 64}", "checkpoint_every=100000",
                                          "contrastive.queue_size=1024"])
        timer.total.clear()
        run_dir = tmp / f"run-{name.replace(' ', '-').strip('()')}"
        if name == "full (module attention)":
            with module_attention():
                fit(root, run_dir, cfg, quiet=True, on_step=on_step)
        else:
            fit(root, run_dir, cfg, quiet=True, on_step=on_step)
        steps, cpu_steps = np.diff(stamps), np.diff(cpu)                         # [steps - 1] seconds
        shares = dict(timer.total)
        results[name] = dict(median=64 / float(np.median(steps)), mean=64 / float(steps.mean()),
                             cpu=64 / float(np.median(cpu_steps)), step_s=float(steps.sum()), shares=shares)

    print(f"amd train speed, ETH/UCY 'eth' split, batch 64, D=64, K=20, {args.steps} steps, "
          f"{torch.get_num_threads()} threads, load average {os.getloadavg()[0]:.1f} (machine shared)")
    for name, r in results.items():
        print(f"  {name:24s} {r['median']:7.1f} samples/s at the median step, {r['mean']:7.1f} over all steps, "
              f"{r['cpu']:7.1f} samples per CPU-second of this process (median step)")
    full = results["full"]["median"]
    print(f"  full / base = {full / results['base']['median']:.2f} (median steps)")
    before = results["full (module attention)"]
    print(f"  full / full (module attention) = {full / before['median']:.2f} wall, "
          f"{results['full']['cpu'] / before['cpu']:.2f} CPU time (the speed-up of amdcli/model/attention.py)")
    f = results["full"]
    step_time = f["step_s"]
    named = {k: v for k, v in f["shares"].items() if k != "clustering"}
    print("  share of the full model's step time (exclusive wall time, steps 2..):")
    for k in ("encoder", "decoder", "moco", "ta", "dcl", "backward+adamw"):
        print(f"    {k:16s} {100 * named.get(k, 0.0) / step_time:5.1f}%")
    print(f"    {'other':16s} {100 * (step_time - sum(named.values())) / step_time:5.1f}%")
    print(f"  k-means in this run (initial + end of epoch, {args.steps * 64} samples): {f['shares'].get('clustering', 0):.2f} s")

    # clustering share of a real epoch: the whole training part in the bank
    from amdcli.model.amd import AMDModel
    from amdcli.model.config import ModelConfig

    train = SampleSet.from_part(root / "eth" / "train")
    model = AMDModel(ModelConfig(), train.history_steps, train.future_steps)
    t0 = time.perf_counter()
    feats = encode_all(model, train, 1024)
    t_enc = time.perf_counter() - t0
    t0 = time.perf_counter()
    kmeans_labels(feats, 20, 0)
    t_km = time.perf_counter() - t0
    epoch_s = len(train) / full
    print(f"  full epoch of eth/train ({len(train)} samples) at {full:.0f} samples/s: {epoch_s:.1f} s; "
          f"k-means of its bank (k=20): {t_km:.2f} s = {100 * t_km / (epoch_s + t_km):.1f}% of the epoch "
          f"(encoding the bank separately, e.g. for amd cluster: {t_enc:.1f} s)")
    if args.ab:
        ab_speed(root, args.ab)
    if args.ddp:
        ddp_speed(root, tmp, args.steps)


def ab_speed(root: Path, n: int) -> None:
    """compute_losses + backward + AdamW of the full model, alternating new / module attention per step."""
    from amdcli.contrastive.moco_dt import MoCoDT
    from amdcli.data.samples import SampleSet
    from amdcli.model.amd import AMDModel
    from amdcli.model.config import ContrastiveConfig, LossConfig, ModelConfig
    from amdcli.train.ablations import ABLATIONS
    from amdcli.train.objective import compute_losses

    train = SampleSet.from_part(root / "eth" / "train")
    torch.manual_seed(0)
    model = AMDModel(ModelConfig(), train.history_steps, train.future_steps).train()
    contrast = ContrastiveConfig(queue_size=1024)
    moco = MoCoDT(model, contrast).train()
    optimizer = torch.optim.AdamW(model.parameters(), lr=1e-3)
    generator = torch.Generator().manual_seed(0)
    labels = torch.randint(0, 20, (len(train),), generator=generator)
    rng = np.random.default_rng(0)
    batches = [train.batch(rng.choice(len(train), 64, replace=False)) for _ in range(4)]

    def step(batch) -> float:
        c0 = time.process_time()
        terms = compute_losses(model, moco, batch, labels, ABLATIONS["full"], LossConfig(), contrast, 0.1, generator)
        optimizer.zero_grad(set_to_none=True)
        terms.total.backward()
        optimizer.step()
        return time.process_time() - c0

    cpu = {"new": [], "module": []}
    for i in range(n + 1):
        for name in cpu:
            batch = batches[i % len(batches)]
            if name == "module":
                with module_attention():
                    dt = step(batch)
            else:
                dt = step(batch)
            if i:                                        # the first round warms up
                cpu[name].append(dt)
    new, old = (64 / float(np.median(cpu[k])) for k in ("new", "module"))
    print(f"  A/B, full step, {n} alternating steps each, CPU time: {new:.1f} samples per CPU-second (new) vs "
          f"{old:.1f} (module attention) = {new / old:.2f}, {torch.get_num_threads()} threads")


def ddp_speed(root: Path, tmp: Path, steps: int) -> None:
    """The full model under `torchrun --nproc-per-node 2` (1 thread each): global samples/s of the epoch."""
    import socket
    import subprocess

    from amdcli.train.metrics_log import read_metrics

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    sets = ["threads=1", "batch_size=64", 'data.train_part="eth/train"', 'data.val_part="none"',
            f"data.limit_train={steps * 128}", "checkpoint_every=100000", "contrastive.queue_size=1024", "epochs=1"]
    cmd = [sys.executable, "-m", "torch.distributed.run", "--nproc-per-node", "2", "--master-addr", "127.0.0.1",
           "--master-port", str(port), "-m", "amdcli.cli", "train", str(root), "--out", str(tmp / "run-ddp"),
           "--quiet", *[a for kv in sets for a in ("--set", kv)]]
    subprocess.run(cmd, check=True, env={**os.environ, "OMP_NUM_THREADS": "1"})
    row = read_metrics(tmp / "run-ddp" / "metrics.csv")[-1]
    print(f"  full, torchrun 2 processes x 1 thread (gloo), {steps} steps of 2 x 64: "
          f"{row['samples_per_s']:.1f} samples/s over the epoch, load average {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    sys.exit(main())
