"""`amd predict` with the CV / Kalman baselines, checked against an independent computation in the
global frame, plus the refusals of bad input (exit 2, nothing written)."""

from __future__ import annotations

import numpy as np
import pyarrow.compute as pc
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from amdcli.atomic import write_parquet
from amdcli.baselines import kalman_cv
from amdcli.cli import app
from amdcli.data.frames import to_local
from amdcli.data.schema import fixed_to_numpy, string_column
from amdcli.data.synthetic import write_synthetic_root
from amdcli.predict.predictions_io import load_predictions

runner = CliRunner()


@pytest.fixture
def part(tmp_path):
    return write_synthetic_root(tmp_path / "data", {"test": 24}, lanes=True) / "test"


def _global_targets(path):
    t = pq.read_table(path)
    t = t.filter(pc.equal(t.column("is_target"), True))
    hist = np.stack([fixed_to_numpy(t.column("hist_x"), 8), fixed_to_numpy(t.column("hist_y"), 8)], -1)
    return string_column(t, "sample_id"), hist, fixed_to_numpy(t.column("hist_mask"), 8, bool), t


def _cv_by_hand(hist, mask):
    """Independent CV: per sample, the last two valid points, extrapolated from the current frame."""
    out = np.zeros((len(hist), 12, 2))
    for i in range(len(hist)):
        valid = np.flatnonzero(mask[i])
        a, b = valid[-2], valid[-1]
        v = (hist[i, b] - hist[i, a]) / (b - a)
        out[i] = hist[i, b] + v * ((7 - b) + np.arange(1, 13))[:, None]
    return out


@pytest.mark.parametrize("model", ["cv", "kalman"])
def test_baselines_match_an_independent_global_computation(part, tmp_path, model):
    out = tmp_path / f"{model}.parquet"
    res = runner.invoke(app, ["predict", str(part), "--model", model, "--out", str(out)])
    assert res.exit_code == 0, res.output
    p = load_predictions(out)
    sid, hist, mask, t = _global_targets(part / "agents.parquet")
    assert list(p.sample_id) == list(sid)
    assert p.prob.shape == (24, 1) and (p.prob == 1.0).all()
    want = _cv_by_hand(hist, mask) if model == "cv" else kalman_cv(hist, mask, 12)
    np.testing.assert_allclose(p.xy[:, 0], want, atol=1e-4)          # model ran in the float32 target frame
    origin = np.stack([t.column("origin_x").to_numpy(), t.column("origin_y").to_numpy()], -1)
    local = to_local(p.xy, origin[:, None, None], t.column("rotation").to_numpy()[:, None, None])
    np.testing.assert_allclose(p.local, local, atol=1e-9)
    assert (p.scale == 1.0).all() and p.meta["model"] == model and p.meta["dt_s"] == 0.4
    assert (tmp_path / f"{model}.config.toml").read_text().startswith(f'model = "{model}"')


def test_one_scene_file_as_input(part, tmp_path):
    t = pq.read_table(part / "agents.parquet")
    first = string_column(t, "sample_id")[0]
    scene = t.filter(pc.equal(t.column("sample_id"), first)).replace_schema_metadata(t.schema.metadata)
    write_parquet(scene, tmp_path / "scene.parquet")
    res = runner.invoke(app, ["predict", str(tmp_path / "scene.parquet"), "--model", "cv", "--out",
                              str(tmp_path / "p.parquet")])
    assert res.exit_code == 0, res.output
    assert list(load_predictions(tmp_path / "p.parquet").sample_id) == [first]


def test_bad_inputs_exit_2_and_write_nothing(part, tmp_path):
    out = tmp_path / "out.parquet"
    runner.invoke(app, ["predict", str(part), "--model", "cv", "--out", str(tmp_path / "cv.parquet")])
    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint")
    cases = [
        (["predict", str(tmp_path / "cv.parquet"), "--model", "cv"], "expected 'agents'"),
        (["predict", str(part), "--checkpoint", str(tmp_path / "junk.pt")], "not an amdcli checkpoint"),
        (["predict", str(part), "--checkpoint", str(tmp_path / "missing.pt")], "checkpoint not found"),
        (["predict", str(part), "--model", "amd"], "no model fits this input"),   # no run in runs/, none shipped
        (["predict", str(part), "--model", "cv", "--checkpoint", str(tmp_path / "junk.pt")], "only applies"),
        (["predict", str(part), "--model", "lstm"], "unknown model"),
        (["predict", str(part), "--model", "cv", "--batch-size", "0"], "batch_size"),
        (["predict", str(tmp_path / "nowhere.parquet"), "--model", "cv"], "file not found"),
    ]
    for args, message in cases:
        res = runner.invoke(app, args + ["--out", str(out)])
        assert res.exit_code == 2, (args, res.output)
        assert message in res.output, (args, res.output)
        assert not out.exists() and not (tmp_path / "out.config.toml").exists()
