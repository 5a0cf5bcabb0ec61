"""The ablations of the paper's Table 6 as flags on the one training loop.

- ta: trajectory augmentation builds the key view; off = the key view is the raw history too.
- moco: the lambda1 L_moco term; off = no L_moco (the key encoder and queue stay, DCL needs them).
- ic: iterative clustering re-labels every `ic_interval` epochs; off = the labels of one static
  clustering, fixed for the whole run (the training loop provides them).
- dcl: the lambda2 L_dcl term.
"""

from __future__ import annotations

from dataclasses import dataclass

from amdcli.errors import AmdInputError


@dataclass(frozen=True)
class AblationFlags:
    ta: bool
    moco: bool
    ic: bool
    dcl: bool

    @property
    def contrastive(self) -> bool:
        """Whether a step needs the key view at all (MoCo or DCL on)."""
        return self.moco or self.dcl


ABLATIONS: dict[str, AblationFlags] = {
    "full": AblationFlags(ta=True, moco=True, ic=True, dcl=True),       # Table 6 model F
    "noTA": AblationFlags(ta=False, moco=True, ic=True, dcl=True),      # B
    "noMoCo": AblationFlags(ta=True, moco=False, ic=True, dcl=True),    # C
    "noIC": AblationFlags(ta=True, moco=True, ic=False, dcl=True),      # D
    "noDCL": AblationFlags(ta=True, moco=True, ic=True, dcl=False),     # E
    "base": AblationFlags(ta=False, moco=False, ic=False, dcl=False),   # A
}

TABLE6_MODEL = {"base": "A", "noTA": "B", "noMoCo": "C", "noIC": "D", "noDCL": "E", "full": "F"}


def ablation_flags(name: str) -> AblationFlags:
    """The flags of an ablation by name; an unknown name is an input error."""
    if name not in ABLATIONS:
        raise AmdInputError(None, f"unknown ablation {name!r} (known: {', '.join(ABLATIONS)})")
    return ABLATIONS[name]
