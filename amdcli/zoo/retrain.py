"""The `amd train` command that retrains a shipped model from scratch, from its recorded provenance."""

from __future__ import annotations

from amdcli.zoo.index import ZooModel


def retrain_command(model: ZooModel, data: str, out: str | None = None) -> str:
    """`amd train DATA --train-part .. --val-part .. --seed .. --epochs .. --set ..` (relative paths as given)."""
    p = model.provenance
    sets = " ".join(f"--set '{kv}'" for kv in p.get("config_overrides", []))
    parts = f"--train-part {p.get('train_part')} --val-part {p.get('val_part') or 'none'}"
    return (f"amd train {data} {parts} --ablation {p.get('ablation') or 'full'} --seed {p.get('seed')} "
            f"--epochs {p.get('schedule', {}).get('planned_epochs')} {sets} --out {out or 'runs/' + model.name}"
            ).replace("  ", " ")
