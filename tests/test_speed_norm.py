"""predict/speed_norm.py: window speeds, the training reference and the window factors against hand-computed
cases; scaling the inputs and the modes back; `amd predict --speed-norm` (refusals, what the predictions record)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from amdcli.cli import app
from amdcli.data.samples import SampleSet
from amdcli.data.synthetic import write_synthetic_root
from amdcli.predict.predictions_io import load_predictions
from amdcli.predict.predictors import AMDPredictor
from amdcli.predict.speed_norm import (MIN_MOVING, MIN_WINDOW_MOVING, SpeedReference, faster_only, last_step_speed,
                                       moving_speed, scaled_samples, scene_speeds, speed_reference, window_factors,
                                       window_speeds)
from amdcli.model.amd import AMDModel
from amdcli.artifact.checkpoint import save_checkpoint

from test_predict_amd import CFG, _checkpoint

DT = 0.4


def _walkers(speeds: dict[str, list[float]], neighbours: int = 0) -> SampleSet:
    """Targets walking straight along +x at the given speeds (m/s), one scene per key; with `neighbours`, that many
    neighbours walking beside each target at its speed (the last one standing still)."""
    v = np.concatenate([np.asarray(s, float) for s in speeds.values()])      # [S]
    steps = np.arange(-7, 1) * DT                                            # [T_h] the last step ends at 0
    hist = np.zeros((len(v), 8, 2), np.float32)
    hist[..., 0] = v[:, None] * steps
    scenes = np.concatenate([[name] * len(s) for name, s in speeds.items()]).astype(object)
    s = len(v)
    n = max(neighbours, 1)
    nbr = np.repeat(hist[:, None], n, 1) + 1.0                               # [S, N, T_h, 2]
    nbr[:, -1] = 1.0 if neighbours else nbr[:, -1]
    arrays = {"target_hist": hist, "target_hist_mask": np.ones((s, 8), bool),
              "target_fut": np.zeros((s, 12, 2), np.float32), "target_fut_mask": np.ones((s, 12), bool),
              "nbr_hist": nbr, "nbr_hist_mask": np.full((s, n, 8), bool(neighbours)),
              "lane_nodes": np.ones((s, 1, 1, 2), np.float32)}
    ids = np.array([f"s{i}" for i in range(s)], object)
    return SampleSet(arrays, ids, scenes, np.arange(s), DT, Path("walkers"), ids)


def test_last_step_speed_is_the_last_displacement_over_dt_and_nan_where_a_step_is_missing():
    samples = _walkers({"a": [1.0, 2.0]})
    samples.arrays["target_hist"][1, -2] = [-0.3, -0.4]                      # 0.5 m in 0.4 s: 1.25 m/s
    samples.arrays["target_hist_mask"][0, -2] = False
    speed = last_step_speed(samples)
    assert np.isnan(speed[0])
    assert speed[1] == pytest.approx(1.25, rel=1e-6)


def test_moving_speed_is_the_median_of_the_moving_and_nan_with_too_few():
    still = [0.1] * 50                                                       # below MOVING_MS: never counted
    assert moving_speed(np.array(still + [1.0] * 10 + [2.0] * 11)) == 2.0
    assert np.isnan(moving_speed(np.array(still + [1.0] * (MIN_MOVING - 1))))
    assert np.isnan(moving_speed(np.array([np.nan] * 30)))


def test_reference_and_factors_by_hand():
    # training: scene a walks 1.0 m/s, b 2.0 m/s (30 each) -> median 1.5, ratios 1.5 / 1 and 1.5 / 2
    ref = speed_reference(_walkers({"a": [1.0] * 30, "b": [2.0] * 30}))
    assert (ref.moving_ms, ref.ratio_min, ref.ratio_max) == pytest.approx((1.5, 0.75, 1.5))
    # windows (target + 2 walking neighbours + 1 standing): c walks 4 m/s (ratio 0.375 < 0.75: scaled by 0.375),
    # d 1.2 m/s (1.25: inside), f 0.5 m/s (ratio 3 > 1.5: scaled by 3, but not when only faster ones are)
    test = _walkers({"c": [4.0] * 2, "d": [1.2] * 2, "f": [0.5] * 2}, neighbours=3)
    np.testing.assert_allclose(window_speeds(test), [4.0, 4.0, 1.2, 1.2, 0.5, 0.5], rtol=1e-5)
    factors = window_factors(test, ref)
    np.testing.assert_allclose(factors, [0.375] * 2 + [1.0] * 2 + [3.0] * 2, rtol=1e-5)
    np.testing.assert_allclose(faster_only(factors), [0.375] * 2 + [1.0] * 4, rtol=1e-5)
    # fewer than MIN_WINDOW_MOVING moving agents: no speed of its own, never scaled
    lone = _walkers({"e": [9.0]}, neighbours=MIN_WINDOW_MOVING - 1)     # target + 1 walking + 1 standing
    assert np.isnan(window_speeds(lone)).all() and (window_factors(lone, ref) == 1.0).all()
    scenes, speeds = scene_speeds(_walkers({"c": [4.0] * 25, "e": [9.0] * 5}))
    assert list(scenes) == ["c", "e"] and speeds[0] == pytest.approx(4.0) and np.isnan(speeds[1])


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 29), st.integers(1, 30))
def test_a_window_factor_depends_on_its_own_window_only(start, size):
    """Every prediction is a function of its own window: the factors of a subset are the subset of the factors."""
    rng = np.random.default_rng(start * 31 + size)
    speeds = {"a": list(rng.uniform(0.2, 5.0, 30))}
    whole = _walkers(speeds, neighbours=4)
    ref = SpeedReference(1.3, 0.8, 1.25)
    idx = np.arange(start, min(30, start + size))
    np.testing.assert_array_equal(window_factors(whole.subset(idx), ref), window_factors(whole, ref)[idx])


def test_reference_of_a_set_with_too_few_moving_targets_is_refused():
    with pytest.raises(ValueError, match="moving targets"):
        speed_reference(_walkers({"a": [0.1] * 40 + [1.0] * 3}))
    one = speed_reference(_walkers({"a": [1.0] * 5, "b": [1.0] * 20}))      # a has no speed of its own
    assert (one.ratio_min, one.ratio_max) == (1.0, 1.0)


@settings(max_examples=25, deadline=None)
@given(factor=st.lists(st.floats(0.2, 5.0), min_size=3, max_size=3))
def test_scaling_scales_every_input_position_and_no_future(factor):
    samples = _walkers({"a": [0.5, 1.0, 2.0]})
    f = np.array(factor)
    out = scaled_samples(samples, f)
    for key in ("target_hist", "nbr_hist", "lane_nodes"):
        want = samples.arrays[key] * f.reshape((-1,) + (1,) * (samples.arrays[key].ndim - 1))
        np.testing.assert_allclose(out.arrays[key], want, rtol=1e-6)
    assert out.arrays["target_fut"] is samples.arrays["target_fut"]
    np.testing.assert_allclose(last_step_speed(out), last_step_speed(samples) * f, rtol=1e-5)


def test_predictor_predicts_the_scaled_scene_and_scales_its_modes_back(tmp_path):
    samples = SampleSet.from_part(write_synthetic_root(tmp_path / "data", {"test": 6}, lanes=True) / "test")
    _checkpoint(tmp_path / "best.pt")
    predictor = AMDPredictor(tmp_path / "best.pt")
    f = np.array([0.5, 1.0, 2.0, 0.4, 1.0, 3.0])
    normed = predictor.predict(samples, show_progress=False, speed_factor=f)
    raw = predictor.predict(scaled_samples(samples, f), show_progress=False)
    np.testing.assert_allclose(normed.loc, raw.loc / f[:, None, None, None], rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(normed.scale, raw.scale / f[:, None, None, None], rtol=1e-6)
    np.testing.assert_allclose(normed.prob, raw.prob, rtol=1e-9)
    ones = predictor.predict(samples, show_progress=False, speed_factor=np.ones(6))
    np.testing.assert_allclose(ones.loc, predictor.predict(samples, show_progress=False).loc, atol=1e-12)


def _with_reference(src: Path, dst: Path, ref: SpeedReference) -> Path:
    state = torch.load(src, weights_only=True)
    save_checkpoint({**state, "speed_reference": ref.to_dict()}, dst)
    return dst


def test_predict_speed_norm_scales_the_windows_outside_the_range_and_records_how_many(tmp_path):
    part = write_synthetic_root(tmp_path / "data", {"test": 30}, lanes=True) / "test"
    _checkpoint(tmp_path / "plain.pt")
    samples = SampleSet.from_part(part)
    speed = float(np.nanmedian(window_speeds(samples)))
    assert np.isfinite(window_speeds(samples)).sum() >= 10                  # enough windows with a speed of their own
    refs = {"slow": SpeedReference(speed / 2, 0.8, 1.25), "inside": SpeedReference(speed, 0.8, 1.25),
            "fast": SpeedReference(speed * 2, 0.8, 1.25)}
    ckpts = {k: _with_reference(tmp_path / "plain.pt", tmp_path / f"{k}.pt", r) for k, r in refs.items()}
    for name, mode in (("slow", "on"), ("slow", "fast"), ("inside", "on"), ("fast", "fast"), ("fast", "on"),
                       ("slow", "off")):
        factors = window_factors(samples, refs[name])
        want = None if mode == "off" else faster_only(factors) if mode == "fast" else factors
        res = CliRunner().invoke(app, ["predict", str(part), "--checkpoint", str(ckpts[name]), "--out",
                                       str(tmp_path / "x.parquet"), "--speed-norm", mode, "--overwrite"])
        assert res.exit_code == 0, res.output
        meta = load_predictions(tmp_path / "x.parquet").meta
        assert meta["speed_norm"] == mode
        assert meta.get("speed_scaled_windows") == (None if want is None else int((want != 1.0).sum())), (name, mode)
        if want is not None and (factors != 1.0).any() and not (want != 1.0).any():
            assert "check their time step" in " ".join(res.output.split())
    res = CliRunner().invoke(app, ["predict", str(part), "--checkpoint", str(ckpts["slow"]), "--out",
                                   str(tmp_path / "auto.parquet")])
    assert res.exit_code == 0 and load_predictions(tmp_path / "auto.parquet").meta["speed_norm"] == "off"


def test_predict_speed_norm_refusals(tmp_path):
    part = write_synthetic_root(tmp_path / "data", {"test": 4}, lanes=True) / "test"
    _checkpoint(tmp_path / "plain.pt")                                       # records no training speed
    for option, message in ((["--speed-norm", "on"], "records no training speed"),
                            (["--speed-norm", "fast"], "records no training speed"),
                            (["--speed-norm", "sideways"], "unknown speed_norm 'sideways'")):
        res = CliRunner().invoke(app, ["predict", str(part), "--checkpoint", str(tmp_path / "plain.pt"), "--out",
                                       str(tmp_path / "x.parquet"), *option])
        assert res.exit_code == 2 and message in res.output, res.output
    assert not (tmp_path / "x.parquet").exists()


def test_resampled_copies_show_the_same_walker_r_times_faster():
    from example_scripts import load_example

    resample = load_example("speed_norm_check").resample
    rows = np.array([[f, 1, f / 10, 0.5] for f in (0, 10, 20, 30, 40)] +       # x = 0..4 m, one per 10 frames
                    [[f, 2, f / 10, 1.0] for f in (0, 10, 40, 50)])           # a gap between 10 and 40
    fast = resample(rows, 2.0)
    np.testing.assert_allclose(fast[fast[:, 1] == 1], [[0, 1, 0, .5], [10, 1, 2, .5], [20, 1, 4, .5]])
    slow = resample(rows, 0.5)
    one = slow[slow[:, 1] == 1]
    np.testing.assert_allclose(one[:, 0], np.arange(0, 90, 10))
    np.testing.assert_allclose(one[:, 2], np.arange(9) / 2)
    two = slow[slow[:, 1] == 2]                                                 # nothing inside the gap
    np.testing.assert_allclose(two[:, 0], [0, 10, 20, 80, 90, 100])
    np.testing.assert_allclose(two[:, 2], [0, 0.5, 1, 4, 4.5, 5])


def test_holdout_scores_of_runs_and_of_their_ensemble(tmp_path, capsys):
    """tools/holdout_scores.py scores each checkpoint on the scene's windows, and with --ensemble the runs as
    one ensemble: a model pooled with itself merges each mode with its copy, so it scores as the model alone."""
    from example_scripts import load_example

    scores = load_example("speed_norm_check").scores
    part = write_synthetic_root(tmp_path / "data", {"test": 12}, lanes=True) / "test"
    ckpt = tmp_path / "best.pt"
    _checkpoint(ckpt)
    load_example("holdout_scores").main([str(part), "synthetic", str(ckpt), str(ckpt), "--ensemble"])
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 3 and lines[2].startswith(f"{ckpt} + {ckpt}  synthetic n=12")
    ade, fde = scores(AMDPredictor(ckpt), SampleSet.from_part(part), None)
    figures = [line.rsplit(" ", 1)[1] for line in lines]
    assert figures[0] == figures[1] == f"{ade:.4f}/{fde:.4f}"
    pooled = [float(v) for v in figures[2].split("/")]
    assert pooled == pytest.approx([ade, fde], abs=2e-4)


def test_holdout_scores_of_a_runs_key_encoder(tmp_path, capsys):
    """--key-encoder scores the model whose weights the checkpoint's MoCo-DT key encoder holds: a run whose key
    encoder is another model scores as that model's own checkpoint; a checkpoint without one is an error."""
    from example_scripts import load_example

    holdout = load_example("holdout_scores")
    part = write_synthetic_root(tmp_path / "data", {"test": 12}, lanes=True) / "test"
    run, other = tmp_path / "run.pt", tmp_path / "other.pt"
    _checkpoint(run)
    torch.manual_seed(1)
    key = AMDModel(CFG, 8, 12).state_dict()                      # another model: other initial weights
    state = torch.load(run, weights_only=True)
    save_checkpoint({**state, "moco": {f"key_encoder.{k}": v for k, v in key.items()}}, run)
    save_checkpoint({**state, "model": key}, other)
    holdout.main([str(part), "synthetic", str(run), "--key-encoder"])
    holdout.main([str(part), "synthetic", str(other)])
    holdout.main([str(part), "synthetic", str(run)])
    figures = [line.rsplit(" ", 1)[1] for line in capsys.readouterr().out.splitlines()]
    assert figures[0] == figures[1] != figures[2]
    with pytest.raises(SystemExit, match="no key encoder"):
        holdout.main([str(part), "synthetic", str(other), "--key-encoder"])
