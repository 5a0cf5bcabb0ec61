"""`amd predict`: multimodal trajectories for every sample of an agents table."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from amdcli.commands.common import exits_on_input_error, toml_string
from amdcli.config import load_config


@exits_on_input_error
def predict(
    input_path: Annotated[Path, typer.Argument(metavar="INPUT", help="A raw track file (Parquet or CSV, one row per "
                                               "(time, agent): timestamp or frame, agent_id, x, y; optional "
                                               "agent_type, heading, length, width), a part folder or an "
                                               "agents.parquet.")],
    out: Annotated[Optional[Path], typer.Option("--out", "-o", help="predictions.parquet to write (default: "
                                                "<scene>.predictions.parquet beside a track file; "
                                                "preds/<part>-<model>.parquet for a part).")] = None,
    checkpoint: Annotated[Optional[list[Path]], typer.Option(help="AMD checkpoint (RUN_DIR/best.pt) or a shipped "
                                                             "model's name (`amd models`) for --model amd "
                                                             "(default: the newest finished run in runs/ that fits "
                                                             "the input, else the shipped model); given several "
                                                             "times, an ensemble of them.")] = None,
    model: Annotated[Optional[str], typer.Option(help="amd (default), cv or kalman.")] = None,
    ranking: Annotated[Optional[str], typer.Option(help="Which AMD modes come first. coverage: for minADE_k / "
                                                   "minFDE_k, the first k modes cover the model's mixture best. "
                                                   "miss: for fewer misses (MR_k), coverage of the endpoint plus "
                                                   "a cost per miss (--set miss_cost_m=, miss_radius_m=). "
                                                   "probability: the model's own order, for one most likely "
                                                   "path. auto (default): what the model records, else coverage. "
                                                   "`prob` stays the model's probability; `rank_weight` orders.")] = None,
    mirror: Annotated[Optional[str], typer.Option(rich_help_panel="Research", help="auto (default), on or off: also predict each scene "
                                                  "mirrored (y -> -y) and rank the modes by coverage of both "
                                                  "predictions; auto = on for a model trained on mirrored scenes, "
                                                  "with the coverage ranking or the aggregation. off is "
                                                  "1.5-1.8x faster and a little less accurate (docs/benchmarks.md).")] = None,
    aggregate: Annotated[Optional[str], typer.Option(rich_help_panel="Research", help="auto (default), on or off: the K modes predicted are "
                                                     "the 2K of the scene and its mirror image merged by "
                                                     "k-means (needs the mirror); auto = what the shipped "
                                                     "model records (`amd models --json`).")] = None,
    speed_norm: Annotated[Optional[str], typer.Option(rich_help_panel="Research", help="auto (default), on, "
                                                      "fast or off: a window whose agents move faster or slower "
                                                      "than any training scene (fast: faster only) is scaled to "
                                                      "the training speed, predicted and scaled back (data at "
                                                      "another frame rate or scale); each window's factor from its "
                                                      "own agents; auto = what the model records.")] = None,
    fps: Annotated[Optional[float], typer.Option(help="Frames per second of a track file that has `frame` "
                                                 "instead of `timestamp`.")] = None,
    plot: Annotated[bool, typer.Option("--plot", help="Also write <out>.png: the scene's tracks and every "
                                       "agent's modes (track files).")] = False,
    device: Annotated[Optional[str], typer.Option(help="torch device for the AMD model, e.g. cpu, cuda:0.")] = None,
    batch_size: Annotated[Optional[int], typer.Option(help="Samples per forward pass.")] = None,
    config: Annotated[Optional[Path], typer.Option(help="TOML file with keys model, ranking, miss_cost_m, miss_radius_m, mirror, aggregate, speed_norm, batch_size, device.")] = None,
    set_: Annotated[Optional[list[str]], typer.Option("--set", help="Override a config key: key=value.")] = None,
    overwrite: Annotated[bool, typer.Option(help="Replace an existing --out (an earlier predictions file).")] = False,
    format_: Annotated[str, typer.Option("--format", help="parquet, or nuscenes-challenge: also write the "
                                         "prediction challenge's JSON beside --out (<out>.json; official devkit "
                                         "layout only).")] = "parquet",
) -> None:
    """Predict K trajectories with probabilities per agent (global and target frame, Laplace scales).

    A track file: every agent present at its last time stamp with enough history, in the file's frame.
    Example: amd predict scene.parquet --plot   (-> scene.predictions.parquet, scene.predictions.png)
    A part: amd predict data/nuscenes/val   (the newest fitting run -> preds/val-<run>.parquet)
    A shipped model: amd predict data/eth-ucy/zara1/test --checkpoint eth-ucy-zara1   (see `amd models`)
    An ensemble of runs: amd predict data/nuscenes/val --checkpoint runs/a/best.pt --checkpoint runs/b/best.pt
    Baselines: amd predict data/eth-ucy/zara1/test --model cv
    """
    from amdcli.predict.auto import predict_input
    from amdcli.predict.challenge import check_challenge_input, write_challenge_json
    from amdcli.predict.run import PredictConfig

    if format_ not in ("parquet", "nuscenes-challenge"):
        raise typer.BadParameter(f"{format_!r}: choose parquet or nuscenes-challenge", param_hint="--format")
    if format_ == "nuscenes-challenge":
        check_challenge_input(input_path)

    overrides = list(set_ or [])
    for key, value in (("model", model), ("ranking", ranking), ("mirror", mirror), ("aggregate", aggregate),
                       ("speed_norm", speed_norm), ("device", device),
                       ("batch_size", batch_size)):
        if value is not None:
            overrides.append(f"{key}={value}" if key == "batch_size" else f"{key}={toml_string(value)}")
    cfg = load_config(PredictConfig, config, overrides)
    if checkpoint:
        checkpoint = checkpoint[0] if len(checkpoint) == 1 else list(checkpoint)
    result = predict_input(input_path, out, cfg, checkpoint or None, fps=fps, plot=plot, overwrite=overwrite)
    if format_ == "nuscenes-challenge":
        from amdcli.console import console

        console.print(f"challenge JSON: {write_challenge_json(Path(result['out']))}", highlight=False)
