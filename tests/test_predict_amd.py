"""`amd predict` with an AMD checkpoint: sorted modes, probabilities, frames, and refused checkpoints."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch
from typer.testing import CliRunner

from amdcli.cli import app
from amdcli.data.frames import to_global
from amdcli.data.samples import SampleSet
from amdcli.data.synthetic import write_synthetic_root
from amdcli.model.amd import AMDModel
from amdcli.model.config import ModelConfig
from amdcli.predict.predictions_io import load_predictions
from amdcli.artifact.checkpoint import save_checkpoint

runner = CliRunner()
CFG = ModelConfig(hidden_dim=16, num_heads=2, num_modes=4, embedding_dim=8)


def _checkpoint(path, history_steps=8, future_steps=12, cfg=CFG, tamper=False, ablation="full", data=None):
    torch.manual_seed(0)
    model = AMDModel(cfg, history_steps, future_steps)
    state = model.state_dict()
    if tamper:
        state = {k: v for k, v in list(state.items())[1:]}          # a missing weight: another architecture
    save_checkpoint({"config": {"model": dataclasses.asdict(cfg), "data": data or {}}, "model": state, "history_steps": history_steps,
                     "future_steps": future_steps, "dt_s": 0.4, "ablation": ablation, "epoch": 1}, path)
    return model


@pytest.fixture
def part(tmp_path):
    return write_synthetic_root(tmp_path / "data", {"test": 10}, lanes=True) / "test"


def test_amd_predictions_sorted_normalised_and_in_both_frames(part, tmp_path):
    model = _checkpoint(tmp_path / "best.pt").eval()
    out = tmp_path / "amd.parquet"
    res = runner.invoke(app, ["predict", str(part), "--checkpoint", str(tmp_path / "best.pt"), "--out", str(out),
                              "--batch-size", "3", "--ranking", "probability"])
    assert res.exit_code == 0, res.output
    p = load_predictions(out)
    assert p.prob.shape == (10, 4) and p.xy.shape == (10, 4, 12, 2)
    np.testing.assert_allclose(p.prob.sum(1), 1.0, atol=1e-9)
    assert (np.diff(p.prob, axis=1) <= 0).all() and (p.scale > 0).all()
    samples = SampleSet.from_part(part)
    np.testing.assert_allclose(p.xy, to_global(p.local, samples.arrays["origin"][:, None, None],
                                               samples.arrays["rotation"][:, None, None]), atol=1e-9)
    with torch.inference_mode():                                      # same as one unbatched forward pass
        ref = model(samples.batch(np.arange(10)))
    prob = torch.softmax(ref.logits.double(), -1).numpy()
    order = np.argsort(-prob, axis=1, kind="stable")
    np.testing.assert_allclose(p.prob, np.take_along_axis(prob, order, 1), atol=1e-6)
    np.testing.assert_allclose(p.local, np.take_along_axis(ref.loc.double().numpy(), order[..., None, None], 1),
                               atol=1e-4)
    assert p.meta["model"] == "amd" and p.meta["checkpoint"].endswith("best.pt") and p.meta["ablation"] == "full"


def test_ablation_name_and_run_folder(part, tmp_path):
    _checkpoint(tmp_path / "run" / "best.pt", ablation="noDCL")
    res = runner.invoke(app, ["predict", str(part), "--checkpoint", str(tmp_path / "run"), "--out",
                              str(tmp_path / "a.parquet")])
    assert res.exit_code == 0, res.output
    assert load_predictions(tmp_path / "a.parquet").meta["model"] == "amd-noDCL"


@pytest.mark.parametrize("kwargs, message", [
    ({"history_steps": 5}, "trained on"),
    ({"tamper": True}, "does not match the architecture"),
])
def test_incompatible_checkpoints_exit_2(part, tmp_path, kwargs, message):
    _checkpoint(tmp_path / "bad.pt", **kwargs)
    out = tmp_path / "p.parquet"
    res = runner.invoke(app, ["predict", str(part), "--checkpoint", str(tmp_path / "bad.pt"), "--out", str(out)])
    assert res.exit_code == 2 and message in res.output, res.output
    assert not out.exists()


def test_checkpoint_of_another_version_exit_2(part, tmp_path):
    torch.save({"format": "amdcli-checkpoint", "version": 999}, tmp_path / "old.pt")
    res = runner.invoke(app, ["predict", str(part), "--checkpoint", str(tmp_path / "old.pt"), "--out",
                              str(tmp_path / "p.parquet")])
    assert res.exit_code == 2 and "version 999" in res.output and not (tmp_path / "p.parquet").exists()


def test_unavailable_device_exit_2(part, tmp_path):
    _checkpoint(tmp_path / "best.pt")
    if torch.cuda.is_available():
        pytest.skip("CUDA present")
    res = runner.invoke(app, ["predict", str(part), "--checkpoint", str(tmp_path / "best.pt"), "--device", "cuda",
                              "--out", str(tmp_path / "p.parquet")])
    assert res.exit_code == 2 and "CUDA is not available" in res.output


def test_neighbour_cap_of_the_run_is_applied(part, tmp_path):
    """A run trained with data.max_neighbors = 1 sees one neighbour at predict time too."""
    model = _checkpoint(tmp_path / "best.pt", data={"max_neighbors": 1, "max_lanes": -1}).eval()
    res = runner.invoke(app, ["predict", str(part), "--checkpoint", str(tmp_path / "best.pt"), "--out",
                              str(tmp_path / "p.parquet"), "--ranking", "probability"])
    assert res.exit_code == 0, res.output
    got = load_predictions(tmp_path / "p.parquet")
    with torch.inference_mode():
        capped = model(SampleSet.from_part(part, max_neighbors=1).batch(np.arange(10)))
        full = model(SampleSet.from_part(part).batch(np.arange(10)))
    prob = torch.softmax(capped.logits.double(), -1).numpy()
    np.testing.assert_allclose(got.prob, -np.sort(-prob, axis=1), atol=1e-6)
    assert not np.allclose(torch.softmax(full.logits.double(), -1).numpy(), prob, atol=1e-6)


def test_scene_file_beside_the_parts_lanes(part, tmp_path):
    """A scene cut out of a part into the part folder: its lanes come from the part's lanes.parquet."""
    import pyarrow.compute as pc
    import pyarrow.parquet as pq

    from amdcli.atomic import write_parquet

    _checkpoint(tmp_path / "best.pt")
    t = pq.read_table(part / "agents.parquet")
    keep = pc.is_in(t.column("sample_id"), value_set=t.column("sample_id").unique().slice(2, 3))
    write_parquet(t.filter(keep), part / "scene.parquet")
    for src, out in ((part, "all.parquet"), (part / "scene.parquet", "scene.parquet")):
        res = runner.invoke(app, ["predict", str(src), "--checkpoint", str(tmp_path / "best.pt"), "--out",
                                  str(tmp_path / out)])
        assert res.exit_code == 0, res.output
    whole, scene = load_predictions(tmp_path / "all.parquet"), load_predictions(tmp_path / "scene.parquet")
    assert list(scene.sample_id) == list(whole.sample_id[2:5])
    np.testing.assert_allclose(scene.prob, whole.prob[2:5], atol=1e-6)
    np.testing.assert_allclose(scene.xy, whole.xy[2:5], atol=1e-4)
    assert scene.meta["source"].endswith("scene.parquet")
