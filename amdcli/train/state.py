"""The mutable state of a run besides the networks and optimiser, and its round trip through a checkpoint."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import torch

from amdcli.contrastive.iterative_clustering import FeatureBank


@dataclass
class RunState:
    """Where a run stands; every field goes into last.pt so `--resume` continues exactly."""

    bank: FeatureBank                            # this epoch's features [S, D] (IC)
    epoch: int = 0                               # completed epochs
    step: int = 0                                # completed optimiser steps in all
    step_in_epoch: int = 0                       # completed steps of the epoch in progress
    label_epochs: list[int] = field(default_factory=list)
    label_history: list[torch.Tensor] = field(default_factory=list)   # each [S] int32
    metrics: list[dict] = field(default_factory=list)
    epoch_sums: dict[str, float] = field(default_factory=dict)        # loss sums of the epoch in progress
    epoch_steps: int = 0
    best_score: float = math.inf

    @property
    def pseudo_labels(self) -> torch.Tensor:
        """[S] long, the labels DCL uses now: the latest clustering (-1 everywhere before any)."""
        if not self.label_history:
            return torch.full((len(self.bank.filled),), -1, dtype=torch.long)
        return self.label_history[-1].long()

    def reset_epoch(self) -> None:
        self.bank.reset()
        self.epoch_sums, self.epoch_steps, self.step_in_epoch = {}, 0, 0

    def record_labels(self, epoch: int, labels: torch.Tensor) -> None:
        self.label_epochs.append(int(epoch))
        self.label_history.append(labels.to(torch.int32).clone())

    def label_matrix(self) -> np.ndarray:
        """[E, S] every clustering of the run so far."""
        if not self.label_history:
            return np.zeros((0, len(self.pseudo_labels)), np.int32)
        return torch.stack(self.label_history).numpy()

    def to_dict(self) -> dict:
        return {"epoch": self.epoch, "step": self.step, "step_in_epoch": self.step_in_epoch,
                "pseudo_labels": self.pseudo_labels.clone(),
                "label_history": {"epochs": list(self.label_epochs),
                                  "labels": torch.from_numpy(self.label_matrix())},
                "feature_bank": self.bank.state_dict(),
                "metrics": [dict(r) for r in self.metrics], "epoch_sums": dict(self.epoch_sums),
                "epoch_steps": self.epoch_steps, "best_score": float(self.best_score)}

    @classmethod
    def from_dict(cls, d: dict) -> "RunState":
        labels = d["label_history"]["labels"]
        bank = FeatureBank(*d["feature_bank"]["features"].shape)
        bank.load_state_dict(d["feature_bank"])
        return cls(bank=bank, epoch=int(d["epoch"]), step=int(d["step"]),
                   step_in_epoch=int(d["step_in_epoch"]), label_epochs=list(d["label_history"]["epochs"]),
                   label_history=[row for row in labels], metrics=list(d["metrics"]),
                   epoch_sums=dict(d["epoch_sums"]), epoch_steps=int(d["epoch_steps"]),
                   best_score=float(d["best_score"]))
