"""A torch device named on the command line, refused in one line where this machine lacks it."""

from __future__ import annotations

import torch

from amdcli.errors import AmdInputError


def auto_device(name: str) -> str:
    """"auto" -> "cuda" where a CUDA device is there, else "cpu"; any other name as it is."""
    if name == "auto":
        return "cuda" if torch.cuda.is_available() else "cpu"
    return name


def resolve_device(name: str) -> torch.device:
    name = auto_device(name)
    try:
        device = torch.device(name)
    except RuntimeError as exc:
        raise AmdInputError(None, f"--device {name!r} is not a torch device ({exc})") from None
    if device.type == "cuda" and not torch.cuda.is_available():
        raise AmdInputError(None, f"--device {name!r}: CUDA is not available on this machine")
    if device.type == "cuda" and device.index is not None and device.index >= torch.cuda.device_count():
        raise AmdInputError(None, f"--device {name!r}: this machine has {torch.cuda.device_count()} CUDA device(s)")
    if device.type == "mps" and not torch.backends.mps.is_available():
        raise AmdInputError(None, f"--device {name!r}: MPS is not available on this machine")
    return device
