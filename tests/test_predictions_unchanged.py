"""The shipped models predict as they did before the refactors of the prediction path: tests/data/
shipped_predictions.npz holds the modes, scales and probabilities of 8 windows per model (zara1/test,
nuScenes mini val; `--speed-norm off`), made by the code at the start of that work (git d03ef63, one torch thread).
On the CPU that made them they must be equal bit for bit; elsewhere float rounding may differ, so to 1e-5."""

from __future__ import annotations

import platform
from pathlib import Path

import numpy as np
import pytest
import torch

from amdcli.config import load_config
from amdcli.predict.run import PredictConfig, forecast, load_samples, make_predictor
from amdcli.zoo import list_models
from conftest import real_data

REFERENCE = Path(__file__).parent / "data" / "shipped_predictions.npz"


def _cpu() -> str:
    try:
        return next(l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name"))
    except (OSError, StopIteration):
        return platform.processor()


@pytest.mark.slow
@pytest.mark.real_data
def test_shipped_models_predict_bit_for_bit_as_before(tmp_path, monkeypatch):
    from amdcli.preprocess.eth_ucy import EthUcyConfig, preprocess_eth_ucy
    from amdcli.preprocess.nuscenes import NuScenesConfig, preprocess_nuscenes

    monkeypatch.delenv("AMD_ZOO_DIR", raising=False)
    torch.set_num_threads(1)
    (tmp_path / "raw").mkdir()
    (tmp_path / "raw" / "zara1").symlink_to(real_data("eth_ucy", "zara1"))
    preprocess_eth_ucy(tmp_path / "raw", tmp_path / "eth", EthUcyConfig(workers=1), quiet=True)
    preprocess_nuscenes(real_data("nuscenes_pred_agentformer", "mini"), tmp_path / "nus", NuScenesConfig(), quiet=True)
    parts = {"eth-ucy": tmp_path / "eth" / "zara1" / "test", "nuscenes": tmp_path / "nus" / "val"}
    ref = np.load(REFERENCE)
    exact = str(ref["cpu"]) == _cpu() and str(ref["torch"]) == torch.__version__
    cfg = load_config(PredictConfig, None, ['speed_norm="off"'])
    for model in list_models():
        predictor = make_predictor(cfg, model.path)
        samples = load_samples(parts[model.dataset], predictor).subset(np.arange(8))
        fc = forecast(samples, cfg, predictor, show_progress=False)[0]
        for key in ("loc", "scale", "prob"):
            got, want = getattr(fc, key), ref[f"{model.name}/{key}"]
            if exact:
                assert np.array_equal(got, want), (model.name, key)
            else:
                np.testing.assert_allclose(got, want, atol=1e-5, rtol=0, err_msg=f"{model.name} {key}")
