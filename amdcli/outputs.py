"""Which folders a stage may replace: never one of its inputs (or a folder above one), and with --overwrite
only a folder that the same stage wrote before, recognised by the files that stage writes."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Callable, Iterable

from amdcli.errors import AmdInputError


def _names(out: Path) -> set[str]:
    return {p.name for p in out.iterdir()}


def _preprocess(out: Path) -> bool:
    try:
        return json.loads((out / "manifest.json").read_text()).get("stage") == "preprocess"
    except (OSError, ValueError, AttributeError):
        return False


def _evaluate(out: Path) -> bool:
    return (out / "report.json").is_file() and _names(out) <= {"report.md", "report.csv", "report.json",
                                                                "config.toml", "figures"}


def _cluster(out: Path) -> bool:
    return (out / "clusters.parquet").is_file() and _names(out) <= {
        "clusters.parquet", "cluster_report.md", "cluster_report.csv", "tag_spread.csv", "tsne.png", "cluster.toml"}


def _label_tail(out: Path) -> bool:
    files = [p for p in out.rglob("*") if not p.is_dir()]
    return any(p.name == "tails.parquet" for p in files) and all(
        p.name in ("tails.parquet", "tails.toml", "tails.png") for p in files)


def _demo(out: Path) -> bool:
    return (out / "data" / "manifest.json").is_file() and _preprocess(out / "data")


STAGE_OUTPUTS: dict[str, Callable[[Path], bool]] = {
    "preprocess": _preprocess, "evaluate": _evaluate, "cluster": _cluster, "label-tail": _label_tail,
    "demo": _demo}


def refuse_inputs(out: Path, inputs: Iterable[Path | str | None]) -> None:
    """Refuse an `out` that is one of `inputs` or a folder above one (writing there would replace it)."""
    target = Path(out).resolve()
    for inp in inputs:
        if inp is None:
            continue
        src = Path(inp).resolve()
        if src == target or target in src.parents:
            raise AmdInputError(out, f"is {'an input' if src == target else 'a folder above the input'} "
                                     f"{inp}; writing here would replace it, choose another --out")


def check_output_dir(out: Path, overwrite: bool, stage: str, inputs: Iterable[Path | str | None] = ()) -> None:
    """Refuse an output folder that is an input, an existing folder without --overwrite, or (with it)
    an existing folder that is not an earlier output of `stage`; an empty folder may always be used."""
    out = Path(out)
    refuse_inputs(out, inputs)
    if not out.exists() and not out.is_symlink():
        return
    if not out.is_dir():
        raise AmdInputError(out, "exists and is not a folder; choose another --out")
    if not any(out.iterdir()):
        return
    ours = STAGE_OUTPUTS[stage](out)
    if not ours:
        raise AmdInputError(out, f"output folder already exists and is not an `amd {stage}` output "
                                 "(--overwrite only replaces one); choose another --out")
    if not overwrite:
        raise AmdInputError(out, "output folder already exists; pass --overwrite to replace it")
