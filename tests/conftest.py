"""Shared fixtures. Tests that read ../shared/data skip where it is absent, unless
AMD_REQUIRE_REAL_DATA=1 (set by .ci/run), where its absence is a failure."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
import torch

torch.set_num_threads(1)  # tests share 2 cores; keep them predictable
os.environ.setdefault("OMP_NUM_THREADS", "1")   # and so does `amd predict` (amdcli/threads.py) in them

SHARED_DATA = Path(os.environ.get("AMD_SHARED_DATA", Path(__file__).resolve().parents[1].parent / "shared" / "data"))


def real_data(*parts: str) -> Path:
    """Path under ../shared/data; skips the test (or fails under AMD_REQUIRE_REAL_DATA=1) if absent."""
    path = SHARED_DATA.joinpath(*parts)
    if not path.exists():
        if os.environ.get("AMD_REQUIRE_REAL_DATA") == "1":
            pytest.fail(f"real data required but missing: {path}")
        pytest.skip(f"real data not available: {path}")
    return path


@pytest.fixture
def eth_ucy_raw() -> Path:
    return real_data("eth_ucy")


@pytest.fixture
def nuscenes_pred_raw() -> Path:
    return real_data("nuscenes_pred_agentformer")


@pytest.fixture(autouse=True)
def _empty_zoo(tmp_path_factory, monkeypatch):
    """Every test sees an empty zoo (AMD_ZOO_DIR) unless it sets its own, so the models the package ships
    never change which model a test's `amd predict` picks; tests/test_zoo_shipped.py reads the real one."""
    monkeypatch.setenv("AMD_ZOO_DIR", str(tmp_path_factory.getbasetemp() / "empty-zoo"))


# The fast lane (`pytest -m "not slow"`) leaves out whole modules that train models, run the shipped models on
# real data or run every stage; tests marked `slow` or `real_data` elsewhere are left out too.
SLOW_MODULES = {"test_end_to_end", "test_demo", "test_reproduce_smoke", "test_shipped_targets",
                "test_shipped_targets_eth_ucy", "test_zoo_shipped", "test_window_independence", "test_train_ddp",
                "test_train_resume", "test_train_ablations", "test_tails_real_data", "test_preprocess_eth_ucy_real",
                "test_results_table6", "test_predictions_unchanged"}


def pytest_collection_modifyitems(config, items):
    for item in items:
        if item.module.__name__ in SLOW_MODULES or item.get_closest_marker("real_data"):
            item.add_marker(pytest.mark.slow)
