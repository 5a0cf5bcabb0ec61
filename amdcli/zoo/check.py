"""The slice check of a shipped model: its metrics on a few test samples, recorded when it is packed and
recomputed from the raw data by tests/test_zoo_shipped.py (preprocess those scenes again, predict, score).

The slice is the first CHECK_SAMPLES targets of the test part in file order; the scenes (files) holding
them are preprocessed again with the parameters the model's contract records, so the check covers the
weights, the preprocessing contract and the predictor together. Scores are the evaluation's minADE_k /
minFDE_k (amdcli.metrics) over the full horizon, modes ranked by probability.
"""

from __future__ import annotations

import shutil
from dataclasses import fields
from pathlib import Path

import numpy as np
import torch

from amdcli.data.samples import SampleSet
from amdcli.errors import AmdInputError
from amdcli.metrics import min_ade, min_fde

CHECK_SAMPLES = 64
CHECK_TOLERANCE_M = 1e-4


def slice_scores(predictor, samples: SampleSet) -> dict[str, dict[str, float]]:
    """{"minADE": {"1": .., "5": .., "K": ..}, "minFDE": {...}} of `predictor` on `samples` (metres), its
    modes ranked (and mirrored) as `amd predict` does by default."""
    from amdcli.predict.run import PredictConfig, forecast

    fc, _, _ = forecast(samples, PredictConfig(), predictor, show_progress=False)
    loc = torch.from_numpy(fc.loc)                                                # [S, K, T_f, 2] ranked
    gt = torch.from_numpy(samples.arrays["target_fut"].astype(np.float64))        # [S, T_f, 2]
    mask = torch.from_numpy(samples.arrays["target_fut_mask"])                    # [S, T_f]
    keep = mask.any(-1)
    k_all = loc.shape[1]
    out: dict[str, dict[str, float]] = {"minADE": {}, "minFDE": {}}
    for k in sorted({1, min(5, k_all), k_all}):
        out["minADE"][str(k)] = float(min_ade(loc[keep], gt[keep], mask[keep], k).mean())
        out["minFDE"][str(k)] = float(min_fde(loc[keep], gt[keep], mask[keep], k).mean())
    return out


def check_record(predictor, part_dir: Path, part: str, n: int = CHECK_SAMPLES) -> dict:
    """The check slice of a test part: its sample ids, their scenes and the predictor's scores on them."""
    ids = SampleSet.from_part(Path(part_dir), lanes=False).sample_id[:n]
    samples = _limited(predictor, Path(part_dir), ids)
    return {"part": part, "sample_ids": [str(i) for i in samples.sample_id],
            "scenes": sorted({str(s) for s in samples.scene_id}), "scores": slice_scores(predictor, samples),
            "tolerance_m": CHECK_TOLERANCE_M}


def _limited(predictor, part_dir: Path, ids) -> SampleSet:
    """The samples `ids` of a part, capped at the neighbours / lanes the model was trained with."""
    from amdcli.data.samples import sample_limits

    data = (predictor.meta.get("config") or {}).get("data", {})
    limits = sample_limits(int(data.get("max_neighbors", -1)), int(data.get("max_lanes", -1)))
    return SampleSet.from_part(part_dir, sample_ids=ids, **limits)


def rescore(predictor, part_dir: Path, check: dict) -> dict[str, dict[str, float]]:
    """The scores of the recorded check slice, recomputed on `part_dir` (every recorded sample must be there)."""
    samples = _limited(predictor, Path(part_dir), check["sample_ids"])
    missing = set(check["sample_ids"]) - {str(i) for i in samples.sample_id}
    if missing:
        raise AmdInputError(part_dir, f"lacks {len(missing)} of the check slice's samples "
                                      f"(e.g. {sorted(missing)[0]}): preprocessed differently")
    return slice_scores(predictor, samples)


def preprocess_slice(contract: dict, check: dict, raw_root: Path, work: Path) -> Path:
    """Preprocess only the check slice's scenes from the raw data set at `raw_root` into `work`, with the
    parameters the contract records; returns the part folder."""
    raw_root, work = Path(raw_root), Path(work)
    pre = contract["preprocess"]
    params, part = dict(pre["params"]), check["part"]
    if contract["dataset"] == "eth-ucy":
        from amdcli.preprocess.eth_ucy import EthUcyConfig, preprocess_eth_ucy

        split, subset = part.split("/")
        src = raw_root / split / subset
        if split == "all" and not src.is_dir():  # the all-scenes model (tools/train_zoo.sh): all/{train,val,test}
            src = raw_root / "raw" / ("train" if subset == "train" else "val")   # = the download's raw/{train,val,val}
        for sub in ("train", "val", "test"):                     # a split needs all three; the same files do
            (work / "raw" / split / sub).mkdir(parents=True, exist_ok=True)
            for scene in check["scenes"]:
                shutil.copy(src / f"{scene}.txt", work / "raw" / split / sub)
        cfg = EthUcyConfig(**{f.name: params[f.name] for f in fields(EthUcyConfig) if f.name in params})
        cfg.workers = 1
        preprocess_eth_ucy(work / "raw", work / "data", cfg, quiet=True)
        return work / "data" / split / subset
    if contract["dataset"] == "nuscenes" and pre.get("layout") == "agentformer":
        from amdcli.preprocess.nuscenes import NuScenesConfig, preprocess_nuscenes

        prefix, base = ("mini_", raw_root / "mini") if part.startswith("mini_") else ("", raw_root)
        subset = part[len(prefix):]
        top = work / "raw" / (prefix and "mini")
        for sub in ("train", "val"):                             # the layout needs both; the same scenes do
            (top / "label" / sub).mkdir(parents=True)
            for scene in check["scenes"]:
                shutil.copy(base / "label" / subset / f"{scene}.txt", top / "label" / sub)
        if (base / "map_0.1").is_dir():
            (top / "map_0.1").symlink_to((base / "map_0.1").resolve())
        cfg = NuScenesConfig(**{f.name: params[f.name] for f in fields(NuScenesConfig) if f.name in params})
        cfg.workers = 1
        preprocess_nuscenes(work / "raw", work / "data", cfg, quiet=True)
        return work / "data" / part
    raise AmdInputError(None, f"no slice check for dataset {contract['dataset']!r} "
                              f"(layout {pre.get('layout')!r})")


IGNORED_PARAMS = ("workers", "files", "distinct_files")       # how fast / how many files, not what a sample is


def preprocess_mismatch(contract: dict, data_root: Path) -> str | None:
    """How the preprocessed folder `data_root` differs from the model's recorded preprocessing (None: it fits)."""
    from amdcli.data.manifest import read_manifest

    manifest = read_manifest(Path(data_root))
    want, have = contract["preprocess"]["params"], manifest.get("params", {})
    diffs = [f"{k}: model {want.get(k)!r} vs data {have.get(k)!r}" for k in sorted(set(want) | set(have))
             if k not in IGNORED_PARAMS and want.get(k) != have.get(k)]
    if manifest.get("dataset") != contract["dataset"]:
        diffs.insert(0, f"dataset: model {contract['dataset']!r} vs data {manifest.get('dataset')!r}")
    return "; ".join(diffs) or None
