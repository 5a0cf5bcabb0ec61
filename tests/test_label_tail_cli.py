"""`amd label-tail` through the CLI: outputs beside or under --out, refusals (exit 2, nothing written), --by."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from amdcli.atomic import write_parquet
from amdcli.cli import app
from amdcli.config import load_config
from amdcli.data.samples import SampleSet
from amdcli.data.schema import read_checked, table_metadata, with_metadata
from amdcli.data.synthetic import write_synthetic_root
from amdcli.predict.predictions_io import predictions_table
from amdcli.tails.config import TailConfig
from amdcli.tails.label import COLUMNS

runner = CliRunner()
PARTS = {"train": 250, "test": 120}


@pytest.fixture(scope="module")
def root_template(tmp_path_factory) -> Path:
    return write_synthetic_root(tmp_path_factory.mktemp("synthetic") / "data", PARTS)


@pytest.fixture
def root(root_template, tmp_path) -> Path:
    return Path(shutil.copytree(root_template, tmp_path / "data"))


def _invoke(*args: str):
    return runner.invoke(app, ["label-tail", *map(str, args)])


def _tails_files(folder: Path) -> list[Path]:
    return sorted(p for p in folder.rglob("tails*"))


def test_labels_every_part_beside_agents(root):
    res = _invoke(root)
    assert res.exit_code == 0, res.output
    assert "Top 1%" in res.output and "train" in res.output
    for name, n in PARTS.items():
        table = read_checked(root / name / "tails.parquet", "tails", COLUMNS)
        assert table.num_rows == n
        assert table.column("sample_id").to_pylist() == list(SampleSet.from_part(root / name).sample_id)
        for k in range(1, 6):
            assert sum(table.column(f"top_{k}pct").to_pylist()) == n * k // 100
        top5, rest = np.array(table.column("top_5pct")), np.array(table.column("rest"))
        assert (top5 ^ rest).all()
        tags = np.stack([np.array(table.column(c)) for c in ("rapid_acceleration", "rapid_deceleration",
                                                            "sharp_lane_change", "sharp_turn")])
        assert (np.array(table.column("normal")) == ~tags.any(0)).all()
        np.testing.assert_allclose(np.array(table.column("score")), np.array(table.column("kalman_fde")))
        meta = table_metadata(table)
        assert meta["stage"] == "label-tail" and meta["score_source"] == "kalman" and meta["part"] == name
        assert meta["thresholds"]["risk"]["radius_rule"] == "half_width"
        saved = load_config(TailConfig, root / name / "tails.toml")
        assert saved == TailConfig()
        assert (root / name / "tails.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_second_run_needs_overwrite(root):
    assert _invoke(root / "test", "--no-figures").exit_code == 0
    res = _invoke(root / "test", "--no-figures")
    assert res.exit_code == 2 and "already labelled" in res.output
    res = _invoke(root / "test", "--no-figures", "--overwrite", "--set", "vehicle_state.pedestrian.sharp_turn_deg=10")
    assert res.exit_code == 0, res.output
    assert load_config(TailConfig, root / "test" / "tails.toml").vehicle_state.pedestrian.sharp_turn_deg == 10.0


def test_out_mirrors_the_part_layout_and_leaves_the_input_alone(root, tmp_path):
    out = tmp_path / "tails"
    cfg = tmp_path / "t.toml"
    cfg.write_text("[risk]\nradius_rule = \"half_diagonal\"\n")
    res = _invoke(root, "--out", out, "--config", cfg, "--no-figures")
    assert res.exit_code == 0, res.output
    assert _tails_files(root) == []
    assert sorted(p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file()) == \
        ["test/tails.parquet", "test/tails.toml", "train/tails.parquet", "train/tails.toml"]
    meta = table_metadata(read_checked(out / "train" / "tails.parquet", "tails"))
    assert meta["thresholds"]["risk"]["radius_rule"] == "half_diagonal"
    assert _invoke(root, "--out", out).exit_code == 2                      # exists: needs --overwrite


def test_foreign_schema_part_is_refused_and_nothing_is_written(root):
    table = read_checked(root / "train" / "agents.parquet", "agents")
    write_parquet(with_metadata(table, "predictions", "predict"), root / "test" / "agents.parquet")
    res = _invoke(root)
    assert res.exit_code == 2
    assert "is a 'predictions' table" in res.output and len(res.output.strip().splitlines()) == 1
    assert _tails_files(root) == []


def test_missing_folder_and_bad_settings_exit_2(root, tmp_path):
    res = _invoke(tmp_path / "nothing")
    assert res.exit_code == 2 and "no such file or folder" in res.output
    (tmp_path / "empty").mkdir()
    assert _invoke(tmp_path / "empty").exit_code == 2                      # no manifest.json
    res = _invoke(root, "--set", "risk.no_such_key=1")
    assert res.exit_code == 2 and "unknown config key" in res.output
    res = _invoke(root, "--set", "vehicle_state.vehicle.turn_window_s=0")
    assert res.exit_code == 2 and "must be positive" in res.output
    assert _tails_files(root) == []


def _write_predictions(path: Path, part: Path, offsets: np.ndarray, drop: int = 0) -> None:
    """Two modes per sample around the true future: mode 0 off by `offsets` metres, mode 1 by offsets + 1."""
    samples = SampleSet.from_part(part)
    fut = samples.arrays["target_fut"].astype(np.float64)                       # [S, T_f, 2]
    local = np.stack([fut + np.stack([offsets, np.zeros_like(offsets)], -1)[:, None],
                      fut + np.stack([np.zeros_like(offsets), offsets + 1], -1)[:, None]], 1)   # [S, 2, T_f, 2]
    keep = slice(drop, None)
    table = predictions_table(samples.sample_id[keep], np.full((len(fut), 2), 0.5)[keep], local[keep],
                              local[keep], np.ones_like(local)[keep], model="test-model", dt_s=samples.dt_s)
    write_parquet(table, path)


def test_by_predictions_ranks_by_their_min_fde(root, tmp_path):
    n = PARTS["test"]
    offsets = np.random.default_rng(0).permutation(n).astype(float) / 10          # distinct minFDEs
    preds = tmp_path / "preds.parquet"
    _write_predictions(preds, root / "test", offsets)
    res = _invoke(root / "test", "--by", preds)
    assert res.exit_code == 0, res.output
    table = read_checked(root / "test" / "tails.parquet", "tails")
    np.testing.assert_allclose(np.array(table.column("score")), offsets, atol=1e-4)
    top = np.array(table.column("top_1pct"))
    assert np.flatnonzero(top).tolist() == [int(np.argmax(offsets))]
    assert table_metadata(table)["score_source"] == "predictions:test-model"
    assert not np.allclose(np.array(table.column("score")), np.array(table.column("kalman_fde")))


def test_by_predictions_that_do_not_match_exit_2(root, tmp_path):
    preds = tmp_path / "preds.parquet"
    _write_predictions(preds, root / "test", np.ones(PARTS["test"]), drop=3)    # three samples lack predictions
    res = _invoke(root / "test", "--by", preds)
    assert res.exit_code == 2 and "does not match the samples" in res.output
    _write_predictions(preds, root / "test", np.ones(PARTS["test"]))
    res = _invoke(root, "--by", preds)                                           # whole root: train lacks them
    assert res.exit_code == 2 and "part 'train'" in res.output
    res = _invoke(root / "test", "--by", root / "test" / "agents.parquet")     # not a predictions file
    assert res.exit_code == 2
    assert _tails_files(root) == []


def test_horizon_steps_scores_the_first_steps_only(root, tmp_path):
    from amdcli.baselines import kalman_cv

    res = _invoke(root / "test", "--out", tmp_path / "h4", "--set", "prediction_error.horizon_steps=4", "--no-figures")
    assert res.exit_code == 0, res.output
    table = read_checked(tmp_path / "h4" / "test" / "tails.parquet", "tails")
    a = SampleSet.from_part(root / "test").arrays
    pred = kalman_cv(a["target_hist"].astype(np.float64), a["target_hist_mask"], 4)
    expected = np.linalg.norm(pred[:, -1] - a["target_fut"][:, 3], axis=-1)        # synthetic futures are complete
    np.testing.assert_allclose(np.array(table.column("kalman_fde")), expected, rtol=1e-5, atol=1e-5)
