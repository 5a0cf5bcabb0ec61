"""`amd preprocess eth-ucy`: the Social-GAN leave-one-out folders of ETH/UCY into agents.parquet parts.

Input layout (Social-GAN `scripts/download_data.sh`, Social-STGCNN `datasets/`): RAW_DIR/<split>/<subset>/*.txt
with subset in train/val/test, or RAW_DIR itself one such split folder. Each file is one scene, windowed on
its own (eth_ucy_windows); a part "<split>/<subset>" holds the samples of all its files in name order.
The same file content appears in several leave-one-out splits, so each distinct content is parsed and
windowed once (keyed by its SHA-1), on `workers` processes.
"""

from __future__ import annotations

import hashlib
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from amdcli.config import to_dict
from amdcli.console import err_console
from amdcli.data.frames import heading_from_track
from amdcli.data.schema import AgentRows
from amdcli.errors import AmdInputError
from amdcli.outputs import check_output_dir
from amdcli.preprocess.eth_ucy_parse import read_raw_track
from amdcli.preprocess.eth_ucy_windows import FileWindows, social_gan_windows
from amdcli.preprocess.workers import map_tasks, transient_progress, worker_pool
from amdcli.preprocess.writer import Part, write_preprocessed

ETH_UCY_DT_S = 0.4                                   # 2.5 Hz annotations (frame step 10 at 25 fps)
KNOWN_SPLITS = ("eth", "hotel", "univ", "zara1", "zara2")
SUBSETS = ("train", "val", "test")
LAYOUT_HELP = "expected <split>/{train,val,test}/*.txt (Social-GAN leave-one-out) or one split folder"


@dataclass
class EthUcyConfig:
    """Parameters of the ETH/UCY protocol (defaults: Social-GAN, as in the paper's Table 5)."""

    history_steps: int = 8        # observed frames (3.2 s), the last is the current frame
    future_steps: int = 12        # predicted frames (4.8 s)
    min_ped: int = 1              # a window is kept when more than min_ped pedestrians span it
    max_neighbors: int = 16       # nearest neighbours kept per sample (at their last observed frame)
    workers: int = 2              # processes for parsing/windowing the distinct files

    def check(self) -> None:
        for f in fields(self):
            low = {"history_steps": 2, "future_steps": 1, "workers": 1}.get(f.name, 0)
            if getattr(self, f.name) < low:
                raise AmdInputError("config", f"{f.name} must be at least {low}, got {getattr(self, f.name)}")


def discover_parts(raw_dir: Path) -> tuple[str, dict[str, list[Path]]]:
    """The layout name and {"eth/train": [files...]} of RAW_DIR; refuses anything else."""
    raw_dir = Path(raw_dir)
    if not raw_dir.exists():
        raise AmdInputError(raw_dir, "no such folder")
    if not raw_dir.is_dir():
        raise AmdInputError(raw_dir, f"is a file, not a folder ({LAYOUT_HELP})")
    if any((raw_dir / s).is_dir() for s in SUBSETS):
        layout, splits = "social-gan-split", {raw_dir.resolve().name: raw_dir}
    else:
        layout, splits = "social-gan", {}
        for d in sorted(p for p in raw_dir.iterdir() if p.is_dir()):
            has = [s for s in SUBSETS if (d / s).is_dir()]
            if len(has) == len(SUBSETS) or (has and d.name in KNOWN_SPLITS):
                splits[d.name] = d
            elif has:  # e.g. Social-STGCNN's raw/ (all_data, train, val): the scenes once, not a split
                err_console.print(f"note: skipping {d} (not a split: it has no {'/, '.join(sorted(set(SUBSETS) - set(has)))}/)")
        if not splits:
            raise AmdInputError(raw_dir, f"unknown layout: no split folders found ({LAYOUT_HELP})")
    parts: dict[str, list[Path]] = {}
    for name, d in splits.items():
        for s in SUBSETS:
            if not (d / s).is_dir():
                raise AmdInputError(d, f"split '{name}' has no {s}/ folder (a split holds train/, val/ and test/)")
            entries = sorted((d / s).glob("*.txt"))
            odd = next((p for p in entries if not p.is_file()), None)
            if odd is not None:
                raise AmdInputError(odd, "is a dangling link" if odd.is_symlink() and not odd.exists()
                                    else "is not a regular file (a folder named *.txt?)")
            files = entries
            if not files:
                raise AmdInputError(d / s, "no *.txt files (expected `frame ped x y` rows)")
            parts[f"{name}/{s}"] = files
    return layout, parts


def _window_one(job: tuple[Path, bytes, EthUcyConfig]) -> FileWindows | tuple[str, str]:
    """Worker: parse and window one file; an input error comes back as (path, message), so that the first bad
    file in input order is the one reported."""
    path, data, cfg = job
    try:
        return social_gan_windows(read_raw_track(path, data), cfg.history_steps, cfg.future_steps,
                                  cfg.min_ped, cfg.max_neighbors, path)
    except AmdInputError as exc:
        return str(exc.path), exc.message


def window_files(paths: list[Path], cfg: EthUcyConfig, quiet: bool = False) -> dict[Path, FileWindows]:
    """Windows of every file, each distinct content computed once (largest first, on cfg.workers processes)."""
    data = {p: p.read_bytes() for p in paths}
    digest = {p: hashlib.sha1(b).hexdigest() for p, b in data.items()}
    first = {}
    for p in paths:
        first.setdefault(digest[p], p)
    jobs = sorted(first.values(), key=lambda p: -len(data[p]))
    with worker_pool(min(cfg.workers, len(jobs)) if len(jobs) > 1 else 1) as pool:
        results = map_tasks(_window_one, [(p, data[p], cfg) for p in jobs], pool, "windowing files", quiet=quiet)
    done = {digest[p]: r for p, r in zip(jobs, results)}
    for p in first.values():  # report the first bad file in input order
        if isinstance(done[digest[p]], tuple):
            raise AmdInputError(*done[digest[p]])
    return {p: done[digest[p]] for p in paths}  # type: ignore[misc]


def part_rows(files: list[tuple[str, str, FileWindows]], history_steps: int) -> AgentRows:
    """The rows of a part's samples, files one after the other: per sample the target, then its neighbours
    nearest first. `files` holds (sample_id prefix, scene id, windows); positions are gathered once."""
    seen_base = np.cumsum([0] + [len(fw.seen_ped) for _, _, fw in files])
    row_seen, row_sample, row_file, ids, current, origin, rotation = [], [], [], [], [], [], []
    n_samples = 0
    for i, (prefix, _, fw) in enumerate(files):
        s = len(fw.sample_seen)
        n_nbr = np.bincount(fw.nbr_sample, minlength=s)
        per = 1 + n_nbr                                                # [S_f] rows per sample
        offset = np.cumsum(per) - per
        seen = np.empty(int(per.sum()), np.int64)
        seen[offset] = fw.sample_seen
        nbr_rank = np.arange(len(fw.nbr_sample)) - (np.cumsum(n_nbr) - n_nbr)[fw.nbr_sample]
        seen[offset[fw.nbr_sample] + 1 + nbr_rank] = fw.nbr_seen
        row_seen.append(seen + seen_base[i])
        row_sample.append(np.repeat(np.arange(s), per) + n_samples)
        row_file.append(np.full(len(seen), i))
        frame = fw.frames[fw.sample_window + history_steps - 1]      # [S_f] frame id of the current step
        current.append(frame)
        ids.append(np.char.add(np.char.add(np.char.add(prefix, frame.astype(str)), "/"),
                               fw.peds[fw.sample_ped].astype(str)).astype(object))
        hist = fw.seen_xy[fw.sample_seen, :history_steps]            # [S_f, T_h, 2] the targets
        origin.append(hist[:, -1])                                     # current position
        rotation.append(heading_from_track(hist, fw.seen_mask[fw.sample_seen, :history_steps]))
        n_samples += s
    row_seen, row_sample, row_file = (np.concatenate(a) for a in (row_seen, row_sample, row_file))
    seen_xy = np.concatenate([fw.seen_xy for _, _, fw in files])      # [N, T_h+T_f, 2], small
    seen_mask = np.concatenate([fw.seen_mask for _, _, fw in files])
    seen_name = np.concatenate([fw.peds.astype(str).astype(object)[fw.seen_ped] for _, _, fw in files])
    xy, mask = seen_xy[row_seen], seen_mask[row_seen]                 # [R, T_h+T_f, 2], [R, T_h+T_f]
    is_target = np.r_[True, row_sample[1:] != row_sample[:-1]]
    return AgentRows(sample_id=np.concatenate(ids)[row_sample],
                     scene_id=np.array([scene for _, scene, _ in files], object)[row_file],
                     frame=np.concatenate(current)[row_sample], agent_id=seen_name[row_seen], is_target=is_target,
                     agent_type=np.full(len(row_seen), "pedestrian", object), hist_xy=xy[:, :history_steps],
                     hist_mask=mask[:, :history_steps], fut_xy=xy[:, history_steps:], fut_mask=mask[:, history_steps:],
                     origin=np.concatenate(origin)[row_sample], rotation=np.concatenate(rotation)[row_sample])


def preprocess_eth_ucy(raw_dir: Path, out: Path, cfg: EthUcyConfig | None = None, overwrite: bool = False,
                       quiet: bool = False) -> dict:
    """Read RAW_DIR, window every file, write OUT/<split>/<subset>/agents.parquet + manifest.json + config.toml."""
    cfg = cfg or EthUcyConfig()
    cfg.check()
    out = Path(out)
    check_output_dir(out, overwrite, "preprocess", [raw_dir])  # fail before the work, not after
    layout, parts = discover_parts(raw_dir)
    windows = window_files([p for files in parts.values() for p in files], cfg, quiet)

    def build(name: str) -> Part:
        files = [(f"{name}/{p.stem}/", p.stem, windows[p]) for p in parts[name] if len(windows[p].sample_seen)]
        if not files:
            raise AmdInputError(Path(raw_dir) / name, "no samples: no window has more than "
                                                      f"{cfg.min_ped} pedestrian(s) spanning all its frames")
        return Part(name, part_rows(files, cfg.history_steps))

    def generate():
        """Parts in order; with workers > 1 the next part is built on a thread while the writer writes."""
        names = list(parts)
        with transient_progress(quiet) as bar, ThreadPoolExecutor(1) as ahead:
            task = bar.add_task("writing parts", total=len(names), info="")
            pending = ahead.submit(build, names[0]) if cfg.workers > 1 else None
            for i, name in enumerate(names):
                bar.update(task, info=name)
                part = pending.result() if pending is not None else build(name)
                if pending is not None and i + 1 < len(names):
                    pending = ahead.submit(build, names[i + 1])
                yield part
                del part
                bar.update(task, advance=1)

    params = {**to_dict(cfg), "dt_s": ETH_UCY_DT_S, "window_frames": cfg.history_steps + cfg.future_steps,
              "stride_frames": 1, "protocol": "social-gan", "neighbours": "annotated in the window; the nearest "
              "max_neighbors at their last observed frame, future-only ones last", "files": len(windows),
              "distinct_files": len({id(w) for w in windows.values()})}
    counts = write_preprocessed(out, generate(), dataset="eth-ucy", source=Path(raw_dir), layout=layout,
                                params=params, dt_s=ETH_UCY_DT_S, config=cfg, overwrite=overwrite, quiet=quiet)
    return counts
