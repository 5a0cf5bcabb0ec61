"""The `amd train` commands that retrain a shipped model from scratch, from its recorded provenance."""

from __future__ import annotations

from amdcli.artifact.index import ZooModel


def _command(p: dict, data: str, out: str) -> str:
    sets = " ".join(f"--set '{kv}'" for kv in p.get("config_overrides", []))
    parts = f"--train-part {p.get('train_part')} --val-part {p.get('val_part') or 'none'}"
    return (f"amd train {data} {parts} --ablation {p.get('ablation') or 'full'} --seed {p.get('seed')} "
            f"--epochs {p.get('schedule', {}).get('planned_epochs')} {sets} --out {out}").replace("  ", " ")


def retrain_command(model: ZooModel, data: str, out: str | None = None) -> str:
    """`amd train DATA --train-part .. --val-part .. --seed .. --epochs .. --set ..` (relative paths as given);
    an ensemble's first run."""
    return _command(model.provenance, data, out or f"runs/{model.name}")


def retrain_commands(model: ZooModel, data: str, out: str | None = None) -> list[str]:
    """One `amd train` command per run of the model: its own, then an ensemble's other runs into OUT-RUN
    (tools/train_zoo.sh's runs/NAME-TAG)."""
    out = out or f"runs/{model.name}"
    members = model.provenance.get("members") or []
    return [retrain_command(model, data, out)] + [_command(m, data, f"{out}-{m.get('run')}") for m in members]
