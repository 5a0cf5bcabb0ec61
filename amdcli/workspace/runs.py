"""Run folders of the working folder: runs/<dataset>[-<split>]-<ablation>[-N], and run.json, the finished marker.

`amd train` with no --out starts runs/<base> (or the first free runs/<base>-N where that holds a run) and,
with --resume, continues the newest runs/<base>[-N] holding last.pt. A finished run carries run.json (its
data set, parts, window and time step), which `amd predict`, `amd cluster` and `amd evaluate` use to pick
the newest run that fits their input.
"""

from __future__ import annotations

import json
import re
import time
from dataclasses import dataclass
from pathlib import Path

from amdcli.atomic import write_json
from amdcli.errors import AmdInputError
from amdcli.artifact.checkpoint import BEST, LAST

RUNS_DIR = Path("runs")
RUN_MARKER = "run.json"


def run_base(dataset: str, train_part: str, ablation: str) -> str:
    """runs/ folder name of a run: "nuscenes-full"; ETH/UCY names its leave-one-out split, "eth-ucy-zara1-full"."""
    split = train_part.rpartition("/")[0]
    name = "-".join(p for p in (dataset or "data", split.replace("/", "-"), ablation) if p)
    return re.sub(r"[^A-Za-z0-9._-]+", "-", name)


def _numbered(base: str, runs: Path) -> list[Path]:
    pattern = re.compile(rf"{re.escape(base)}(-\d+)?")
    return [p for p in sorted(Path(runs).glob(f"{base}*")) if p.is_dir() and pattern.fullmatch(p.name)]


def new_run_dir(base: str, runs: Path = RUNS_DIR) -> Path:
    """runs/<base> when it is free (absent or empty), else the first free runs/<base>-N (N = 2, 3, ...)."""
    for n in range(1, 10_000):
        path = Path(runs) / (base if n == 1 else f"{base}-{n}")
        if not path.exists() or not any(path.iterdir()):
            return path
    raise AmdInputError(runs, f"no free run folder name for {base!r}; give --out")


def resume_run_dir(base: str, runs: Path = RUNS_DIR) -> Path:
    """The newest runs/<base>[-N] holding last.pt (the run --resume continues)."""
    found = [p for p in _numbered(base, runs) if (p / LAST).is_file()]
    if not found:
        raise AmdInputError(None, f"nothing to resume: no {Path(runs) / base}[-N]/{LAST} (start the run "
                                  "without --resume, or give --out)")
    return max(found, key=lambda p: (p / LAST).stat().st_mtime)


def read_run_marker(run_dir: Path) -> dict | None:
    """run.json as a dict; None where it is missing, unreadable or not a JSON object (the run is not finished)."""
    try:
        meta = json.loads((Path(run_dir) / RUN_MARKER).read_text())
    except (OSError, ValueError):
        return None
    return meta if isinstance(meta, dict) else None


def write_run_marker(run_dir: Path, **info) -> None:
    """run.json: the finished marker, with what later stages match a run on (data set, parts, window)."""
    write_json({**info, "finished": time.strftime("%Y-%m-%dT%H:%M:%S")}, Path(run_dir) / RUN_MARKER)


@dataclass
class RunInfo:
    path: Path
    checkpoint: Path         # best.pt where present, else last.pt
    dataset: str             # "" where the run does not say
    data: str                # the preprocessed root it trained on ("" where unknown)
    train_part: str
    history_steps: int | None
    future_steps: int | None
    dt_s: float | None

    @property
    def split(self) -> str:
        return self.train_part.rpartition("/")[0]


def _run_info(path: Path) -> RunInfo | None:
    """A finished run (run.json, an object, beside best.pt or last.pt); None for anything else, an unfinished
    run included: its data set is unknown, and it may be mid-write."""
    ckpt = path / BEST if (path / BEST).is_file() else path / LAST
    meta = read_run_marker(path)
    if not ckpt.is_file() or meta is None:
        return None
    return RunInfo(path, ckpt, str(meta.get("dataset", "")), str(meta.get("data", "")),
                   str(meta.get("train_part") or ""), meta.get("history_steps"), meta.get("future_steps"),
                   meta.get("dt_s"))


def finished_runs(runs: Path = RUNS_DIR) -> list[RunInfo]:
    """Every finished run under runs/ (best.pt or last.pt, plus run.json), newest first."""
    if not Path(runs).is_dir():
        return []
    infos = [i for i in (_run_info(p) for p in Path(runs).iterdir() if p.is_dir()) if i is not None]
    return sorted(infos, key=lambda i: i.checkpoint.stat().st_mtime, reverse=True)


def fits(info: RunInfo, dataset: str | None, scene: str | None = None,
         window: tuple[int, int, float] | None = None) -> bool:
    """Whether a run suits an input of `dataset` (its ETH/UCY split `scene`, its (T_h, T_f, dt_s) `window`)."""
    if dataset and info.dataset != dataset:
        return False          # a run that does not name its data set is never used for one
    if scene and info.split and info.split != scene:
        return False          # leave-one-out: a split's model is for that split's test scenes only
    if window is not None and None not in (info.history_steps, info.future_steps, info.dt_s):
        have = (int(info.history_steps), int(info.future_steps), float(info.dt_s))
        return have[:2] == window[:2] and abs(have[2] - window[2]) < 1e-9
    return True


def newest_run(dataset: str | None = None, scene: str | None = None, window: tuple[int, int, float] | None = None,
               runs: Path = RUNS_DIR) -> RunInfo | None:
    """The newest finished run that fits (see `fits`), or None."""
    return next((i for i in finished_runs(runs) if fits(i, dataset, scene, window)), None)


def default_run(runs: Path = RUNS_DIR) -> RunInfo:
    """The newest finished run (what `amd cluster` uses with no RUN_DIR); refuses when there is none."""
    found = finished_runs(runs)
    if not found:
        raise AmdInputError(None, f"no finished run in {runs}/: train one with `amd train`, or give RUN_DIR")
    return found[0]



def run_data(run_dir: Path) -> Path:
    """The preprocessed data a run trained on: the root its run.json names where it still exists, else the
    one data set of its kind (else of any kind) in data/."""
    from amdcli.workspace.data_sets import default_data

    meta = read_run_marker(run_dir) or {}
    if meta.get("data") and Path(meta["data"]).is_dir():
        return Path(meta["data"])
    return default_data(meta.get("dataset") or None)
