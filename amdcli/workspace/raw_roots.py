"""Where `amd preprocess` finds a raw data set when no path is typed: argument, environment, usual places."""

from __future__ import annotations

import os
from pathlib import Path

from amdcli.errors import AmdInputError

# dataset -> (environment variable, usual places in the order tried; `~` is the user's home)
RAW_ROOTS: dict[str, tuple[str, tuple[str, ...]]] = {
    "nuscenes": ("NUSCENES_DATAROOT", ("/data/sets/nuscenes", "~/data/sets/nuscenes", "~/nuscenes",
                                       "~/data/nuscenes", "datasets/nuscenes_pred", "nuscenes")),
    "eth-ucy": ("ETH_UCY_ROOT", ("datasets", "~/datasets/eth_ucy", "~/eth_ucy", "/data/sets/eth_ucy",
                                 "eth_ucy")),
}


def candidate_roots(dataset: str) -> list[Path]:
    """The places tried for `dataset`, in order: $ENV (when set), then the usual places."""
    env, usual = RAW_ROOTS[dataset]
    places = [os.environ[env]] if os.environ.get(env) else []
    return [Path(p).expanduser() for p in (*places, *usual)]


def find_raw_root(dataset: str, given: Path | None) -> Path:
    """`given` when typed; else the first existing candidate; else one error naming every place tried."""
    if given is not None:
        return Path(given)
    tried = candidate_roots(dataset)
    for place in tried:
        if place.is_dir():
            return place
    env = RAW_ROOTS[dataset][0]
    raise AmdInputError(None, f"no raw {dataset} data found: give its folder as an argument or set ${env} "
                              f"(tried {', '.join(str(p) for p in tried)})")
