"""Shared data for the training and clustering tests: a small real ETH/UCY slice, preprocessed with
`amd preprocess eth-ucy`'s library call into a temporary folder, and a tiny model config; plus checks
that the slice is what the other tests assume."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from amdcli.data.samples import SampleSet
from conftest import real_data

# Lines of each raw file kept: enough for a few hundred real windows, quick to preprocess.
SLICE_LINES = {"train": ("biwi_hotel_train.txt", 3000), "val": ("biwi_hotel_val.txt", 1500),
               "test": ("biwi_hotel_val.txt", 400)}

# A tiny model and short schedule: seconds per run on one core.
TINY = ["model.hidden_dim=16", "model.embedding_dim=8", "model.num_modes=3", "model.num_heads=2",
        "model.dropout=0.0", "contrastive.queue_size=64", "contrastive.top_k=16", "contrastive.n_clusters=4",
        "batch_size=32", "optim.warmup_steps=2", "optim.lr=0.003", "val_batch_size=128",
        "data.limit_train=160", "data.limit_val=64"]


def make_eth_slice(tmp: Path) -> Path:
    """Preprocess a slice of the real ETH/UCY 'eth' split (hotel files) into tmp/data; returns the root."""
    from amdcli.preprocess.eth_ucy import EthUcyConfig, preprocess_eth_ucy

    src = real_data("eth_ucy", "eth")
    raw = tmp / "raw" / "eth"
    for subset, (name, lines) in SLICE_LINES.items():
        (raw / subset).mkdir(parents=True, exist_ok=True)
        text = (src / ("val" if subset == "test" else subset) / name).read_text().splitlines()[:lines]
        (raw / subset / name).write_text("\n".join(text) + "\n")
    out = tmp / "data"
    preprocess_eth_ucy(tmp / "raw", out, EthUcyConfig(workers=1), quiet=True)
    return out


def test_slice_has_real_train_and_val_windows(tmp_path):
    root = make_eth_slice(tmp_path)
    train = SampleSet.from_part(root / "eth" / "train")
    val = SampleSet.from_part(root / "eth" / "val")
    assert len(train) >= 200 and len(val) >= 64
    assert (train.history_steps, train.future_steps) == (8, 12) and train.dt_s == 0.4
    # real pedestrians move: the mean observed speed is a walking pace, not zero and not synthetic noise
    step = np.linalg.norm(np.diff(train.arrays["target_hist"], axis=1), axis=-1).mean() / train.dt_s
    assert 0.2 < step < 2.5


def deaf_to_ctrl_c(seconds: float = 120.0) -> None:
    """A stand-in worker that ignores SIGINT and keeps going, as one waiting in a collective does."""
    import signal
    import time

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    time.sleep(seconds)
