"""`amd cluster`: K-means of a run's contrastive features, with the long-tail tags' spread and a t-SNE figure."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from amdcli.commands.common import exits_on_input_error, toml_string
from amdcli.errors import AmdInputError


@exits_on_input_error
def cluster(
    run_dir: Annotated[Optional[Path], typer.Argument(metavar="RUN_DIR", help="Run folder of `amd train` (its "
                                                      "best.pt unless --set checkpoint=last; default: the newest "
                                                      "finished run in runs/).")] = None,
    data: Annotated[Optional[Path], typer.Option("--data", help="Preprocessed root or part folder to encode "
                                                 "(default: the data the run trained on).")] = None,
    out: Annotated[Optional[Path], typer.Option("--out", "-o", help="Output folder (default RUN_DIR/clusters).")] = None,
    part: Annotated[Optional[str], typer.Option(help="Part to encode (default: the part --data is, else the "
                                                "part the run trained on).")] = None,
    n_clusters: Annotated[Optional[int], typer.Option(help="k of K-means (default: the run's contrastive.n_clusters).")] = None,
    tails: Annotated[Optional[Path], typer.Option(help="tails.parquet of `amd label-tail` (default: beside the "
                                                  "part's agents.parquet).")] = None,
    config: Annotated[Optional[Path], typer.Option(help="TOML file of ClusterConfig keys.")] = None,
    set_: Annotated[Optional[list[str]], typer.Option("--set", help="Override a config key: key=value "
                                                      "(checkpoint, seed, tsne_samples, ...).")] = None,
    overwrite: Annotated[bool, typer.Option(help="Replace an existing output folder.")] = False,
    quiet: Annotated[bool, typer.Option(help="No summary table.")] = False,
) -> None:
    """Encode every sample of a part, cluster the features, report how tail tags spread over the clusters.

    Writes clusters.parquet (seeds `amd train --init-labels`), cluster_report.md/.csv, tag_spread.csv, tsne.png.
    Example: amd cluster   (the newest run in runs/, on the part it trained on)
    A run and part: amd cluster runs/nuscenes-full --data data/nuscenes/val
    """
    from amdcli.console import phase

    with phase("starting (loading torch)", not quiet):
        from amdcli.cluster.config import ClusterConfig
        from amdcli.cluster.run import cluster_run
    from amdcli.config import load_config

    if n_clusters is not None and n_clusters < 1:
        raise AmdInputError(None, f"--n-clusters must be at least 1, got {n_clusters}")
    overrides = list(set_ or [])
    for key, value in (("part", part), ("n_clusters", n_clusters), ("tails", tails)):
        if value is not None:
            overrides.append(f"{key}={value}" if isinstance(value, int) else f"{key}={toml_string(value)}")
    from amdcli.workspace.runs import default_run, run_data

    run_dir = run_dir if run_dir is not None else default_run().path
    data = data if data is not None else run_data(run_dir)
    cluster_run(run_dir, data, out, load_config(ClusterConfig, config, overrides), overwrite=overwrite, quiet=quiet)
