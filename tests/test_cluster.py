"""`amd cluster`: k-means of a run's features (the IC code), clusters.parquet, the tail-tag report, t-SNE;
its output seeds `amd train --init-labels` for the noIC ablation."""

from __future__ import annotations

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from amdcli.cli import app
from amdcli.contrastive.encode import encode_all
from amdcli.cluster.report import cluster_rows, tag_spread
from amdcli.contrastive.iterative_clustering import kmeans_labels
from amdcli.data.samples import SampleSet
from amdcli.data.schema import read_checked, string_column, with_metadata
from amdcli.artifact.checkpoint import read_checkpoint
from amdcli.artifact.load import load_model
from amdcli.train.config import resolve_train_config
from amdcli.train.loop import fit
from test_train_fixtures import TINY, make_eth_slice

runner = CliRunner()


def test_report_counts_by_hand():
    labels = np.array([0, 0, 1, 1, 1, 2])
    dist = np.array([1.0, 3.0, 0.5, 0.5, 2.0, 4.0])
    tags = {"top_1pct": np.array([1, 0, 0, 0, 0, 1], bool), "normal": np.array([0, 1, 1, 1, 1, 0], bool)}
    rows = cluster_rows(labels, dist, tags)
    assert [r["samples"] for r in rows] == [2, 3, 1] and rows[0]["mean_distance"] == 2.0
    assert [r["top_1pct_count"] for r in rows] == [1, 0, 1] and rows[1]["normal_share"] == 1.0
    spread = {s["tag"]: s for s in tag_spread(labels, tags)}
    top = spread["top_1pct"]                        # 2 samples, in clusters 0 and 2: half each
    assert top["samples"] == 2 and top["clusters"] == 2 and top["top_cluster_share"] == 0.5
    assert top["entropy"] == pytest.approx(np.log(2) / np.log(3))
    assert top["lift"] == pytest.approx((1 / 2) / (2 / 6))
    assert spread["normal"]["top_cluster"] == 1 and spread["normal"]["top_cluster_share"] == 0.75


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    from amdcli.tails.config import TailConfig
    from amdcli.tails.label import label_tail

    tmp = tmp_path_factory.mktemp("cluster")
    root = make_eth_slice(tmp)
    label_tail(root / "eth" / "train", TailConfig(), quiet=True)       # tails.parquet beside agents.parquet
    fit(root, tmp / "run", resolve_train_config(None, TINY + ["epochs=1"]), quiet=True)
    return root, tmp / "run"


@pytest.mark.real_data
def test_cluster_writes_labels_report_and_figure(trained, tmp_path):
    root, run = trained
    out = tmp_path / "clusters"
    res = runner.invoke(app, ["cluster", str(run), "--data", str(root), "--out", str(out), "--n-clusters", "5",
                              "--set", "tsne_samples=120"])
    assert res.exit_code == 0, res.output
    table = read_checked(out / "clusters.parquet", "clusters", ("sample_id", "part", "cluster", "distance"))
    samples = SampleSet.from_part(root / "eth" / "train")          # the part the run trained on
    assert string_column(table, "sample_id").tolist() == samples.sample_id.tolist()
    # the same k-means as iterative clustering, on the run's encoder
    model, meta = load_model(run / "best.pt")
    labels, dist, _ = kmeans_labels(encode_all(model, samples), 5, meta["config"]["seed"])
    assert np.array_equal(table.column("cluster").to_numpy(), labels)
    assert np.allclose(table.column("distance").to_numpy(), dist)
    report = (out / "cluster_report.md").read_text()
    assert "| top_1pct |" in report and "sharp_turn" in report and "tails.parquet" in report
    assert "## Do the clusters single the tail out" in report and "| label_nmi_top5 |" in report
    assert "| silhouette_top5 |" in report and (out / "diagnostics.csv").is_file()
    csv_rows = (out / "cluster_report.csv").read_text().splitlines()
    assert len(csv_rows) == 1 + 5 and "top_5pct_share" in csv_rows[0]
    assert (out / "tsne.png").stat().st_size > 10_000 and (out / "tag_spread.csv").is_file()
    # the counts in the report are those of tails.parquet
    tails = pq.read_table(root / "eth" / "train" / "tails.parquet")
    n_top5 = sum(int(r.split(",")[csv_rows[0].split(",").index("top_5pct_count")]) for r in csv_rows[1:])
    assert n_top5 == int(np.sum(tails.column("top_5pct").to_numpy()))
    again = runner.invoke(app, ["cluster", str(run), "--data", str(root), "--out", str(out)])
    assert again.exit_code == 2 and "--overwrite" in again.output


@pytest.mark.real_data
def test_cluster_output_seeds_the_static_labels_of_noIC(trained, tmp_path):
    root, run = trained
    out = tmp_path / "clusters"
    res = runner.invoke(app, ["cluster", str(run), "--data", str(root / "eth" / "train"), "--out", str(out),
                              "--set", "tsne_samples=60", "--quiet"])
    assert res.exit_code == 0, res.output
    clusters = pq.read_table(out / "clusters.parquet")
    by_id = dict(zip(clusters.column("sample_id").to_pylist(), clusters.column("cluster").to_pylist()))
    r2 = tmp_path / "noic"
    res = runner.invoke(app, ["train", str(root), "--out", str(r2), "--ablation", "noIC", "--quiet",
                              "--init-labels", str(out / "clusters.parquet"),
                              *[a for kv in TINY + ["epochs=2"] for a in ("--set", kv)]])
    assert res.exit_code == 0, res.output
    history = pq.read_table(r2 / "pseudo_labels.parquet")
    assert set(history.column("epoch").to_pylist()) == {-1}              # static: one labelling, never redone
    assert all(by_id[s] == lab for s, lab in zip(history.column("sample_id").to_pylist(),
                                                 history.column("label").to_pylist()))
    state = read_checkpoint(r2 / "last.pt")
    assert state["pseudo_labels"].tolist() == history.column("label").to_pylist()


def test_cluster_refusals(tmp_path):
    from amdcli.data.synthetic import write_synthetic_root

    root = write_synthetic_root(tmp_path / "data", {"train": 40})
    res = runner.invoke(app, ["cluster", str(tmp_path), "--data", str(root)])
    assert res.exit_code == 2 and "not a run folder" in res.output
    run = tmp_path / "run"
    cfg = resolve_train_config(None, TINY + ["epochs=1", "contrastive.queue_size=16", 'ablation="base"'])
    fit(root, run, cfg, quiet=True)
    tails = with_metadata(pa.table({"sample_id": ["x"], "top_1pct": [True]}), "tails", "label-tail")
    pq.write_table(tails, tmp_path / "tails.parquet")
    res = runner.invoke(app, ["cluster", str(run), "--data", str(root), "--tails", str(tmp_path / "tails.parquet")])
    assert res.exit_code == 2 and "has no row for 40 of the 40 samples" in res.output
    res = runner.invoke(app, ["cluster", str(run), "--data", str(root), "--part", "nope"])
    assert res.exit_code == 2 and "no part 'nope'" in res.output
    res = runner.invoke(app, ["cluster", str(run), "--data", str(root), "--set", "tsne_samples=30", "--quiet"])
    assert res.exit_code == 0, res.output                                   # no tails: a one-panel figure
    assert "No tails.parquet" in (run / "clusters" / "cluster_report.md").read_text()
