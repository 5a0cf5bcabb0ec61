"""The nuScenes prediction challenge's submission format: a JSON list with one entry per (instance, sample),
as nuscenes-devkit's `eval/prediction/data_classes.Prediction.serialize` writes it:
{"instance": token, "sample": token, "prediction": [K][12][2] global x/y, "probabilities": [K]}.

The tokens come from the sample ids of the official devkit layout, `{instance_token}_{sample_token}`
(amdcli/preprocess/nuscenes_devkit.py); other data has no tokens and is refused.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from amdcli.atomic import write_json
from amdcli.errors import AmdInputError
from amdcli.predict.predictions_io import Predictions, load_predictions

CHALLENGE_STEPS = 12           # 6 s at 2 Hz
CHALLENGE_DT_S = 0.5
MAX_MODES = 25                 # nuscenes-devkit MAX_NUMBER_OF_MODES
TOKEN_PAIR = re.compile(r"^([0-9a-f]{32})_([0-9a-f]{32})$")


def challenge_path(predictions_path: Path) -> Path:
    """preds/val-amd.parquet -> preds/val-amd.json."""
    return Path(predictions_path).with_suffix(".json")


def challenge_records(pred: Predictions, source: Path | None = None) -> list[dict]:
    """One challenge entry per sample, modes in ranking order; "probabilities" = the `prob` column (the
    ranking weights: the devkit ranks by them); refuses data without devkit tokens."""
    steps, dt = int(pred.meta.get("future_steps", pred.xy.shape[2])), pred.meta.get("dt_s")
    if steps < CHALLENGE_STEPS or (dt is not None and abs(float(dt) - CHALLENGE_DT_S) > 1e-9):
        raise AmdInputError(source, f"predicts {steps} steps at dt {dt} s; the nuScenes challenge needs "
                                    f"{CHALLENGE_STEPS} steps at {CHALLENGE_DT_S} s")
    if pred.prob.shape[1] > MAX_MODES:
        raise AmdInputError(source, f"has {pred.prob.shape[1]} modes; the challenge takes at most {MAX_MODES}")
    out = []
    for i, sid in enumerate(pred.sample_id.astype(str)):
        m = TOKEN_PAIR.match(sid)
        if m is None:
            raise AmdInputError(source, f"sample id {sid!r} holds no nuScenes instance/sample tokens; "
                                        "--format nuscenes-challenge needs data preprocessed from the official "
                                        "devkit layout (v1.0-*/ tables)")
        out.append({"instance": m.group(1), "sample": m.group(2),
                    "prediction": np.round(pred.xy[i, :, :CHALLENGE_STEPS], 4).tolist(),   # [K, 12, 2]
                    "probabilities": pred.prob[i].tolist()})                              # [K]
    return out


def write_challenge_json(predictions_path: Path, out: Path | None = None) -> Path:
    """Convert a predictions.parquet into the challenge JSON (default: beside it, .json); returns its path."""
    predictions_path = Path(predictions_path)
    records = challenge_records(load_predictions(predictions_path), predictions_path)
    out = Path(out) if out is not None else challenge_path(predictions_path)
    write_json(records, out)
    return out


def check_challenge_input(input_path: Path) -> None:
    """Refuse, before any work, an input that is not a part of the official devkit layout."""
    from amdcli.data.manifest import find_root, read_manifest

    path = Path(input_path)
    try:
        layout = read_manifest(find_root(path if path.is_dir() else path.parent)).get("source", {}).get("layout")
    except AmdInputError:
        layout = None
    if layout != "devkit":
        raise AmdInputError(input_path, "--format nuscenes-challenge needs a part preprocessed from the official "
                                        "nuScenes devkit layout (its sample ids hold the instance/sample tokens); "
                                        f"this input is {'layout ' + repr(layout) if layout else 'not such a part'}")
