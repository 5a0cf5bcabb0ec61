"""The paper's Fig. 4 on nuScenes: t-SNE of the features the contrastive losses act on (`model.encode`, as `amd
cluster` embeds them) for the full model, noMoCo and noDCL side by side, on one part, coloured by the Top k %
tiers of `amd label-tail`; each panel gives the Top 5 % silhouette against the rest in feature space (cosine,
contrastive/diagnostics.py: near 0 where the tail mixes with the rest) and the NMI of a k-means of the features
with the Top 5 % tag. The same evenly spaced samples in every panel.

    .venv/bin/python tools/fig4_nuscenes.py runs/abl/data/val full=runs/abl/seed1/full noMoCo=runs/abl/seed1/noMoCo \\
        noDCL=runs/abl/seed1/noDCL --out docs/figures/fig4-nuscenes.png

Also writes the figures beside the PNG as JSON (same name, .json).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from amdcli.artifact.load import load_model  # noqa: E402
from amdcli.cluster.config import ClusterConfig  # noqa: E402
from amdcli.cluster.run import _tails_for  # noqa: E402
from amdcli.cluster.tsne import embed_2d, subsample, tail_tier, tier_scatter  # noqa: E402
from amdcli.contrastive.diagnostics import label_diagnostics, tags_for_diagnostics, tail_silhouette  # noqa: E402
from amdcli.contrastive.encode import encode_all  # noqa: E402
from amdcli.contrastive.iterative_clustering import kmeans_labels  # noqa: E402
from amdcli.data.samples import SampleSet, sample_limits  # noqa: E402


def panel_figures(run: Path, part: Path, pick: np.ndarray | None, samples_at: int, seed: int) -> dict:
    """One run's features on `part`: 2-D t-SNE of the picked samples, silhouette, k-means NMI, tiers."""
    model, meta = load_model(run / "best.pt")
    data = meta["config"].get("data", {})
    samples = SampleSet.from_part(part, **sample_limits(data.get("max_neighbors", -1), data.get("max_lanes", -1)))
    tags, _ = _tails_for(samples, part, None)
    if tags is None:
        sys.exit(f"{part}: no tails.parquet (run `amd label-tail` on it first)")
    features = encode_all(model, samples)                                         # [S, D]
    k = int(meta["config"]["contrastive"]["n_clusters"])
    labels, _, _ = kmeans_labels(features, k, seed, 1)
    diag = label_diagnostics(labels, tags_for_diagnostics(tags))
    pick = subsample(len(samples), samples_at) if pick is None else pick
    tier, names = tail_tier({t: v[pick] for t, v in tags.items()})
    return {"xy": embed_2d(features[pick], seed), "tier": tier, "names": names, "pick": pick,
            "silhouette_top5": tail_silhouette(features, tags["top_5pct"], seed),
            "nmi_top5": diag.get("label_nmi_top5"), "clusters": k, "epoch": meta.get("epoch")}


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("part", type=Path, help="a labelled part (e.g. runs/abl/data/val)")
    ap.add_argument("runs", nargs="+", help="NAME=RUN_DIR, one per panel, in order")
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--samples", type=int, default=ClusterConfig().tsne_samples, help="points per panel")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    panels, pick = {}, None
    for item in args.runs:
        name, _, run = item.partition("=")
        panels[name] = panel_figures(Path(run), args.part, pick, args.samples, args.seed)
        pick = panels[name]["pick"]
    fig, axes = plt.subplots(1, len(panels), figsize=(5.0 * len(panels), 5.0), squeeze=False)
    for ax, (name, p) in zip(axes[0], panels.items()):
        tier_scatter(ax, p["xy"], p["tier"], p["names"])
        ax.set(xticks=[], yticks=[], title=f"{name}: Top 5 % silhouette {p['silhouette_top5']:+.3f}, "
                                           f"k-means NMI {p['nmi_top5']:.3f}")
        ax.title.set_fontsize(9)
    axes[0, 0].legend(fontsize=7, markerscale=1.5, loc="best")
    fig.suptitle(f"t-SNE of the contrastive features on {args.part} ({len(pick)} evenly spaced targets)", fontsize=10)
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=110)
    record = {name: {k: p[k] for k in ("silhouette_top5", "nmi_top5", "clusters", "epoch")} for name, p in panels.items()}
    args.out.with_suffix(".json").write_text(json.dumps({"part": str(args.part), "runs": args.runs,
                                                         "panels": record}, indent=1) + "\n")
    print(json.dumps(record, indent=1))


if __name__ == "__main__":
    main()
