"""`amd demo`: every stage in order, through the stages' own library functions, in one fresh folder.

preprocess -> label-tail -> train (short schedule) -> cluster -> predict (AMD, CV, Kalman) -> evaluate, on
the built-in synthetic ETH/UCY-style example (amdcli.preprocess.example) or, with `--data`, on real
ETH/UCY (Social-GAN layout) or nuScenes raw data. The folder is refused if it exists and is not empty; a
failure removes the folder the demo created, so no half-finished demo is left behind.
"""

from __future__ import annotations

import shutil
import time
from dataclasses import dataclass
from pathlib import Path

from amdcli.console import console, print_summary
from amdcli.errors import AmdInputError
from amdcli.outputs import STAGE_OUTPUTS, refuse_inputs


@dataclass
class DemoConfig:
    """The short schedule of the demo (TOML / --set keys); real data trains on a subset of limit_train."""

    seed: int = 0
    epochs: int = 4
    batch_size: int = 32
    hidden_dim: int = 32
    limit_train: int = 2000          # real data: evenly spaced training samples (0 = all); validation half that
    figures: bool = True


@dataclass
class Stage:
    name: str
    output: Path
    seconds: float


def detect_dataset(raw: Path) -> str:
    """"eth-ucy" or "nuscenes" for a raw folder, or a one-line error saying what was expected."""
    from amdcli.preprocess.eth_ucy import discover_parts
    from amdcli.preprocess.nuscenes import detect_layout

    try:
        discover_parts(raw)
        return "eth-ucy"
    except AmdInputError:
        pass
    try:
        detect_layout(raw)
        return "nuscenes"
    except AmdInputError:
        raise AmdInputError(raw, "neither ETH/UCY (<split>/{train,val,test}/*.txt) nor nuScenes raw data") from None


def _parts(data: Path, dataset: str) -> tuple[str, str]:
    """(train part, test part): nuScenes train/val; ETH/UCY the first split's train/test."""
    from amdcli.data.manifest import read_manifest

    names = list(read_manifest(data)["parts"])
    if dataset == "nuscenes":
        return "train", "val" if "val" in names else names[-1]
    split = sorted(n.split("/")[0] for n in names if n.endswith("/train"))[0]
    return f"{split}/train", f"{split}/test"


def _train_overrides(cfg: DemoConfig, n_train: int, dataset: str) -> list[str]:
    queue = max(cfg.batch_size, min(4096, n_train // 2))
    return [f"epochs={cfg.epochs}", f"batch_size={cfg.batch_size}", f"seed={cfg.seed}",
            f"model.hidden_dim={cfg.hidden_dim}", f"model.embedding_dim={cfg.hidden_dim}",
            f"model.num_modes={10 if dataset == 'nuscenes' else 20}", f"contrastive.queue_size={queue}",
            f"contrastive.top_k={min(256, queue // 2)}", f"contrastive.n_clusters={min(20, max(2, n_train // 20))}",
            f"optim.warmup_steps={max(1, n_train // cfg.batch_size)}", f"data.limit_train={cfg.limit_train}",
            f"data.limit_val={cfg.limit_train // 2}",
            "val_every=1"]


def run_demo(out: Path, cfg: DemoConfig, data: Path | None = None, overwrite: bool = False) -> list[Stage]:
    """Run every stage into `out`; returns each stage's output and time, and prints where everything is."""
    out = Path(out)
    refuse_inputs(out, [data])
    if out.exists() and any(out.iterdir()) and not overwrite:
        raise AmdInputError(out, "already exists and is not empty; choose a new --out (or pass --overwrite)")
    if out.exists() and any(out.iterdir()) and not STAGE_OUTPUTS["demo"](out):
        raise AmdInputError(out, "is not empty and not an `amd demo` output (--overwrite only replaces one); "
                                 "choose a new --out")
    dataset = detect_dataset(Path(data)) if data is not None else "eth-ucy"
    if out.exists():
        shutil.rmtree(out)
    out.mkdir(parents=True)
    try:
        stages = _run(out, cfg, data, dataset)
    except BaseException:
        shutil.rmtree(out, ignore_errors=True)
        raise
    rows = [(s.name, f"{s.seconds:.1f}", str(s.output.relative_to(out)) if s.output.is_relative_to(out)
             else str(s.output)) for s in stages]
    print_summary(f"amd demo -> {out} ({sum(s.seconds for s in stages):.0f} s)", ["stage", "seconds", "output"], rows)
    return stages


def _timed(stages: list[Stage], name: str, output: Path, fn) -> None:
    console.rule(f"[bold]{name}")
    t0 = time.perf_counter()
    fn()
    stages.append(Stage(name, output, time.perf_counter() - t0))


def _run(out: Path, cfg: DemoConfig, data: Path | None, dataset: str) -> list[Stage]:
    from amdcli.cluster.config import ClusterConfig
    from amdcli.cluster.run import cluster_run
    from amdcli.data.manifest import read_manifest
    from amdcli.evaluate.run import EvaluateConfig, run_evaluate
    from amdcli.predict.run import PredictConfig, run_predict
    from amdcli.preprocess.eth_ucy import EthUcyConfig, preprocess_eth_ucy
    from amdcli.preprocess.example import write_example
    from amdcli.preprocess.nuscenes import NuScenesConfig, preprocess_nuscenes
    from amdcli.tails.config import TailConfig
    from amdcli.tails.label import label_tail
    from amdcli.train.run import run_training

    stages: list[Stage] = []
    raw = Path(data) if data is not None else out / "raw"
    if data is None:
        _timed(stages, "example raw data", raw, lambda: write_example(raw, cfg.seed))
    prep = out / "data"
    if dataset == "nuscenes":
        _timed(stages, "preprocess nuscenes", prep, lambda: preprocess_nuscenes(raw, prep, NuScenesConfig()))
    else:
        _timed(stages, "preprocess eth-ucy", prep, lambda: preprocess_eth_ucy(raw, prep, EthUcyConfig()))
    _timed(stages, "label-tail", prep, lambda: label_tail(prep, TailConfig(figures=cfg.figures)))
    train_part, test_part = _parts(prep, dataset)
    n_train = int(read_manifest(prep)["parts"][train_part]["samples"])
    if cfg.limit_train:
        n_train = min(n_train, cfg.limit_train)
    run = out / "run"
    overrides = _train_overrides(cfg, n_train, dataset) + [f'data.train_part="{train_part}"']
    _timed(stages, f"train on {train_part}", run, lambda: run_training(prep, run, overrides=overrides))
    clusters = out / "clusters"
    _timed(stages, "cluster", clusters, lambda: cluster_run(run, prep, clusters,
                                                            ClusterConfig(tsne_samples=600)))
    preds = out / "predictions"
    paths = []
    for model in ("amd", "cv", "kalman"):
        path = preds / f"{model}.parquet"
        paths.append(path)
        ckpt = run / "best.pt" if model == "amd" else None
        _timed(stages, f"predict {model} on {test_part}", path,
               lambda m=model, p=path, c=ckpt: run_predict(prep / test_part, p, PredictConfig(model=m), c))
    report = out / "report"
    _timed(stages, "evaluate", report / "report.md",
           lambda: run_evaluate(paths, prep / test_part, report, EvaluateConfig(figures=cfg.figures)))
    return stages
