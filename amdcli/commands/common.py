"""What every command shares: the one-line error report (amdcli/error_report.py) and TOML quoting of option
values."""

from __future__ import annotations

import json

from amdcli.error_report import exits_on_input_error, os_error_message  # noqa: F401 (what every command uses)


def toml_string(value: str) -> str:
    """`value` as a TOML basic string (JSON's escapes are TOML's), so an option's text reaches the config as typed."""
    return json.dumps(str(value), ensure_ascii=False)
