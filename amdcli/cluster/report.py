"""How the long-tail tags of tails.parquet spread over the clusters: per-cluster shares and per-tag spread.

Tag columns are the boolean columns of tails.parquet (interfaces.md); those a file lacks are skipped.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np
import pyarrow as pa

from amdcli.atomic import write_text
from amdcli.tails.top_k import RISK_K_PERCENT, TOP_K_PERCENT
from amdcli.tails.vehicle_state import TAGS

# The boolean columns `amd label-tail` writes (amdcli/tails/label.py COLUMNS), in its order.
TAG_COLUMNS = (*[f"top_{k}pct" for k in TOP_K_PERCENT], "rest", *[f"risk_top_{k}pct" for k in RISK_K_PERCENT],
               *TAGS, "normal")
# The tags of the terminal summary (% of each cluster's samples), with short headers so it fits 80 columns.
SHOWN_TAGS = {"top_1pct": "top1", "top_5pct": "top5", "risk_top_3pct": "risk3", "rapid_acceleration": "RA",
              "rapid_deceleration": "RD", "sharp_lane_change": "SLC", "sharp_turn": "ST", "normal": "norm"}


def tag_matrix(tails: pa.Table, order: np.ndarray) -> dict[str, np.ndarray]:
    """{tag: [S] bool} for the tag columns `tails` has, rows reordered by `order` (aligned to the samples)."""
    return {t: np.asarray(tails.column(t).to_numpy(zero_copy_only=False), bool)[order]
            for t in TAG_COLUMNS if t in tails.column_names}


def cluster_rows(labels: np.ndarray, distances: np.ndarray, tags: dict[str, np.ndarray]) -> list[dict]:
    """One dict per cluster: size, share of samples, mean distance to centre, and per tag count and share."""
    k = int(labels.max()) + 1 if len(labels) else 0
    size = np.bincount(labels, minlength=k)                                   # [C]
    mean_d = np.bincount(labels, weights=distances, minlength=k) / np.maximum(size, 1)
    rows = []
    counts = {t: np.bincount(labels, weights=v.astype(float), minlength=k) for t, v in tags.items()}
    for c in range(k):
        row = {"cluster": c, "samples": int(size[c]), "share": size[c] / max(len(labels), 1),
               "mean_distance": float(mean_d[c])}
        for t in tags:
            row[f"{t}_count"] = int(counts[t][c])
            row[f"{t}_share"] = counts[t][c] / max(size[c], 1)
        rows.append(row)
    return rows


def tag_spread(labels: np.ndarray, tags: dict[str, np.ndarray]) -> list[dict]:
    """Per tag: how many samples carry it, the cluster holding most of them and its share of the tag,
    how many clusters hold any, and the normalised entropy of the tag over clusters (0 = one cluster,
    1 = spread evenly); lift = the top cluster's tag rate over the overall rate."""
    k = int(labels.max()) + 1 if len(labels) else 1
    size = np.bincount(labels, minlength=k)
    out = []
    for t, v in tags.items():
        n = int(v.sum())
        per = np.bincount(labels[v], minlength=k).astype(float)               # [C]
        row = {"tag": t, "samples": n, "top_cluster": -1, "top_cluster_share": float("nan"), "clusters": 0,
               "entropy": float("nan"), "lift": float("nan")}
        if n:
            p = per / n
            nz = p[p > 0]
            top = int(per.argmax())
            row.update(top_cluster=top, top_cluster_share=float(p[top]), clusters=int((per > 0).sum()),
                       entropy=max(float(-(nz * np.log(nz)).sum() / np.log(k)), 0.0) if k > 1 else 0.0,
                       lift=float((per[top] / size[top]) / (n / len(labels))))
        out.append(row)
    return out


def _csv(rows: list[dict]) -> str:
    buf = io.StringIO()
    if rows:
        w = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
        w.writeheader()
        w.writerows(rows)
    return buf.getvalue()


def _md_table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    return "\n".join(lines + ["| " + " | ".join(r) + " |" for r in rows]) + "\n"


def write_report(rows: list[dict], spread: list[dict], out: Path, title: str, tails_note: str,
                 diagnostics: dict | None = None) -> None:
    """cluster_report.csv (per cluster), tag_spread.csv (per tag) and cluster_report.md (both, readable)."""
    out = Path(out)
    write_text(_csv(rows), out / "cluster_report.csv")
    if spread:
        write_text(_csv(spread), out / "tag_spread.csv")
    tags = [t for t in TAG_COLUMNS if rows and f"{t}_share" in rows[0]]
    md = [f"# {title}\n", f"{tails_note}\n", "## Clusters (share of each cluster's samples holding a tag)\n"]
    md.append(_md_table(["cluster", "samples", "mean dist"] + tags,
                        [[str(r["cluster"]), str(r["samples"]), f"{r['mean_distance']:.3f}"]
                         + [f"{100 * r[f'{t}_share']:.1f}%" for t in tags] for r in rows]))
    if spread:
        md.append("\n## How each tag spreads over the clusters\n")
        md.append(_md_table(["tag", "samples", "top cluster", "its share of the tag", "clusters holding it",
                             "entropy (0 = one cluster, 1 = even)", "lift"],
                            [[s["tag"], str(s["samples"]), str(s["top_cluster"]) if s["samples"] else "-",
                              f"{100 * s['top_cluster_share']:.1f}%" if s["samples"] else "-", str(s["clusters"]),
                              f"{s['entropy']:.2f}" if s["samples"] else "-",
                              f"{s['lift']:.2f}" if s["samples"] else "-"] for s in spread]))
    if diagnostics:
        md.append("\n## Do the clusters single the tail out (amdcli/contrastive/diagnostics.py)\n")
        md.append(_md_table(["figure", "value"], [[k, f"{v:.4f}"] for k, v in diagnostics.items()]))
        write_text(_csv([diagnostics]), out / "diagnostics.csv")
    write_text("\n".join(md), out / "cluster_report.md")
