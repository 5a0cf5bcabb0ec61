"""Configuration: nested dataclasses filled from a TOML file, then `key.sub=value` overrides.

Unknown keys are errors (a typo must not silently fall back to a default). The resolved config is
written as TOML next to every output, and can be fed back with `--config`.
"""

from __future__ import annotations

import dataclasses
import json
import sys
from pathlib import Path
from typing import Any, TypeVar, get_type_hints

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from amdcli.errors import AmdInputError

T = TypeVar("T")


def _is_dataclass_type(tp: Any) -> bool:
    return isinstance(tp, type) and dataclasses.is_dataclass(tp)


def _coerce(value: Any, tp: Any, key: str, source: Path | str | None) -> Any:
    """Check a TOML value against a field's annotated type (int -> float allowed)."""
    origin = getattr(tp, "__origin__", None)
    if tp is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if tp in (int, float, str, bool):
        if not isinstance(value, tp) or (tp is int and isinstance(value, bool)):
            raise AmdInputError(source, f"config key '{key}' must be {tp.__name__}, got {value!r}")
        return value
    if origin in (list, tuple):
        if not isinstance(value, (list, tuple)):
            raise AmdInputError(source, f"config key '{key}' must be a list, got {value!r}")
        (inner, *_) = getattr(tp, "__args__", (Any,))
        items = [_coerce(v, inner, key, source) if inner is not Any else v for v in value]
        return tuple(items) if origin is tuple else items
    return value  # Optional / unions / Any: accepted as given


def _fill(cls: type[T], data: dict[str, Any], prefix: str, source: Path | str | None) -> T:
    hints = get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    kwargs: dict[str, Any] = {}
    for key, value in data.items():
        full = f"{prefix}{key}"
        if key not in names:
            raise AmdInputError(source, f"unknown config key '{full}' (known: {', '.join(sorted(names))})")
        tp = hints[key]
        if _is_dataclass_type(tp):
            if not isinstance(value, dict):
                raise AmdInputError(source, f"config key '{full}' must be a table")
            kwargs[key] = _fill(tp, value, f"{full}.", source)
        else:
            kwargs[key] = _coerce(value, tp, full, source)
    for f in dataclasses.fields(cls):  # nested tables given partially keep their defaults
        if f.name not in kwargs and _is_dataclass_type(hints[f.name]):
            kwargs[f.name] = hints[f.name]()
    return cls(**kwargs)


def parse_override(text: str) -> tuple[list[str], Any]:
    """`a.b=3` -> (['a', 'b'], 3); the value is parsed as TOML, else taken as a string."""
    if "=" not in text:
        raise AmdInputError(None, f"override '{text}' must look like key=value")
    key, raw = text.split("=", 1)
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw
    return key.strip().split("."), value


def load_config(cls: type[T], path: Path | None = None, overrides: list[str] | None = None,
                base: dict[str, Any] | None = None) -> T:
    """Defaults of `cls`, then `base`, then the TOML file at `path`, then each override in order."""
    data: dict[str, Any] = json.loads(json.dumps(base or {}))
    if path is not None:
        path = Path(path)
        if not path.is_file():
            raise AmdInputError(path, "config file not found")
        try:
            _merge(data, tomllib.loads(path.read_text()))
        except tomllib.TOMLDecodeError as exc:
            raise AmdInputError(path, f"not valid TOML ({exc})") from None
    for text in overrides or []:
        keys, value = parse_override(text)
        node = data
        for k in keys[:-1]:
            node = node.setdefault(k, {})
        node[keys[-1]] = value
    return _fill(cls, data, "", path if path is not None else "override")


def _merge(dst: dict[str, Any], src: dict[str, Any]) -> None:
    for k, v in src.items():
        if isinstance(v, dict) and isinstance(dst.get(k), dict):
            _merge(dst[k], v)
        else:
            dst[k] = v


def to_dict(cfg: Any) -> dict[str, Any]:
    return dataclasses.asdict(cfg)


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if v is None:
        raise ValueError("TOML has no null; use a sentinel value in the config dataclass")
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def to_toml(cfg: Any) -> str:
    """Write a (nested) config dataclass as TOML that `load_config` reads back unchanged."""
    def emit(d: dict[str, Any], prefix: str) -> list[str]:
        lines = [f"{k} = {_toml_value(v)}" for k, v in d.items() if not isinstance(v, dict)]
        for k, v in d.items():
            if isinstance(v, dict):
                name = f"{prefix}{k}"
                lines += ["", f"[{name}]"] + emit(v, f"{name}.")
        return lines
    return "\n".join(emit(to_dict(cfg), "")).lstrip("\n") + "\n"


def save_config(cfg: Any, path: Path) -> None:
    from amdcli.atomic import write_text

    write_text(to_toml(cfg), Path(path))
