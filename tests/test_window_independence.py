"""Every prediction is a function of its own window: predicting a part and a subset of it gives identical
predictions for the windows they share, for every shipped model and every `amd predict` option."""

from __future__ import annotations

import numpy as np
import pytest

from amdcli.config import load_config
from amdcli.predict.run import PredictConfig, forecast, make_predictor
from amdcli.zoo import list_models
from conftest import real_data

OPTIONS = [
    {},                                                            # auto: what the model records
    {"speed_norm": "on"}, {"speed_norm": "fast"}, {"speed_norm": "off"},
    {"ranking": "probability", "mirror": "off"},
    {"ranking": "coverage", "mirror": "off"}, {"ranking": "coverage", "mirror": "on", "aggregate": "on"},
    {"ranking": "miss", "mirror": "on", "aggregate": "off"},
]


@pytest.fixture(scope="module")
def parts(tmp_path_factory):
    """A zara1 test part and a nuScenes mini val part, preprocessed from ../shared/data."""
    from amdcli.preprocess.eth_ucy import EthUcyConfig, preprocess_eth_ucy
    from amdcli.preprocess.nuscenes import NuScenesConfig, preprocess_nuscenes

    tmp = tmp_path_factory.mktemp("parts")
    raw = tmp / "raw"
    raw.mkdir()
    (raw / "zara1").symlink_to(real_data("eth_ucy", "zara1"))
    preprocess_eth_ucy(raw, tmp / "eth-ucy", EthUcyConfig(workers=1), quiet=True)
    preprocess_nuscenes(real_data("nuscenes_pred_agentformer", "mini"), tmp / "nuscenes", NuScenesConfig(), quiet=True)
    return {"eth-ucy": tmp / "eth-ucy" / "zara1" / "test", "nuscenes": tmp / "nuscenes" / "val"}


@pytest.mark.slow
@pytest.mark.real_data
def test_shipped_models_predict_each_window_from_itself(parts, monkeypatch):
    from amdcli.predict.run import load_samples

    monkeypatch.delenv("AMD_ZOO_DIR", raising=False)               # the models the package ships
    models = list_models()
    assert {m.dataset for m in models} == {"eth-ucy", "nuscenes"}
    for model in models:
        predictor = make_predictor(PredictConfig(), model.path)
        samples = load_samples(parts[model.dataset], predictor)
        whole = samples.subset(np.arange(min(48, len(samples))))
        sub = np.arange(1, len(whole), 3)                         # every third window, in another company
        for opts in OPTIONS:
            if opts.get("speed_norm", "off") != "off" and not predictor.meta.get("speed_reference"):
                continue                                           # refused for a model with no training speed
            cfg = load_config(PredictConfig, None, [f'{k}="{v}"' for k, v in opts.items()])
            a = forecast(whole, cfg, predictor, show_progress=False)[0]
            b = forecast(whole.subset(sub), cfg, predictor, show_progress=False)[0]
            for name in ("loc", "scale", "prob"):
                np.testing.assert_allclose(getattr(a, name)[sub], getattr(b, name), rtol=1e-5, atol=1e-5,
                                           err_msg=f"{model.name} {opts} {name}")
