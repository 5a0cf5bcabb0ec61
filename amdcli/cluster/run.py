"""`amd cluster` as one call: encode a part with a run's encoder, k-means (the same code as IC), write
clusters.parquet, the tail-tag report and the t-SNE figure into one output folder (atomically).

Output folder (default RUN_DIR/clusters): clusters.parquet (sample_id, part, cluster, distance; kind
"clusters"), cluster_report.md / .csv, tag_spread.csv (with tails), tsne.png, cluster.toml.
clusters.parquet seeds `amd train --init-labels` (the noIC ablation's static clustering).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
import torch

from amdcli.atomic import atomic_output_dir, write_parquet
from amdcli.cluster.config import ClusterConfig
from amdcli.contrastive.encode import encode_all
from amdcli.cluster.report import SHOWN_TAGS, cluster_rows, tag_matrix, tag_spread, write_report
from amdcli.cluster.tsne import embed_2d, subsample, tsne_figure
from amdcli.config import save_config
from amdcli.console import console, phase, print_summary, progress
from amdcli.contrastive.diagnostics import label_diagnostics, tags_for_diagnostics, tail_silhouette
from amdcli.contrastive.iterative_clustering import kmeans_labels
from amdcli.data.manifest import AGENTS, TAILS, find_root, part_dirs
from amdcli.data.samples import SampleSet
from amdcli.data.schema import read_checked, string_column, with_metadata
from amdcli.device import resolve_device
from amdcli.errors import AmdInputError
from amdcli.outputs import check_output_dir
from amdcli.artifact.checkpoint import BEST, LAST
from amdcli.artifact.load import load_model
from amdcli.data.samples import sample_limits
from amdcli.data.ids import positions

CLUSTERS = "clusters.parquet"


@dataclass
class ClusterResult:
    out: Path
    part: str
    labels: np.ndarray        # [S]
    distances: np.ndarray     # [S]
    rows: list[dict]
    spread: list[dict]


def _checkpoint_path(run_dir: Path, which: str) -> Path:
    if which in ("best", "last"):
        path = Path(run_dir) / (BEST if which == "best" else LAST)
        if not path.is_file():
            raise AmdInputError(run_dir, f"not a run folder (no {path.name}); train one with `amd train`")
        return path
    return Path(which)


def _select_part(data_dir: Path, name: str, trained_on: str | None) -> tuple[str, Path]:
    """--part if given; else the part DATA_DIR is; else (a root) the part the run trained on."""
    data_dir = Path(data_dir)
    if not name and (data_dir / AGENTS).is_file():
        return next(iter(part_dirs(data_dir).items()))
    everything = part_dirs(find_root(data_dir))
    want = name or trained_on
    if want not in everything:
        raise AmdInputError(data_dir, f"no part {want!r} here (parts: {', '.join(sorted(everything))}); "
                                      "choose one with --part")
    return want, everything[want]


def _tails_for(samples: SampleSet, part_dir: Path, given: str) -> tuple[dict[str, np.ndarray] | None, str]:
    path = Path(given) if given else Path(part_dir) / TAILS
    if not path.is_file():
        if given:
            raise AmdInputError(path, "tails file not found")
        return None, f"No {TAILS} beside {part_dir / AGENTS}: run `amd label-tail` for the tag report."
    table = read_checked(path, "tails", ("sample_id",))
    pos, found = positions(string_column(table, "sample_id"), samples.sample_id)
    if not found.all():
        raise AmdInputError(path, f"has no row for {int((~found).sum())} of the {len(samples)} samples "
                                  f"(e.g. {samples.sample_id[~found][0]!r}); label this part with `amd label-tail`")
    return tag_matrix(table, pos), f"Tail tags from {path}."


def cluster_run(run_dir: Path, data_dir: Path, out: Path | None, cfg: ClusterConfig, overwrite: bool = False,
                quiet: bool = False) -> ClusterResult:
    cfg.check()
    device = resolve_device(cfg.device)
    ckpt = _checkpoint_path(run_dir, cfg.checkpoint)
    out = Path(out) if out is not None else Path(run_dir) / "clusters"
    inputs = [Path(run_dir) / BEST, Path(run_dir) / LAST, ckpt, data_dir, cfg.tails or None]
    check_output_dir(out, overwrite, "cluster", inputs)                        # before the work
    with phase(f"loading {ckpt}", not quiet):
        model, meta = load_model(ckpt, device)
    run_cfg = meta["config"]
    part, part_dir = _select_part(data_dir, cfg.part, meta.get("train_part"))
    data = run_cfg.get("data", {})
    limits = sample_limits(data.get("max_neighbors", -1), data.get("max_lanes", -1))
    with phase(f"loading and padding {part_dir}", not quiet):
        samples = SampleSet.from_part(part_dir, **limits)
    if (samples.history_steps, samples.future_steps) != (meta["history_steps"], meta["future_steps"]):
        raise AmdInputError(part_dir, f"has history/future steps {(samples.history_steps, samples.future_steps)}, "
                                      f"the run was trained on {(meta['history_steps'], meta['future_steps'])}")
    tags, tails_note = _tails_for(samples, part_dir, cfg.tails)
    k = cfg.n_clusters or int(run_cfg["contrastive"]["n_clusters"])
    if k > len(samples):
        raise AmdInputError(part_dir, f"has {len(samples)} samples, fewer than the {k} clusters asked for "
                                      "(--n-clusters)")
    seed = cfg.seed if cfg.seed >= 0 else int(run_cfg["seed"])
    with progress(transient=True) as bar:
        task = bar.add_task("encoding", total=len(samples), info=part, visible=not quiet)
        features = encode_all(model, samples, cfg.batch_size, device,
                              on_batch=lambda n: bar.advance(task, n))                # [S, D]
    with phase(f"k-means, k = {k}", not quiet):
        labels, distances, _ = kmeans_labels(features, k, seed, int(run_cfg["contrastive"].get("kmeans_n_init", 1)))
    rows = cluster_rows(labels, distances, tags or {})
    spread = tag_spread(labels, tags) if tags else []
    diag_tags = tags_for_diagnostics(tags) if tags else None
    diagnostics = label_diagnostics(labels, diag_tags)
    if diag_tags is not None:
        diagnostics["silhouette_top5"] = tail_silhouette(features, diag_tags["top_5pct"], seed)
    pick = subsample(len(samples), cfg.tsne_samples)
    with phase(f"t-SNE of {len(pick)} samples", not quiet):
        xy = embed_2d(features[pick], seed, cfg.tsne_perplexity) if len(pick) > 2 else np.zeros((len(pick), 2))
    table = with_metadata(pa.table({
        "sample_id": pa.array(samples.sample_id.astype(str), pa.string()),
        "part": pa.array([part] * len(samples), pa.string()).dictionary_encode(),
        "cluster": pa.array(labels.astype(np.int32), pa.int32()),
        "distance": pa.array(distances.astype(np.float64), pa.float64())}),
        "clusters", "cluster", n_clusters=int(labels.max()) + 1, checkpoint=str(ckpt), part=part, seed=seed,
        ablation=meta.get("ablation"), epoch=meta.get("epoch"))
    title = f"amd cluster: {part} with {ckpt} ({meta.get('ablation')}, epoch {meta.get('epoch')})"
    with atomic_output_dir(out, overwrite, stage="cluster", inputs=[*inputs, part_dir]) as tmp:
        write_parquet(table, tmp / CLUSTERS)
        write_report(rows, spread, tmp, title, tails_note, diagnostics)
        with phase("drawing tsne.png", not quiet):
            tsne_figure(xy, labels[pick], {t: v[pick] for t, v in tags.items()} if tags else None,
                        tmp / "tsne.png", f"t-SNE of {len(pick)} of {len(samples)} samples ({part})")
        save_config(cfg, tmp / "cluster.toml")
    if not quiet:
        shown = [t for t in SHOWN_TAGS if tags and t in tags]
        print_summary(f"{title}; tags in % of each cluster" if shown else title,
                      ["cluster", "n", "dist", *[SHOWN_TAGS[t] for t in shown]],
                      [(r["cluster"], r["samples"], f"{r['mean_distance']:.3f}",
                        *[f"{100 * r[f'{t}_share']:.1f}" for t in shown]) for r in rows])
        console.print(f"{tails_note} Wrote {out / CLUSTERS}, cluster_report.md, tsne.png")
    return ClusterResult(out, part, labels, distances, rows, spread)
