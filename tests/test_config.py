"""TOML config with overrides: unknown keys refused, types checked, the written TOML reads back."""

from __future__ import annotations

from dataclasses import dataclass, field

import pytest

from amdcli.config import load_config, to_toml
from amdcli.errors import AmdInputError


@dataclass
class Inner:
    lr: float = 1e-3
    steps: list[int] = field(default_factory=lambda: [1, 2])


@dataclass
class Outer:
    name: str = "x"
    epochs: int = 3
    flag: bool = False
    inner: Inner = field(default_factory=Inner)


def test_file_then_overrides(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text('epochs = 5\n[inner]\nlr = 1\n')
    cfg = load_config(Outer, path, ["inner.steps=[4, 5]", "name=hello", "flag=true"])
    assert cfg.epochs == 5 and cfg.inner.lr == 1.0 and cfg.inner.steps == [4, 5] and cfg.name == "hello" and cfg.flag
    again = tmp_path / "again.toml"
    again.write_text(to_toml(cfg))
    assert load_config(Outer, again) == cfg


def test_unknown_key_and_bad_type(tmp_path):
    with pytest.raises(AmdInputError, match="unknown config key 'inner.lrr'"):
        load_config(Outer, None, ["inner.lrr=1"])
    with pytest.raises(AmdInputError, match="must be int"):
        load_config(Outer, None, ["epochs=1.5"])
    bad = tmp_path / "bad.toml"
    bad.write_text("epochs = = 3")
    with pytest.raises(AmdInputError, match="not valid TOML"):
        load_config(Outer, bad)
