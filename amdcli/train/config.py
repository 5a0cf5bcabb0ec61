"""TrainConfig: everything `amd train` reads, as one TOML-loadable dataclass tree.

It composes the model components' configs (ModelConfig, LossConfig, ContrastiveConfig) with what the
training loop owns: data parts, optimiser, schedule, seed, batch size, epochs, the iterative-clustering
interval and the checkpoint interval. The resolved config is saved as `config.toml` in the run folder and
stored in every checkpoint; `--resume` starts from that file, so a resumed run trains what it started.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from amdcli.config import load_config
from amdcli.contrastive.motion_labels import LABEL_SOURCES
from amdcli.errors import AmdInputError
from amdcli.model.config import ContrastiveConfig, LossConfig, ModelConfig
from amdcli.ablations import ABLATIONS


@dataclass
class DataConfig:
    """Which parts to read (see amdcli/train/parts.py for the defaults) and how much of them."""

    train_part: str = ""        # "" = the part DATA_DIR is, else "train", else the one "<split>/train"
    val_part: str = ""          # "" = the train part's "val" sibling where it exists; "none" = no validation
    max_neighbors: int = -1     # -1 = as many as the data has
    max_lanes: int = -1         # -1 = as many as the data has
    limit_train: int = 0        # 0 = every training sample; else an evenly spaced subset of this size
    limit_val: int = 0          # 0 = every validation sample


@dataclass
class OptimConfig:
    """AdamW with linear warm-up then cosine decay to `min_lr_ratio` of the peak, per optimiser step."""

    lr: float = 1e-3
    weight_decay: float = 1e-4
    warmup_steps: int = 100
    min_lr_ratio: float = 0.01
    grad_clip: float = 5.0      # max global gradient norm; 0 = no clipping


@dataclass
class TrainConfig:
    ablation: str = "full"      # one of ABLATIONS: full, noTA, noMoCo, noIC, noDCL, base (paper Table 6)
    seed: int = 0
    epochs: int = 30
    batch_size: int = 64        # per process; the global batch under torchrun is batch_size x world size
    max_steps: int = 0          # 0 = epochs x steps per epoch; else stop after this many steps in all
    ic_interval: int = 1        # iterative clustering: k-means on the feature bank every this many epochs
    checkpoint_every: int = 200  # also write last.pt every this many steps (plus after every epoch)
    val_every: int = 1          # validate every this many epochs (and after the last)
    val_batch_size: int = 256
    threads: int = 0            # torch intra-op threads; 0 = leave torch's default (1 per worker process)
    processes: int = 0          # training processes on this machine (train/launch.py); 0 = one per core
    data: DataConfig = field(default_factory=DataConfig)
    optim: OptimConfig = field(default_factory=OptimConfig)
    model: ModelConfig = field(default_factory=ModelConfig)
    loss: LossConfig = field(default_factory=LossConfig)
    contrastive: ContrastiveConfig = field(default_factory=ContrastiveConfig)


# The Table 8 hyper-parameters as direct `amd train` options -> the config keys they set.
TABLE8_OPTIONS = {
    "lambda1": "loss.lambda1",
    "lambda2": "loss.lambda2",
    "m_early": "contrastive.m_early",
    "m_mid": "contrastive.m_mid",
    "m_late": "contrastive.m_late",
}


def check_train_config(cfg: TrainConfig, source: Path | str | None = None) -> TrainConfig:
    """Refuse values no run could use, naming the key."""
    if cfg.ablation not in ABLATIONS:
        raise AmdInputError(source, f"config key 'ablation' must be one of {', '.join(ABLATIONS)}, "
                                    f"got {cfg.ablation!r}")
    positive = {"epochs": cfg.epochs, "batch_size": cfg.batch_size, "ic_interval": cfg.ic_interval,
                "checkpoint_every": cfg.checkpoint_every, "val_every": cfg.val_every,
                "val_batch_size": cfg.val_batch_size}
    for key, value in positive.items():
        if value < 1:
            raise AmdInputError(source, f"config key '{key}' must be >= 1, got {value}")
    if cfg.max_steps < 0 or cfg.optim.lr <= 0 or cfg.optim.warmup_steps < 0:
        raise AmdInputError(source, "config keys 'max_steps' and 'optim.warmup_steps' must be >= 0 "
                                    "and 'optim.lr' > 0")
    aug = cfg.contrastive.augment
    if aug.random_scale and not 0 < aug.scale_min <= aug.scale_max:
        raise AmdInputError(source, "config keys 'contrastive.augment.scale_min' and 'scale_max' must satisfy "
                                    f"0 < scale_min <= scale_max, got {aug.scale_min} and {aug.scale_max}")
    if cfg.contrastive.label_source not in LABEL_SOURCES:
        raise AmdInputError(source, f"config key 'contrastive.label_source' must be one of "
                                    f"{', '.join(LABEL_SOURCES)}, got {cfg.contrastive.label_source!r}")
    if not 0.0 <= aug.query_p <= 1.0 or cfg.contrastive.motion_stride < 1 or cfg.contrastive.diag_every < 0:
        raise AmdInputError(source, "config keys 'contrastive.augment.query_p' must be in [0, 1], "
                                    "'contrastive.motion_stride' >= 1 and 'contrastive.diag_every' >= 0")
    return cfg


def resolve_train_config(config_path: Path | None = None, overrides: list[str] | None = None,
                         base: dict | None = None) -> TrainConfig:
    """Defaults, then `base` (a saved run's config on --resume), then the TOML file, then overrides."""
    cfg = load_config(TrainConfig, config_path, overrides, base=base)
    return check_train_config(cfg, config_path if config_path is not None else "override")
