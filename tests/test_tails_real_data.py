"""label-tail on the real data (../shared/data): ETH/UCY eth/test and nuScenes v1.0-mini, preprocessed here."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from amdcli.cli import app
from amdcli.data.schema import read_checked
from amdcli.tails.label import COLUMNS
from tests.conftest import real_data

runner = CliRunner()


@pytest.fixture(scope="module")
def eth_test_part(tmp_path_factory) -> Path:
    """Only eth/test preprocessed: a split folder whose train/ and val/ point at its test/ (one small file)."""
    from amdcli.preprocess.eth_ucy import preprocess_eth_ucy

    test_dir = real_data("eth_ucy", "eth", "test")
    raw = tmp_path_factory.mktemp("eth_raw") / "eth"
    raw.mkdir()
    for subset in ("train", "val", "test"):
        (raw / subset).symlink_to(test_dir, target_is_directory=True)
    out = tmp_path_factory.mktemp("eth_pre") / "data"
    preprocess_eth_ucy(raw, out, quiet=True)
    return out / "eth" / "test"


def _column(table, name: str) -> np.ndarray:
    return np.asarray(table.column(name).to_numpy(zero_copy_only=False))


def test_eth_test_top_1pct_is_much_harder_than_the_rest(eth_test_part):
    res = runner.invoke(app, ["label-tail", str(eth_test_part), "--no-figures"])
    assert res.exit_code == 0, res.output
    table = read_checked(eth_test_part / "tails.parquet", "tails", COLUMNS)
    n = table.num_rows
    top1, rest, fde = _column(table, "top_1pct"), _column(table, "rest"), _column(table, "kalman_fde")
    assert n > 100 and top1.sum() == n // 100
    assert fde[top1].mean() > 3 * fde[rest].mean()                          # a wide margin
    assert np.isfinite(fde).all()
    normal = _column(table, "normal")
    assert 0.2 < normal.mean() < 1.0
    for tag in ("rapid_acceleration", "rapid_deceleration", "sharp_lane_change", "sharp_turn"):
        flag = _column(table, tag)                                            # manoeuvres are harder to predict
        assert flag.any() and fde[flag].mean() > 2 * fde[normal].mean(), tag
    assert _column(table, "risk_top_3pct").sum() <= 3 * n // 100


def test_nuscenes_mini_is_labelled(tmp_path):
    from amdcli.preprocess.nuscenes import NuScenesConfig, preprocess_nuscenes

    raw = real_data("nuscenes_pred_agentformer", "mini")
    data = tmp_path / "nuscenes"
    preprocess_nuscenes(raw, data, NuScenesConfig(lanes=False, workers=1), quiet=True)
    res = runner.invoke(app, ["label-tail", str(data), "--out", str(tmp_path / "tails"), "--no-figures"])
    assert res.exit_code == 0, res.output
    table = read_checked(tmp_path / "tails" / "train" / "tails.parquet", "tails", COLUMNS)
    n = table.num_rows
    assert n > 500 and _column(table, "top_5pct").sum() == 5 * n // 100
    ttc = _column(table, "min_ttc_s")
    assert (ttc >= 0).all() and np.isfinite(ttc).any() and (ttc > 0).mean() > 0.95   # vehicles rarely overlap
    fde = _column(table, "kalman_fde")
    assert fde[_column(table, "top_1pct")].mean() > 3 * fde[_column(table, "rest")].mean()
    normal = _column(table, "normal")
    assert 0.7 < normal.mean() < 1.0                                          # a few percent per tag
    for tag in ("rapid_acceleration", "rapid_deceleration", "sharp_turn"):
        flag = _column(table, tag)
        assert flag.any() and fde[flag].mean() > fde[normal].mean(), tag
